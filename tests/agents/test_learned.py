"""Learned policies: short SB3 runs per algorithm, save → load, masks, wrappers, resume, CLI errors."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents import BFLDispatcher, EvaluationSpec, evaluate, make_agent
from agents.learned.algorithms import ALGORITHMS
from agents.learned.config import TrainConfig
from agents.learned.policy import LearnedDispatcher
from agents.learned.training import train
from agents.registry import agent_class, check_agent_name
from envs import TrayDispatchEnv
from envs.features import FillFeaturesWrapper
from envs.wrappers import (
    BFLResidualWrapper,
    DiscreteDispatchWrapper,
    PickerCallWrapper,
    make_action_adapter,
    wrap_action_mode,
)
from harvestsim.cli import main
from harvestsim.errors import ConfigError, UserInputError

EPISODE_S = 120.0  # 24 decisions: tiny episodes on the 2-picker paper preset


def tiny_config(algo: str, **changes) -> TrainConfig:
    base = {
        "algo": algo,
        "scenario": "paper",
        "obs": "confusion",
        "episode_s": EPISODE_S,
        "timesteps": 192,
        "n_steps": 32,
        "batch_size": 32,
        "n_epochs": 2,
        "eval_every": 96,
        "checkpoint_every": 64,
        "eval_episodes": 1,
    }
    return TrainConfig(**{**base, **changes})


def tiny_env(**kwargs) -> TrayDispatchEnv:
    return TrayDispatchEnv("paper", obs_source="confusion", episode_s=EPISODE_S, **kwargs)


@pytest.fixture(scope="module")
def maskable_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "mppo"
    train(tiny_config("maskable-ppo", action="dispatch"), out, progress=False, log=lambda _: None)
    return out


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_each_algorithm_trains_saves_and_is_scored_like_a_rule_agent(algo: str, tmp_path: Path) -> None:
    out = tmp_path / algo
    result = train(tiny_config(algo), out, progress=False, log=lambda _: None)
    assert result.timesteps >= 192
    for name in ("model.zip", "vecnormalize.pkl", "config.json", "learning_curve.png", "progress.json"):
        assert (out / name).is_file(), name
    assert (out / "checkpoint" / "state.json").is_file() and (out / "best" / "model.zip").is_file()
    saved = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
    assert saved.differences(tiny_config(algo), ignore=()) == []
    spec = EvaluationSpec(agent=f"{algo}:{out / 'model.zip'}", scenario="paper", episodes=2, episode_s=EPISODE_S)
    res = evaluate(spec, progress=False)
    assert len(res.episodes) == 2 and set(res.episodes[0]) == set(
        evaluate(
            EvaluationSpec(agent="bfl", scenario="paper", episodes=1, episode_s=EPISODE_S), progress=False
        ).episodes[0]
    )


def test_save_load_gives_identical_deterministic_predictions(maskable_run: Path) -> None:
    env = FillFeaturesWrapper(tiny_env())  # the reference sees the features as training did
    a = make_agent(f"maskable-ppo:{maskable_run / 'model.zip'}", env.unwrapped)
    b = LearnedDispatcher.load(env.unwrapped, "maskable-ppo", maskable_run)  # the run directory works too
    assert isinstance(a, LearnedDispatcher) and agent_class(f"maskable-ppo:{maskable_run}") is LearnedDispatcher
    assert a.features == "fill"
    # the reference: SB3's own VecNormalize (frozen) + the model, as SB3 would run it
    sb3_norm = VecNormalize.load(str(maskable_run / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    sb3_norm.training = False
    mean_before = sb3_norm.obs_rms.mean.copy()
    size = env.unwrapped.layout.size
    for seed in (3, 4):  # two episodes: the agents' feature memory must restart with the episode
        obs, _ = env.reset(seed=seed)
        start = np.array([True])
        for _ in range(24):
            act_a, _ = a.predict(obs[:size], episode_start=start, deterministic=True)
            act_b, _ = b.predict(obs[:size], episode_start=start, deterministic=True)
            ref, _ = a.model.predict(
                sb3_norm.normalize_obs(obs[None, :]), deterministic=True, action_masks=env.action_masks()[None, :]
            )
            np.testing.assert_array_equal(act_a, act_b)
            np.testing.assert_array_equal(act_a, ref[0])  # dispatch mode: the model's action is the order
            start = np.array([False])
            obs, _, terminated, _, _ = env.step(act_a)
            if terminated:
                break
    np.testing.assert_array_equal(sb3_norm.obs_rms.mean, mean_before)
    assert not np.allclose(a.normaliser.mean, 0.0)  # statistics really were loaded


def test_evaluate_policy_works_with_the_env_and_the_agent(maskable_run: Path) -> None:
    from sb3_contrib.common.maskable.evaluation import evaluate_policy as maskable_evaluate_policy

    agent = LearnedDispatcher.load(tiny_env(), "maskable-ppo", maskable_run)
    mean, std = evaluate_policy(agent, agent.env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean <= 0.0 and std >= 0.0
    wrapped = DummyVecEnv([lambda: FillFeaturesWrapper(wrap_action_mode(tiny_env(), "dispatch"))])
    venv = VecNormalize.load(str(maskable_run / "vecnormalize.pkl"), wrapped)
    venv.training, venv.norm_reward = False, False
    mean, _ = maskable_evaluate_policy(agent.model, venv, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean <= 0.0


@pytest.mark.parametrize("mode", ["dispatch", "call", "residual"])
def test_maskable_ppo_never_picks_a_masked_action(mode: str, tmp_path: Path) -> None:
    # a policy that starts far from "action 0" everywhere, sampled stochastically: unmasked it would often
    # send the robot where it may not go
    cfg = tiny_config("maskable-ppo", action=mode, timesteps=64, initial_departure_prob=0.9, eval_every=10**6)
    train(cfg, tmp_path / "run", progress=False, log=lambda _: None)
    env = TrayDispatchEnv("paper", obs_source="confusion", episode_s=600.0)
    agent = LearnedDispatcher.load(env, "maskable-ppo", tmp_path / "run")
    sizes = np.asarray(agent.adapter.space.nvec)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    masked_seen = 0
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            mask = agent.adapter.action_masks()
            masked_seen += int((~mask).sum())
            action = agent.policy_action(obs, deterministic=False)
            assert mask[offsets + action].all(), (action, mask)
            obs, _, done, _, info = env.step(agent.adapter.to_env(action, obs))
        assert info["invalid_actions"] == 0
    assert masked_seen > 0  # the masks did forbid something


@pytest.mark.parametrize(
    "wrapper",
    [
        DiscreteDispatchWrapper,
        PickerCallWrapper,
        BFLResidualWrapper,
        lambda e: FillFeaturesWrapper(PickerCallWrapper(e)),
    ],
)
def test_wrappers_pass_gymnasium_and_sb3_env_checkers(wrapper) -> None:
    for scenario in ("paper", "polytunnel"):
        env = wrapper(TrayDispatchEnv(scenario, episode_s=EPISODE_S))
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
            gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


def test_discrete_wrapper_maps_one_order_per_step() -> None:
    env = DiscreteDispatchWrapper(TrayDispatchEnv("polytunnel", obs_source="oracle"))
    obs, _ = env.reset(seed=0)
    adapter = env.adapter
    assert env.action_space.n == 1 + 4 * 12
    assert adapter.to_env(0, obs).tolist() == [0, 0, 0, 0]
    assert adapter.to_env(1 + 2 * 12 + 5, obs).tolist() == [0, 0, 6, 0]  # robot 2 → picker 5
    mask = env.action_masks()
    assert mask.shape == (49,) and mask[0]
    np.testing.assert_array_equal(mask[1:], env.unwrapped.action_masks().reshape(4, 13)[:, 1:].reshape(-1))


def test_call_mode_sends_the_nearest_free_robot() -> None:
    base = TrayDispatchEnv("polytunnel", obs_source="oracle")
    obs, _ = base.reset(seed=0)
    base.world.robots[3].position = base.world.pickers[7].position
    obs = base._observation()
    adapter = make_action_adapter("call", base)
    calls = np.zeros(12, dtype=int)
    calls[7] = 1
    assert adapter.to_env(calls, obs).tolist() == [0, 0, 0, 8]
    calls[2] = 1  # two calls: two different robots
    orders = adapter.to_env(calls, obs)
    assert sorted(orders[orders > 0].tolist()) == [3, 8]


def test_call_mode_serves_the_most_urgent_picker_first_by_the_crew_roster() -> None:
    """One free robot, two calls: it goes to the picker with the least picking left by her class mean fill time
    (a fast picker at 300 s: 177 s left), not to the fuller tray (a slow picker at 600 s: 341 s left)."""
    from envs.layout import PICKER_FEATURES, ROBOT_FEATURES

    base = TrayDispatchEnv("polytunnel", obs_source="oracle")
    obs, _ = base.reset(seed=0)
    means = base.scenario.pickers.mean_fill_times_s()
    fast, slow = means.index(min(means)), means.index(max(means))
    obs = obs.copy()
    n_f, n_r = len(PICKER_FEATURES), len(ROBOT_FEATURES)
    picked = PICKER_FEATURES.index("picked")
    obs[fast * n_f + picked], obs[slow * n_f + picked] = 300.0 / 1800.0, 600.0 / 1800.0
    robots = 12 * n_f
    for j in range(1, base.n_robots):  # all robots but robot 0 are on their way to a picker
        row = robots + j * n_r
        obs[row + 2 : row + 7] = 0.0
        obs[row + ROBOT_FEATURES.index("state_to_picker")] = 1.0
    calls = np.zeros(12, dtype=int)
    calls[[fast, slow]] = 1
    for mode in ("call", "residual"):
        orders = make_action_adapter(mode, base).to_env(calls, obs)
        assert orders.tolist() == [fast + 1, 0, 0, 0], mode


def test_residual_mode_action_0_follows_the_bfl_rule() -> None:
    env = TrayDispatchEnv("polytunnel", obs_source="confusion", episode_s=900.0)
    adapter = make_action_adapter("residual", env)
    rule = BFLDispatcher(env)
    obs, _ = env.reset(seed=4)
    compared = 0
    for _ in range(180):
        wanted, _ = rule.predict(obs)
        calling = rule.calling(env.layout.decode(obs)) & (env.layout.decode(obs).picker("assigned") < 0.5)
        if calling.sum() <= 1:  # with one caller FCFS and most-urgent-first agree
            np.testing.assert_array_equal(adapter.to_env(np.zeros(12, dtype=int), obs), wanted)
            compared += int(calling.sum() == 1 and wanted.any())
        hold = adapter.to_env(np.full(12, 2), obs)
        assert not hold.any()  # "hold" everywhere sends nobody
        obs, *_ = env.step(wanted)
    assert compared >= 3


class _InterruptAt(BaseCallback):
    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.step:
            raise KeyboardInterrupt
        return True


def test_interrupted_run_keeps_its_checkpoint_and_resume_continues(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cfg = tiny_config("ppo", timesteps=256, checkpoint_every=64)
    with pytest.raises(KeyboardInterrupt):
        train(cfg, out, progress=False, log=lambda _: None, callbacks=[_InterruptAt(150)])
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert state["timesteps"] == 128 and not (out / "model.zip").exists()
    with pytest.raises(UserInputError, match="--resume"):
        train(cfg, out, progress=False, log=lambda _: None)
    with pytest.raises(UserInputError, match="learning_rate"):
        train(tiny_config("ppo", timesteps=256, learning_rate=1e-3), out, resume=True, progress=False)
    result = train(cfg, out, resume=True, progress=False, log=lambda _: None)
    assert result.timesteps == 256
    history = json.loads((out / "progress.json").read_text())
    steps = [e["timesteps"] for e in history["evaluations"]]
    assert steps == sorted(steps) and steps[-1] == 256 and min(steps) <= 128  # one history across both sessions
    with pytest.raises(UserInputError, match="no checkpoint"):
        train(cfg, tmp_path / "fresh", resume=True, progress=False)


def test_bad_model_paths_give_clear_errors_and_cli_exit_2(tmp_path: Path, capsys, maskable_run: Path) -> None:
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip")
    with pytest.raises(UserInputError, match="does not exist"):
        check_agent_name(f"ppo:{tmp_path / 'missing.zip'}")
    with pytest.raises(UserInputError, match="not a stable-baselines3 model"):
        check_agent_name(f"dqn:{corrupt}")
    with pytest.raises(UserInputError, match="trained with maskable-ppo"):
        check_agent_name(f"ppo:{maskable_run / 'model.zip'}")
    with pytest.raises(UserInputError, match="observations of shape"):
        make_agent(f"maskable-ppo:{maskable_run}", TrayDispatchEnv("polytunnel"))
    for agent in (f"ppo:{tmp_path / 'missing.zip'}", f"a2c:{corrupt}"):
        assert main(["evaluate", "--agent", agent, "--scenario", "paper", "--obs", "confusion", "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("harvestsim evaluate: error:") and "\n" not in err and "Traceback" not in err


def test_cli_train_then_evaluate(tmp_path: Path, capsys) -> None:
    out = tmp_path / "cli"
    argv = ["train", "--algo", "ppo", "--scenario", "paper", "--shift-minutes", "2", "--timesteps", "64"]
    argv += ["--n-steps", "32", "--batch-size", "32", "--eval-every", "64", "--eval-episodes", "1"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    assert "harvestsim evaluate --agent ppo:" in capsys.readouterr().out
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2  # exists: needs --resume
    assert main([*argv, "--out", str(tmp_path / "x"), "--algo", "sac", "--no-progress"]) == 2
    assert main([*argv, "--out", str(tmp_path / "y"), "--algo", "dqn", "--action", "call", "--no-progress"]) == 2
    evaluate_argv = ["evaluate", "--agent", f"ppo:{out / 'model.zip'}", "--scenario", "paper", "--obs", "confusion"]
    evaluate_argv += ["--shift-minutes", "2", "--episodes", "2", "--no-progress", "--out", str(tmp_path / "ev")]
    assert main(evaluate_argv) == 0
    rows = (tmp_path / "ev" / "episodes.csv").read_text().splitlines()
    assert [r.split(",")[3] for r in rows[1:]] == ["0", "1"]  # the same seeds as every rule agent


def test_train_config_validation() -> None:
    with pytest.raises(ConfigError, match="action"):
        TrainConfig(algo="dqn", action="call")
    with pytest.raises(UserInputError, match="algorithm"):
        TrainConfig(algo="sac")
    with pytest.raises(ConfigError, match="n_envs"):
        TrainConfig(n_envs=0)
    with pytest.raises(ConfigError, match="obs"):
        TrainConfig(obs="camera")


def test_batched_multicategorical_matches_sb3_multicategorical() -> None:
    import torch
    from stable_baselines3.common.distributions import MultiCategoricalDistribution

    from agents.learned.nets import BatchedMultiCategorical

    logits = torch.randn(5, 12 * 3, generator=torch.Generator().manual_seed(0))
    ours = BatchedMultiCategorical([3] * 12).proba_distribution(logits)
    sb3 = MultiCategoricalDistribution([3] * 12).proba_distribution(logits)
    actions = sb3.sample()
    torch.testing.assert_close(ours.log_prob(actions.float()), sb3.log_prob(actions))
    torch.testing.assert_close(ours.entropy(), sb3.entropy())
    torch.testing.assert_close(ours.mode(), sb3.mode())
    assert ours.sample().shape == actions.shape


def test_per_picker_ppo_save_load_and_starts_near_the_default_action(tmp_path: Path) -> None:
    cfg = tiny_config("ppo", action="residual", timesteps=64, eval_every=10**6)
    assert cfg.policy_kind == "per-picker"
    train(cfg, tmp_path / "run", progress=False, log=lambda _: None)
    env = tiny_env()
    a = LearnedDispatcher.load(env, "ppo", tmp_path / "run")
    b = make_agent(f"ppo:{tmp_path / 'run' / 'model.zip'}", env)
    assert type(a.model.policy).__name__ == "PerPickerPolicy"
    obs, _ = env.reset(seed=1)
    chosen = []
    for _ in range(24):
        np.testing.assert_array_equal(a.policy_action(obs), b.policy_action(obs))
        chosen.append(a.policy_action(obs, deterministic=False))
        obs, *_ = env.step(a.predict(obs)[0])
    assert np.mean(np.concatenate(chosen) == 0) > 0.8  # initial_departure_prob = 0.05: mostly "follow BFL"


def test_fill_estimator_learns_what_the_predictive_dispatcher_learns() -> None:
    from agents import PredictiveDispatcher
    from envs.features import FillEstimator

    env = TrayDispatchEnv("polytunnel", obs_source="confusion", episode_s=1800.0)
    rule = PredictiveDispatcher(env)
    estimator = FillEstimator(env.layout, env.scenario.robots.speed_mps, env.scenario.robots.capacity_trays)
    obs, _ = env.reset(seed=2)
    for _ in range(360):
        feats = estimator.features(obs).reshape(12, 3)
        action, _ = rule.predict(obs)
        np.testing.assert_allclose(
            feats[:, 0] * 1800.0, np.minimum(rule.estimate_fill_s(rule._memory[0]), 1800.0), rtol=1e-5
        )
        obs, *_ = env.step(action)
    assert estimator.count.sum() >= 12  # it did learn from collections
    assert (feats[:, 2] < 0.5).any() or (feats[:, 2] > 0.5).any()


def test_wall_clock_budget_stops_early_and_still_saves(tmp_path: Path) -> None:
    cfg = tiny_config("a2c", timesteps=100_000, max_minutes=0.002, eval_every=10**6, n_steps=8)
    result = train(cfg, tmp_path / "run", progress=False, log=lambda _: None)
    assert 0 < result.timesteps < 100_000
    assert (tmp_path / "run" / "model.zip").is_file()
    assert json.loads((tmp_path / "run" / "timing.json").read_text())["stopped_by_budget"] is True
