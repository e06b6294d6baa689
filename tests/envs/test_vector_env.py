"""TrayDispatchVectorEnv: Gymnasium vector API (spaces, dtypes, autoreset modes, seeding), registration, the
batched confusion source's error law, bad options."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import harvestsim  # noqa: F401  (registers the env)
from envs import TrayDispatchEnv
from envs.vector import TrayDispatchVectorEnv
from harvestsim.errors import ConfigError

KW = dict(scenario="paper", obs_source="confusion", episode_s=20.0)  # 4 steps an episode


def _equal(a, b) -> bool:
    """Exact equality of nested step results, NaN equal to NaN (latencies of episodes without a collection)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def _rollout(env, seed, steps, actions_seed=0):
    rng = np.random.default_rng(actions_seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        out.append(env.step(rng.integers(0, env.n_pickers + 1, size=(env.num_envs, env.n_robots))))
    return out


def test_spaces_dtypes_and_shapes() -> None:
    env = TrayDispatchVectorEnv(3, scenario="polytunnel", obs_source="confusion", episode_s=60.0)
    single = TrayDispatchEnv("polytunnel", obs_source="confusion", episode_s=60.0)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space.shape == (3, 157) and env.action_space.shape == (3, 4)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert info["time_s"].shape == (3,) and info["_time_s"].all()
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert rew.shape == (3,) and rew.dtype == np.float64 and (rew <= 0).all()
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_ and not trunc.any()
    assert info["time_s"].tolist() == [5.0] * 3
    assert env.action_masks().shape == (3, 4 * 13) and env.action_masks().dtype == np.bool_
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP


def test_make_vec_returns_the_native_vector_env() -> None:
    env = gym.make_vec("harvestsim/TrayDispatch-v0", num_envs=4, vectorization_mode="vector_entry_point",
                       obs_source="oracle", scenario="paper", episode_s=30.0)
    assert isinstance(env.unwrapped, TrayDispatchVectorEnv) and env.num_envs == 4
    assert isinstance(env.metadata["autoreset_mode"], AutoresetMode)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (4, env.single_observation_space.shape[0])


def test_seeding_is_deterministic_and_per_world() -> None:
    a = _rollout(TrayDispatchVectorEnv(3, **KW), 5, 10)
    b = _rollout(TrayDispatchVectorEnv(3, **KW), 5, 10)
    c = _rollout(TrayDispatchVectorEnv(3, **KW), 6, 10)
    assert _equal(a, b)
    assert not _equal(a, c)
    # world i of reset(seed=s) is the world of seed s + i: the same whatever num_envs
    obs3 = np.stack([step[0] for step in a])
    one = TrayDispatchVectorEnv(1, **KW)
    obs1 = [one.reset(seed=6)[0]]
    rng = np.random.default_rng(0)
    for _ in range(10):
        act = rng.integers(0, one.n_pickers + 1, size=(3, one.n_robots))  # same draws as _rollout
        obs1.append(one.step(act[1:2])[0])
    assert np.array_equal(obs3[:, 1], np.concatenate(obs1))


def test_next_step_autoreset() -> None:
    env = TrayDispatchVectorEnv(2, **KW)
    env.reset(seed=0)
    idle = np.zeros((2, env.n_robots), np.int64)
    for _ in range(3):
        _, _, term, _, info = env.step(idle)
        assert not term.any() and "episode_metrics" not in info
    obs, _, term, _, info = env.step(idle)
    assert term.all() and info["_episode_metrics"].all()
    assert set(info["episode_metrics"]) >= {"latency_mean_s", "picker_efficiency", "false_dispatches",
                                            "_latency_mean_s", "invalid_actions", "conflicts"}
    assert obs[:, -1].tolist() == [1.0, 1.0]  # shift elapsed
    obs, rew, term, _, info = env.step(np.ones((2, env.n_robots), np.int64))  # ignored: the worlds reset
    assert obs[:, -1].tolist() == [0.0, 0.0] and rew.tolist() == [0.0, 0.0] and not term.any()
    assert info["time_s"].tolist() == [0.0, 0.0] and info["invalid_actions"].tolist() == [0, 0]
    _, _, term, _, info = env.step(idle)
    assert info["time_s"].tolist() == [5.0, 5.0]


def test_same_step_autoreset_gives_final_obs_and_info() -> None:
    nxt = TrayDispatchVectorEnv(2, **KW)
    same = TrayDispatchVectorEnv(2, **KW, autoreset_mode=AutoresetMode.SAME_STEP)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    for spelling in ("same_step", "SAME_STEP", "SameStep"):  # the names the error message offers work too
        assert TrayDispatchVectorEnv(1, **KW, autoreset_mode=spelling).autoreset_mode is AutoresetMode.SAME_STEP
    nxt.reset(seed=3)
    same.reset(seed=3)
    idle = np.zeros((2, nxt.n_robots), np.int64)
    for _ in range(3):
        a, b = nxt.step(idle), same.step(idle)
        assert data_equivalence(a[:4], b[:4], exact=True)
    last_n = nxt.step(idle)
    obs, rew, term, _, info = same.step(idle)
    assert term.all() and info["_final_obs"].all() and info["_final_info"].all()
    assert np.array_equal(np.stack(info["final_obs"]), last_n[0])
    assert np.array_equal(rew, last_n[1])
    assert info["final_info"]["time_s"].tolist() == [20.0, 20.0]
    final_metrics = info["final_info"]["episode_metrics"]
    assert np.array_equal(final_metrics["latency_mean_s"], last_n[4]["episode_metrics"]["latency_mean_s"],
                          equal_nan=True)
    assert obs[:, -1].tolist() == [0.0, 0.0] and info["time_s"].tolist() == [0.0, 0.0]  # already reset
    # and the next step continues from the reset like NEXT_STEP's reset step followed by a step
    nxt.step(idle)
    assert data_equivalence(same.step(idle)[:4], nxt.step(idle)[:4], exact=True)


def test_step_before_reset_and_bad_actions() -> None:
    env = TrayDispatchVectorEnv(2, **KW)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros((2, 1), np.int64))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(5, np.int64))  # wrong size: ignored and counted in every world
    assert info["invalid_actions"].tolist() == [1, 1]
    _, _, _, _, info = env.step(np.array([[7], [0]]))  # out of range in world 0 only
    assert info["invalid_actions"].tolist() == [2, 1]
    with pytest.raises(ValueError, match="not made of finite integers"):
        env.step(np.array([[0.5], [0.0]]))


@pytest.mark.parametrize("bad, match", [
    (dict(obs_source="camera"), "known: oracle, confusion, replay"),
    (dict(obs_source="live"), "known: oracle, confusion, replay"),
    (dict(num_envs=0), "num_envs"),
    (dict(autoreset_mode="disabled"), "autoreset_mode"),
    (dict(obs_kwargs={"sensitivity": 1.5}), "sensitivity"),
    (dict(episode_s=float("nan")), "episode_s"),
])
def test_bad_options_raise_config_error(bad, match) -> None:
    kw = {**KW, "num_envs": 2, **bad}
    with pytest.raises(ConfigError, match=match):
        TrayDispatchVectorEnv(**kw)


def test_confusion_source_keeps_its_error_law() -> None:
    """Drawn per error run, the FL stream still has the model's long-run rates and per-frame persistence."""
    sens, spec, pers = 0.85, 0.7, 0.6
    env = TrayDispatchVectorEnv(32, scenario="polytunnel", obs_source="confusion", episode_s=3600.0,
                                obs_kwargs=dict(sensitivity=sens, specificity=spec, persistence=pers), keep_labels=True)
    env.reset(seed=0)
    truths, labels = [], []
    for _ in range(60):
        env.step(np.ones((32, env.n_robots), np.int64))
        truths.append(np.repeat(env.state.codes == 0, env.scenario.frames_per_tick, axis=2))
        labels.append(env.state.labels.copy())
    truth = np.concatenate(truths, axis=2)
    fl = np.concatenate(labels, axis=2)
    assert truth.any() and (~truth).any()
    assert abs((fl[truth] == 1).mean() - sens) < 0.01
    assert abs((fl[~truth] == 0).mean() - spec) < 0.02
    err = (fl == 1) != truth
    same = truth[..., 1:] == truth[..., :-1]
    a, b = err[..., :-1][same].astype(float), err[..., 1:][same].astype(float)
    assert abs(np.corrcoef(a, b)[0, 1] - pers) < 0.02  # lag-1 autocorrelation of the error = persistence


def test_episode_metrics_of_many_worlds_equal_each_worlds_own() -> None:
    """The batched metrics (latency statistics grouped by count, sums column by column) give every world the
    floats that ``EpisodeMetrics`` gives it alone, whichever worlds finish together."""
    from envs.vector.metrics import finished_metrics
    from envs.vector.state import DIST, N_LAT
    from harvestsim.world import EpisodeMetrics

    env = TrayDispatchVectorEnv(24, scenario="polytunnel", obs_source="confusion", episode_s=1200.0)
    _, _, _, _, info = _rollout(env, seed=5, steps=round(1200.0 / 5.0), actions_seed=1)[-1]
    st, every = env.state, np.arange(env.num_envs)
    counts = st.wi[:, N_LAT]
    assert len(set(counts.tolist())) < env.num_envs and counts.min() > 0  # worlds share counts: groups of several
    together = finished_metrics(st, every, env.num_envs, env.cfg, env.source.kind)
    assert _equal(together, info["episode_metrics"])
    for e in every:
        alone = finished_metrics(st, np.array([e]), env.num_envs, env.cfg, env.source.kind)
        assert all(alone[k][e] == together[k][e] for k in alone if not k.startswith("_")), e
        stats = EpisodeMetrics.latency_stats(st.lat[e, : counts[e]].tolist())
        got = tuple(together[k][e] for k in ("latency_mean_s", "latency_p50_s", "latency_p95_s", "latency_max_s"))
        assert got == stats, e
        assert together["robot_distance_m"][e] == sum(st.rf[e, :, DIST].tolist())
