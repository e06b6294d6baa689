"""The vector env against the single env on a fully random scenario: fed a vector world's random streams
(``envs.vector.rng.VectorWorldStreams``), the single env must give the same episode step for step, so any porting
difference in the world, the dispatch rules, the replay source or the perception summary shows as a mismatch,
not as a small shift in a distribution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import TrayDispatchEnv
from envs.layout import PICKER_FEATURES, ROBOT_FEATURES
from envs.vector import TrayDispatchVectorEnv
from envs.vector.rng import SplitMixGenerator, VectorWorldStreams, seed_states, uniform

N_WORLDS, SEED = 3, 40


def _calls(obs: np.ndarray, masks: np.ndarray, n_p: int, n_r: int, rng: np.random.Generator) -> np.ndarray:
    """Serve the longest perceived NP run (>= 15 s) with a free robot, plus 10 % random orders (redirects,
    conflicts, invalid ones): dispatches, early arrivals, give-ups and exchanges all happen."""
    f = len(PICKER_FEATURES)
    pick = obs[:, : n_p * f].reshape(len(obs), n_p, f)
    score = np.where((pick[:, :, 0] == 1.0) & (pick[:, :, 2] * 1800.0 >= 15.0), pick[:, :, 2] + 1.0, 0.0)
    robots = obs[:, n_p * f : n_p * f + n_r * len(ROBOT_FEATURES)].reshape(len(obs), n_r, -1)
    busy = robots[:, :, ROBOT_FEATURES.index("state_to_picker")] > 0.5
    masks = masks.reshape(len(obs), n_r, n_p + 1)
    taken = pick[:, :, 6] > 0.5
    act = np.zeros((len(obs), n_r), np.int64)
    for j in range(n_r):
        s = np.where(masks[:, j, 1:] & ~taken & ~busy[:, j, None], score, 0.0)
        best = s.argmax(axis=1)
        go = s[np.arange(len(obs)), best] > 0
        act[go, j] = best[go] + 1
        taken[np.flatnonzero(go), best[go]] = True
    noise = rng.random(act.shape) < 0.1
    return np.where(noise, rng.integers(0, n_p + 2, act.shape), act)


def _same(a, b) -> bool:
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(float(b))
    return a == b


def test_splitmix_generator_draws_what_the_kernels_draw() -> None:
    state = seed_states([7], 2)[0].copy()
    gen = SplitMixGenerator(int(state[1]))
    assert [gen.random() for _ in range(5)] == [uniform(state, 1) for _ in range(5)]
    assert gen.state == int(state[1])


@pytest.mark.parametrize("source", ["oracle", "replay"])
def test_single_env_on_the_vector_streams_gives_the_same_episodes(source: str) -> None:
    kw = dict(scenario="polytunnel", obs_source=source, episode_s=900.0)  # walks, breaks, spreads: all random
    vec = TrayDispatchVectorEnv(N_WORLDS, **kw)
    singles = [TrayDispatchEnv(**kw) for _ in range(N_WORLDS)]
    vobs, _ = vec.reset(seed=SEED)
    sobs = []
    for i, env in enumerate(singles):
        env.np_random = VectorWorldStreams(SEED + i)  # reset() without a seed spawns its streams from here
        sobs.append(env.reset()[0])
    assert np.array_equal(vobs, np.stack(sobs))
    rng = np.random.default_rng(0)
    totals = {"dispatches": 0, "false_dispatches": 0, "early_arrivals": 0, "conflicts": 0, "invalid_actions": 0}
    for t in range(round(900.0 / 5.0)):
        masks = vec.action_masks()
        assert np.array_equal(masks, np.stack([env.action_masks() for env in singles])), t
        actions = _calls(vobs, masks, vec.n_pickers, vec.n_robots, rng)
        vobs, vrew, vterm, _, vinfo = vec.step(actions)
        for i, env in enumerate(singles):
            obs, reward, term, _, info = env.step(actions[i])
            assert np.array_equal(vobs[i], obs), (t, i, np.flatnonzero(vobs[i] != obs))
            assert vrew[i] == reward and vterm[i] == term, (t, i)
            if term:
                metrics = info["episode_metrics"]
                got = {k: vinfo["episode_metrics"][k][i] for k in metrics}
                assert all(_same(metrics[k], got[k]) for k in metrics), {k: (metrics[k], got[k]) for k in metrics}
                for k in totals:
                    totals[k] += metrics[k]
    assert vterm.all()
    assert all(v > 0 for v in totals.values()), totals  # the episodes exercised every rule compared here
