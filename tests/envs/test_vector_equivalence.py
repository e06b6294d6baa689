"""The vector env against the single env (the readable reference): identical episodes when nothing is random."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from envs import TrayDispatchEnv
from envs.vector import TrayDispatchVectorEnv
from harvestsim.world import FieldConfig, PickerConfig, RobotConfig, ScenarioConfig
from harvestsim.world.config import FAST, MEDIUM, SLOW


def deterministic_scenario() -> ScenarioConfig:
    """Every random draw switched off: fill-time std 0, no walks or breaks, no start spreads; short rows and a
    short manual wait so turns, manual carrying, redirects and conflicts all happen in a few minutes."""
    classes = tuple(replace(k, fill_time_std_s=0.0) for k in (FAST, MEDIUM, SLOW))
    return ScenarioConfig(
        name="deterministic",
        field=FieldConfig(n_rows=3, row_length_m=12.0, row_spacing_m=2.0, station_positions_m=(0.0, 9.0)),
        pickers=replace(PickerConfig(), n_pickers=5, class_mix=classes, walk_rate_per_h=0.0, break_rate_per_h=0.0,
                        start_spread=0.0, start_position_spread=0.0, start_anywhere=False, manual_wait_s=40.0,
                        fill_time_scale=0.25, turn_duration_s=7.0),
        robots=RobotConfig(n_robots=3, capacity_trays=2, speed_mps=0.8, unload_time_s=6.0, max_wait_at_picker_s=25.0),
    )


def _same(a, b) -> bool:
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float | np.floating) and math.isnan(b)
    return a == b


def _actions(rng: np.random.Generator, mask: np.ndarray, n_robots: int) -> np.ndarray:
    """Random orders mostly among the allowed ones, sometimes an invalid one (ignored and counted)."""
    mask = mask.reshape(n_robots, -1)
    out = np.zeros(n_robots, np.int64)
    for j in range(n_robots):
        u = rng.random()
        if u < 0.1:
            out[j] = rng.integers(0, mask.shape[1] + 2)  # maybe invalid
        elif u < 0.6:
            out[j] = rng.choice(np.flatnonzero(mask[j]))
    return out


@pytest.mark.parametrize("activity_probabilities", [False, True])
def test_identical_episodes_on_a_deterministic_scenario(activity_probabilities: bool) -> None:
    kw = dict(scenario=deterministic_scenario(), obs_source="oracle", episode_s=400.0, decision_interval_s=4.0,
              activity_probabilities=activity_probabilities)
    n = 2
    vec = TrayDispatchVectorEnv(n, **kw)
    singles = [TrayDispatchEnv(**kw) for _ in range(n)]
    rngs = [np.random.default_rng(10 + i) for i in range(n)]
    vobs, _ = vec.reset(seed=3)
    sobs = [env.reset(seed=100 + i)[0] for i, env in enumerate(singles)]
    assert np.array_equal(vobs, np.stack(sobs))
    steps = round(400.0 / 4.0)
    seen = {"conflicts": 0, "invalid_actions": 0, "manual_trays": 0, "false_dispatches": 0}
    for t in range(steps + 3):  # past the end: NEXT_STEP autoreset gives the reset observation
        masks = vec.action_masks()
        assert np.array_equal(masks, np.stack([env.action_masks() for env in singles])), t
        actions = np.stack([_actions(rngs[i], masks[i], vec.n_robots) for i in range(n)])
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(actions)
        for i, env in enumerate(singles):
            if t == steps:  # the vector env resets this world now (its action is ignored)
                obs, info = env.reset(seed=0)
                reward, term = 0.0, False
            else:
                obs, reward, term, _, info = env.step(actions[i])
            assert np.array_equal(vobs[i], obs), (t, i, np.flatnonzero(vobs[i] != obs))
            assert vrew[i] == reward and vterm[i] == term and not vtrunc[i], (t, i)
            for key in ("time_s", "invalid_actions", "conflicts"):
                assert vinfo[key][i] == info[key], (t, key)
            if term:
                assert vinfo["_episode_metrics"][i]
                metrics = info["episode_metrics"]
                got = {k: vinfo["episode_metrics"][k][i] for k in metrics}
                assert set(metrics) == {k for k in vinfo["episode_metrics"] if not k.startswith("_")}
                assert all(_same(metrics[k], got[k]) for k in metrics), {k: (metrics[k], got[k]) for k in metrics}
                for k in seen:
                    seen[k] += metrics[k]
            else:
                assert "_episode_metrics" not in vinfo or not vinfo["_episode_metrics"][i]
    assert all(v > 0 for v in seen.values()), seen  # the scenario exercised every rule compared here


def test_dict_observation_matches_the_single_env() -> None:
    kw = dict(scenario=deterministic_scenario(), obs_source="oracle", episode_s=40.0, dict_observation=True)
    vec, single = TrayDispatchVectorEnv(2, **kw), TrayDispatchEnv(**kw)
    vobs, _ = vec.reset(seed=0)
    sobs, _ = single.reset(seed=0)
    assert vec.single_observation_space == single.observation_space
    assert vec.observation_space.contains(vobs)
    for _ in range(3):
        vobs, *_ = vec.step(np.ones((2, vec.n_robots), np.int64))
        sobs, *_ = single.step(np.ones(vec.n_robots, np.int64))
    for key, value in sobs.items():
        assert np.array_equal(vobs[key][1], value), key
