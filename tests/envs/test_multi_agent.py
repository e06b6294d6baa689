"""The PettingZoo ParallelEnv: API test, per-agent masks, and the same episode as the single env."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from envs import TrayDispatchEnv
from envs.multi_agent import TrayDispatchParallelEnv, parallel_env

KW = {"scenario": "paper", "obs_source": "confusion", "episode_s": 60.0}


def test_passes_pettingzoo_parallel_api_test() -> None:
    parallel_api_test(parallel_env(**KW), num_cycles=40)


def test_seeding_is_deterministic() -> None:
    """Same seed, same observations and rewards (pettingzoo's parallel_seed_test compares infos with NaN-unsafe
    equality, and a short shift's episode_metrics hold NaN latencies when no tray was collected)."""

    def episode(seed: int) -> tuple[np.ndarray, list[float]]:
        env = parallel_env(**KW)
        obs, _ = env.reset(seed=seed)
        seen, rewards = [obs["robot_0"]["observation"]], []
        while env.agents:
            obs, rew, *_ = env.step({a: 1 for a in env.agents})
            if obs:
                seen.append(obs["robot_0"]["observation"])
            rewards.append(rew["robot_0"])
        return np.stack(seen), rewards

    a, b, c = episode(3), episode(3), episode(4)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0], c[0])


def test_agents_spaces_and_masks_match_the_single_env() -> None:
    env = TrayDispatchParallelEnv(scenario="polytunnel", obs_source="confusion", episode_s=60.0)
    single = TrayDispatchEnv(scenario="polytunnel", obs_source="confusion", episode_s=60.0)
    obs, _ = env.reset(seed=2)
    assert env.agents == [f"robot_{j}" for j in range(single.n_robots)]
    flat, _ = single.reset(seed=2)
    masks = single.action_masks().reshape(single.n_robots, -1)
    for j, agent in enumerate(env.agents):
        assert env.action_space(agent).n == single.n_pickers + 1
        assert np.array_equal(obs[agent]["observation"][: flat.size], flat)
        assert obs[agent]["observation"][flat.size + j] == 1.0 and obs[agent]["observation"][flat.size:].sum() == 1
        assert np.array_equal(obs[agent]["action_mask"].astype(bool), masks[j])
        assert np.array_equal(env.action_masks()[agent], masks[j])
    assert np.array_equal(env.state(), flat)


def test_an_episode_equals_the_single_env_with_the_same_orders() -> None:
    env, single = parallel_env(**KW), TrayDispatchEnv(**KW)
    obs, _ = env.reset(seed=5)
    single.reset(seed=5)
    rng = np.random.default_rng(1)
    total = 0.0
    while env.agents:
        actions = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rewards, terms, _, infos = env.step(actions)
        flat, reward, terminated, _, info = single.step(np.array([actions[a] for a in sorted(actions)]))
        assert all(r == reward for r in rewards.values()) and all(t == terminated for t in terms.values())
        total += reward
        if terminated:
            assert not env.agents and infos["robot_0"]["episode_metrics"].keys() == info["episode_metrics"].keys()
        else:
            assert np.array_equal(env.state(), flat)
    assert total < 0.0


def test_dict_observation_is_refused() -> None:
    with pytest.raises(ValueError, match="dict_observation"):
        parallel_env(dict_observation=True, **KW)
