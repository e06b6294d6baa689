"""The batched replay source: runs on a clip library, deterministic per seed, same perception statistics as the
single env's ReplaySource on the same library."""

from __future__ import annotations

import numpy as np

from envs import TrayDispatchEnv
from envs.vector import TrayDispatchVectorEnv


def _kw(tiny_library, **extra):
    root, name, *_ = tiny_library
    return dict(scenario="polytunnel", obs_source="replay", obs_kwargs={"library": name, "root": str(root)},
                episode_s=60.0, **extra)


def _rates(codes: np.ndarray, fl: np.ndarray) -> np.ndarray:
    """(P(FL = P | picking), P(FL = NP | not picking), miss share) of frames with true codes ``codes``."""
    truth = codes == 0
    seen = fl >= 0
    return np.array([(fl[truth & seen] == 1).mean(), (fl[~truth & seen] == 0).mean(), 1 - seen.mean()])


def test_replay_runs_and_is_deterministic(tiny_library) -> None:
    def rollout(seed):
        env = TrayDispatchVectorEnv(3, **_kw(tiny_library, activity_probabilities=True))
        out = [env.reset(seed=seed)[0]]
        for _ in range(13):
            obs, *_ = env.step(np.ones((3, env.n_robots), np.int64))
            assert env.observation_space.contains(obs)
            out.append(obs)
        return out

    a, b, c = rollout(4), rollout(4), rollout(5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    act = np.stack(a)[:, :, -12 * 6 :].reshape(len(a), 3, 12, 6)
    assert np.allclose(act[1:].sum(axis=-1)[act[1:].sum(axis=-1) > 0], 1.0, atol=1e-4)  # distributions


def test_replay_episode_metrics_and_perception_match_the_single_env(tiny_library) -> None:
    kw = _kw(tiny_library)
    vec = TrayDispatchVectorEnv(16, **kw, keep_labels=True)
    vec.reset(seed=0)
    codes, labels = [], []
    for _ in range(12):
        _, _, term, _, info = vec.step(np.ones((16, vec.n_robots), np.int64))
        codes.append(np.repeat(vec.state.codes, vec.scenario.frames_per_tick, axis=2))
        labels.append(vec.state.labels.copy())
    assert term.all()
    metrics = info["episode_metrics"]
    assert metrics["_replay_jumps"].all() and (metrics["replay_jumps"] >= 12).all()
    assert {"replay_band_fallbacks", "replay_class_fallbacks"} <= set(metrics)
    vec_rates = _rates(np.concatenate(codes, axis=2), np.concatenate(labels, axis=2))
    s_codes, s_labels = [], []
    for seed in range(4):
        env = TrayDispatchEnv(**kw)
        env.reset(seed=seed)
        for _ in range(12):
            _, _, term, _, info = env.step(np.ones(vec.n_robots, np.int64))
            s_codes.append(np.repeat(env._codes, vec.scenario.frames_per_tick, axis=1))
            s_labels.append(env.source.streams.fl[env.source.last_positions])
        assert set(info["episode_metrics"]) == {k for k in metrics if not k.startswith("_")}
    single_rates = _rates(np.concatenate(s_codes, axis=1), np.concatenate(s_labels, axis=1))
    assert np.abs(vec_rates - single_rates).max() < 0.05, (vec_rates, single_rates)


def test_next_change_marks_the_end_of_every_label_run() -> None:
    from envs.vector.sources import next_change

    assert next_change(np.array([1, 1, 0, -1, -1, -1, 1], np.int8)).tolist() == [2, 2, 3, 6, 6, 6, 7]
    assert next_change(np.array([0], np.int8)).tolist() == [1]
    assert next_change(np.zeros(0, np.int8)).tolist() == []
