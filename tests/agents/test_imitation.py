"""DAgger from the privileged oracle (agents.learned.imitation): the teacher is privileged and good, the student
learns its calls from perceived observations only, runs are deterministic, bad configurations are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import VecNormalize

from agents import EvaluationSpec, evaluate
from agents.learned.config import TrainConfig
from agents.learned.imitation import (
    OracleCallTeacher,
    discounted_returns,
    imitate,
    student_actions,
    vector_parts,
)
from agents.learned.training import build_model, make_vec_env, train
from harvestsim.cli import main
from harvestsim.errors import ConfigError

pytest.importorskip("numba")


def tiny(**changes) -> TrainConfig:
    base = {"algo": "ppo", "scenario": "paper", "obs": "confusion", "episode_s": 600.0, "n_envs": 4,
            "vector": "native", "timesteps": 64, "n_steps": 16, "batch_size": 32, "n_epochs": 1,
            "imitation_timesteps": 4 * 120 * 3, "eval_every": 10**6, "checkpoint_every": 10**6, "eval_episodes": 1}
    return TrainConfig(**{**base, **changes})


def rollout(cfg: TrainConfig, choose) -> tuple[float, list[np.ndarray], list[np.ndarray]]:
    """Mean episode latency of one episode of every env acting with ``choose(teacher, obs)``, plus the visited
    raw observations and the teacher's labels."""
    venv = VecNormalize(make_vec_env(cfg), norm_reward=False)
    modes, inner = vector_parts(venv)
    teacher = OracleCallTeacher(modes, inner)
    venv.seed(123)
    obs = venv.reset()
    latencies, seen, labels = [], [], []
    for _ in range(round(cfg.episode_s / cfg.decision_interval_s)):
        target = teacher.calls()
        seen.append(venv.get_original_obs().copy())
        labels.append(target)
        obs, _, _, infos = venv.step(choose(target, obs))
        latencies += [i["episode_metrics"]["latency_mean_s"] for i in infos if "episode_metrics" in i]
    venv.close()
    return float(np.nanmean(latencies)), seen, labels


def test_the_teacher_is_privileged_and_serves_trays_almost_at_once() -> None:
    """Acting on the teacher's calls beats never calling by far (the paper preset: 2 pickers, 1 robot)."""
    cfg = tiny(episode_s=1800.0, imitation_timesteps=0)
    taught, _, labels = rollout(cfg, lambda target, obs: target)
    idle, _, _ = rollout(cfg, lambda target, obs: np.zeros_like(target))
    assert taught < 0.25 * idle, (taught, idle)
    calls = np.concatenate(labels)
    assert 0.0 < calls.mean() < 0.5  # it calls for some pickers some of the time, not always


def test_discounted_returns_reset_at_episode_ends_and_bootstrap_the_tail() -> None:
    rewards = np.array([[1.0], [1.0], [1.0]])
    dones = np.array([[0.0], [1.0], [0.0]])
    out = discounted_returns(rewards, dones, np.array([10.0]), gamma=0.5)
    np.testing.assert_allclose(out[:, 0], [1.5, 1.0, 6.0])


def test_imitation_teaches_the_student_the_teachers_calls() -> None:
    """After a few DAgger rounds the policy (perceived observations only) agrees with the teacher's calls far
    more often than the untrained one, which almost never calls."""
    cfg = tiny(n_envs=8, episode_s=300.0, imitation_timesteps=8 * 60 * 6)
    torch.manual_seed(0)
    venv = VecNormalize(make_vec_env(cfg), gamma=cfg.gamma)
    model = build_model(cfg, venv, None)
    venv.seed(7)
    rows = imitate(model, venv, cfg, log=lambda _: None)
    assert len(rows) == 6 and rows[0]["beta"] == 1.0 and rows[-1]["beta"] < 1.0
    venv.training = False

    def agreement(policy_model) -> float:
        _, seen, labels = rollout(cfg, lambda target, obs: target)
        obs, target = np.concatenate(seen), np.concatenate(labels)
        act, _ = policy_model.predict(venv.normalize_obs(obs), deterministic=True)
        np.testing.assert_array_equal(student_actions(policy_model.policy, venv.normalize_obs(obs)), act)
        positives = target == 1
        return float((act[positives] == 1).mean())

    fresh = build_model(cfg, venv, None)
    assert agreement(model) > agreement(fresh) + 0.3
    venv.close()


def test_training_with_imitation_is_deterministic_and_scores_on_the_single_env(tmp_path: Path) -> None:
    cfg = tiny(imitation_lr=1e-2)
    from stable_baselines3 import PPO

    runs = [train(cfg, tmp_path / f"run{k}", progress=False, log=lambda _: None) for k in range(2)]
    weights = [PPO.load(r.model_path, device="cpu").policy.state_dict() for r in runs]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    histories = [json.loads((r.out / "progress.json").read_text()) for r in runs]
    rounds = histories[0]["imitation"]
    clocks = {"wall_s", "rollout_s", "fit_s"}
    timeless = [[{k: v for k, v in r.items() if k not in clocks} for r in h["imitation"]] for h in histories]
    assert timeless[0] == timeless[1]
    assert [r["round"] for r in rounds] == [0, 1, 2] and all(r["wall_s"] >= 0 for r in rounds)
    assert histories[0]["evaluations"][0]["timesteps"] == 0  # validated right after imitation, before RL
    assert histories[0]["evaluations"] == histories[1]["evaluations"]
    res = evaluate(EvaluationSpec(agent=f"ppo:{runs[0].model_path}", scenario="paper", obs="confusion", episodes=1,
                                  episode_s=600.0), progress=False)
    assert res.episodes[0]["dispatches"] > 0  # the imitated policy calls robots


def test_imitation_needs_the_native_env_call_actions_and_an_actor_critic(tmp_path: Path, capsys) -> None:
    with pytest.raises(ConfigError, match="imitation_timesteps needs vector 'native'"):
        tiny(vector="sync")
    with pytest.raises(ConfigError, match="action 'call'"):
        tiny(action="residual")
    with pytest.raises(ConfigError, match="algo ppo / a2c / maskable-ppo"):
        tiny(algo="recurrent-ppo")
    with pytest.raises(ConfigError, match="imitation_lead_s"):
        tiny(imitation_lead_s=-1.0)
    code = main(["train", "--algo", "ppo", "--vector", "sync", "--imitation-timesteps", "100", "--scenario", "paper",
                 "--out", str(tmp_path / "run"), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "imitation_timesteps" in err[0]


def test_a_resumed_run_does_not_imitate_again(tmp_path: Path) -> None:
    from dataclasses import replace

    cfg = tiny(imitation_timesteps=4 * 120)
    train(cfg, tmp_path / "run", progress=False, log=lambda _: None)
    lines: list[str] = []
    result = train(replace(cfg, timesteps=128), tmp_path / "run", resume=True, progress=False, log=lines.append)
    history = json.loads((tmp_path / "run" / "progress.json").read_text())
    assert result.timesteps >= 128 and len(history["imitation"]) == 1
    assert not any("imitation" in line for line in lines)
