"""SB3 on Gymnasium vector envs: the VecEnv adapter's semantics, PPO / A2C / MaskablePPO through it, saved models
scored on the single env, RecurrentPPO (tiny runs: a few hundred steps)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents import EvaluationSpec, evaluate
from agents.learned.config import TrainConfig
from agents.learned.policy import LearnedDispatcher
from agents.learned.training import make_vec_env, train
from agents.learned.vector_adapter import GymVectorToSB3, make_gym_vector_env
from agents.learned.vector_modes import VectorModes
from envs import TrayDispatchEnv
from envs.features import FillFeaturesWrapper
from envs.wrappers import wrap_action_mode
from harvestsim.errors import ConfigError

EPISODE_S = 60.0  # 12 decisions on the 2-picker paper preset
KW = {"scenario": "paper", "obs_source": "confusion", "episode_s": EPISODE_S}


def native_available() -> bool:
    try:
        import envs.vector  # noqa: F401
    except ImportError:
        return False
    return True


BACKENDS = ["sync", pytest.param("native", marks=pytest.mark.skipif(not native_available(), reason="no envs.vector"))]


def tiny(algo: str, vector: str, **changes) -> TrainConfig:
    base = {"algo": algo, "scenario": "paper", "obs": "confusion", "episode_s": EPISODE_S, "timesteps": 256,
            "n_envs": 4, "vector": vector, "n_steps": 16, "batch_size": 32, "n_epochs": 2, "eval_every": 128,
            "checkpoint_every": 128, "eval_episodes": 1}
    return TrainConfig(**{**base, **changes})


def same_metrics(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a
    )


@pytest.mark.parametrize(("mode", "scenario"), [("call", "paper"), ("call", "polytunnel"), ("residual", "polytunnel"),
                                                ("dispatch", "paper"), ("discrete", "polytunnel")])
def test_adapter_over_sync_vector_env_steps_exactly_like_dummy_vec_env(mode: str, scenario: str) -> None:
    """Same seeds, same actions: observations, rewards, dones, terminal observations, episode metrics and masks
    of GymVectorToSB3(VectorModes(SyncVectorEnv)) (batched modes and features) equal DummyVecEnv of the wrapped
    single env (its per-env adapters and estimators)."""
    n = 3
    kw = {**KW, "scenario": scenario}
    ref = DummyVecEnv([lambda: FillFeaturesWrapper(wrap_action_mode(TrayDispatchEnv(**kw), mode))] * n)
    sync = SyncVectorEnv([lambda: TrayDispatchEnv(**kw)] * n, autoreset_mode=AutoresetMode.SAME_STEP)
    ad = GymVectorToSB3(VectorModes(sync, TrayDispatchEnv(**kw), mode, "fill"))
    assert ad.observation_space == ref.observation_space and ad.action_space == ref.action_space
    ref.seed(7)
    ad.seed(7)
    assert np.array_equal(ref.reset(), ad.reset())
    rng = np.random.default_rng(0)
    finished = 0
    for t in range(2 * int(EPISODE_S / 5) + 3):  # two auto-resets per env
        masks = np.stack(ad.env_method("action_masks"))
        assert masks.shape == (n, int(np.sum(ad.action_space.nvec)) if mode != "discrete" else ad.action_space.n)
        assert np.array_equal(np.stack(ref.env_method("action_masks")), masks), t
        ad.action_space.seed(int(rng.integers(1 << 30)))
        actions = np.stack([ad.action_space.sample() for _ in range(n)])
        ref.step_async(actions)
        ad.step_async(actions)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = ref.step_wait(), ad.step_wait()
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), t
        for a, b in zip(i1, i2, strict=True):
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                finished += 1
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
                assert same_metrics(a["episode_metrics"], b["episode_metrics"])
    assert finished == 2 * n


@pytest.mark.parametrize("vector", BACKENDS)
def test_terminal_observation_is_the_final_obs_and_the_env_resets_itself(vector: str) -> None:
    venv = make_gym_vector_env(tiny("ppo", vector, n_envs=2))
    ad = GymVectorToSB3(VectorModes(venv, TrayDispatchEnv(**KW), "dispatch"))
    ad.seed(3)
    obs = ad.reset()
    shift = -1  # the elapsed-share feature
    assert np.all(obs[:, shift] == 0.0)
    for _ in range(int(EPISODE_S / 5)):
        ad.step_async(np.zeros((2, 1), dtype=np.int64))
        obs, _, dones, infos = ad.step_wait()
    assert dones.all()
    for i in range(2):
        assert infos[i]["terminal_observation"][shift] == pytest.approx(1.0)  # the shift's end, not the reset
        assert "episode_metrics" in infos[i] and not infos[i]["TimeLimit.truncated"]
    assert np.all(obs[:, shift] == 0.0)  # already reset


def test_adapter_refuses_next_step_autoreset() -> None:
    sync = SyncVectorEnv([lambda: TrayDispatchEnv(**KW)], autoreset_mode=AutoresetMode.NEXT_STEP)
    with pytest.raises(ConfigError, match="SAME_STEP"):
        GymVectorToSB3(sync)


def test_vecnormalize_on_the_adapter_is_deterministic() -> None:
    def rollout() -> np.ndarray:
        venv = VecNormalize(make_vec_env(tiny("ppo", "sync", n_envs=2)))
        venv.seed(11)
        out = [venv.reset()]
        for _ in range(15):
            out.append(venv.step(np.ones((2, 2), dtype=np.int64))[0])
        venv.close()
        return np.stack(out)

    first = rollout()
    assert np.abs(first).max() > 0.5  # normalised, not raw [0, 1] features
    assert np.array_equal(first, rollout())


@pytest.mark.parametrize("vector", BACKENDS)
@pytest.mark.parametrize("algo", ["ppo", "a2c", "maskable-ppo"])
def test_algorithms_learn_through_the_adapter_and_score_on_the_single_env(algo: str, vector: str,
                                                                          tmp_path: Path) -> None:
    cfg = tiny(algo, vector)
    result = train(cfg, tmp_path / "run", progress=False, log=lambda _: None)
    assert result.timesteps >= 256 and (tmp_path / "run" / "vecnormalize.pkl").is_file()
    env = TrayDispatchEnv(**KW)
    agent = LearnedDispatcher.load(env, algo, tmp_path / "run")
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, episode_start=np.array([True]))
    assert env.action_space.contains(action)
    res = evaluate(EvaluationSpec(agent=f"{algo}:{result.model_path}", scenario="paper", episodes=1,
                                  episode_s=EPISODE_S), progress=False)
    assert res.episodes[0]["duration_s"] == EPISODE_S


def test_sync_backend_trains_the_same_policy_as_the_sb3_backend(tmp_path: Path) -> None:
    """One env, same seed: the adapter path reproduces SB3's DummyVecEnv path bit for bit."""
    import torch

    params = []
    for vector in ("sb3", "sync"):
        result = train(tiny("ppo", vector, n_envs=1, timesteps=64), tmp_path / vector, progress=False,
                       log=lambda _: None)
        from stable_baselines3 import PPO

        model = PPO.load(result.model_path, device="cpu")
        params.append(torch.cat([p.detach().flatten() for p in model.policy.parameters()]))
    assert torch.equal(params[0], params[1])


def test_recurrent_ppo_trains_and_keeps_its_lstm_state_per_episode(tmp_path: Path) -> None:
    result = train(tiny("recurrent-ppo", "sync", timesteps=128, n_epochs=1), tmp_path / "rppo", progress=False,
                   log=lambda _: None)
    env = TrayDispatchEnv(**KW)
    agent = LearnedDispatcher.load(env, "recurrent-ppo", result.model_path)
    obs, _ = env.reset(seed=0)
    agent.predict(obs, episode_start=np.array([True]))
    assert agent._lstm_state is not None
    agent.reset()
    assert agent._lstm_state is None


def test_vector_backend_and_env_count_are_checked() -> None:
    with pytest.raises(ConfigError, match="vector"):
        tiny("ppo", "threads")
    with pytest.raises(ConfigError, match="n_envs"):
        tiny("ppo", "sb3", n_envs=65)
    assert tiny("ppo", "sync", n_envs=256).n_envs == 256
    with pytest.raises(ConfigError, match="no native vector env"):
        tiny("ppo", "native", obs="live")
    assert TrainConfig.from_dict({"algo": "ppo"}).vector == "sb3"  # runs saved before the field existed
    assert TrainConfig.from_dict({"algo": "ppo"}).imitation_lead_s == 0.0  # saved before the lead: the oracle's calls
