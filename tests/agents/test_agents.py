"""Dispatch agents: SB3 evaluate_policy compatibility, robot-choice rules, predictive learning, sim validity."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy

from agents import (
    BFLDispatcher,
    EvaluationSpec,
    PredictiveDispatcher,
    available_agents,
    evaluate,
    make_agent,
)
from agents.evaluation import make_env, mean_ci, run_episode
from envs import TrayDispatchEnv
from harvestsim.errors import ConfigError, UserInputError
from harvestsim.world import ScenarioConfig


@pytest.mark.parametrize("name", available_agents())
def test_every_agent_works_with_sb3_evaluate_policy(name: str) -> None:
    env = make_env(EvaluationSpec(agent=name, scenario="paper", obs="confusion", episode_s=300.0))
    agent = make_agent(name, env)
    mean, std = evaluate_policy(agent, env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean) and mean <= 0.0 and std >= 0.0


def _env_with_full_tray(n_robots: int) -> TrayDispatchEnv:
    sc = ScenarioConfig.preset("polytunnel")
    env = TrayDispatchEnv(sc.replace(robots=sc.robots.replace(n_robots=n_robots)), obs_source="oracle")
    env.reset(seed=0)
    return env


def _call_for(env: TrayDispatchEnv, picker: int, agent: BFLDispatcher) -> np.ndarray:
    """Make ``picker`` perceived NP long after its last collection, everyone else P; return the agent's action."""
    obs = env._observation().copy()
    decoded = env.layout.decode(obs)
    decoded.pickers[:, 0] = 0.0
    decoded.pickers[:, 3] = 1.0
    decoded.pickers[picker, 0] = 1.0
    flat = np.concatenate([decoded.pickers.reshape(-1), decoded.robots.reshape(-1), [decoded.shift_elapsed]])
    return agent.predict(flat.astype(np.float32))[0]


def test_bfl_robot_choices() -> None:
    env = _env_with_full_tray(n_robots=3)
    # robot 2 stands next to picker 11; robots 0 and 1 are at the station
    env.world.robots[2].position = env.world.pickers[11].position
    lex = _call_for(env, 11, BFLDispatcher(env, "lexicographical"))
    near = _call_for(env, 11, BFLDispatcher(env, "nearest"))
    assert lex.tolist() == [12, 0, 0]
    assert near.tolist() == [0, 0, 12]
    uniform = BFLDispatcher(env, "uniform_utilisation")
    uniform._memory[0] = {"queue": [], "work": np.array([5.0, 1.0, 3.0])}
    assert _call_for(env, 11, uniform).tolist() == [0, 12, 0]


def test_bfl_serves_calls_first_come_first_served() -> None:
    env = _env_with_full_tray(n_robots=1)
    agent = BFLDispatcher(env, "nearest")
    _call_for(env, 4, agent)  # picker 4 calls first; the only robot goes to it
    obs = env._observation().copy()
    decoded = env.layout.decode(obs)
    agent._memory[0]["queue"] = [4]
    decoded.pickers[:, 0] = 0.0
    decoded.pickers[:, 3] = 1.0
    decoded.pickers[[1, 4], 0] = 1.0  # now picker 1 calls too, but picker 4 was first
    flat = np.concatenate([decoded.pickers.reshape(-1), decoded.robots.reshape(-1), [decoded.shift_elapsed]])
    assert agent.predict(flat.astype(np.float32))[0].tolist() == [5]


def test_bfl_does_not_call_right_after_a_collection() -> None:
    env = _env_with_full_tray(n_robots=1)
    agent = BFLDispatcher(env, refractory_s=60.0)
    obs = env._observation().copy()
    decoded = env.layout.decode(obs)
    decoded.pickers[:, 0] = 1.0
    decoded.pickers[:, 3] = 10.0 / 1800.0  # every tray was taken 10 s ago
    flat = np.concatenate([decoded.pickers.reshape(-1), decoded.robots.reshape(-1), [decoded.shift_elapsed]])
    assert agent.predict(flat.astype(np.float32))[0].tolist() == [0]


def test_predictive_learns_each_pickers_fill_time_from_perception() -> None:
    env = make_env(EvaluationSpec(agent="predictive", scenario="paper", obs="oracle", episode_s=3600.0))
    agent = PredictiveDispatcher(env)
    run_episode(env, agent, seed=0)
    memory = agent._memory[0]
    assert memory["count"].min() >= 2  # several trays per picker were seen
    estimate = agent.estimate_fill_s(memory)
    true_means = np.array([p.klass.fill_time_mean_s for p in env.world.pickers])
    assert estimate[0] < estimate[1]  # the fast picker is learnt to be faster than the medium one
    assert np.all(np.abs(estimate - true_means) < 0.25 * true_means)


def test_predictive_roster_prior_is_each_pickers_class_mean_and_calls_before_the_tray_fills() -> None:
    env = make_env(EvaluationSpec(agent="predictive:roster", scenario="polytunnel", obs="oracle", episode_s=1800.0))
    agent = make_agent("predictive:roster", env)
    assert isinstance(agent, PredictiveDispatcher) and agent.prior == "roster"
    classes = [env.scenario.pickers.picker_class(i).fill_time_mean_s for i in range(env.n_pickers)]
    np.testing.assert_allclose(agent.estimate_fill_s(agent.new_memory()), classes)  # before any collection
    assert len(set(classes)) == 3  # fast, medium and slow pickers get their own priors
    plain = PredictiveDispatcher(env)
    np.testing.assert_allclose(plain.estimate_fill_s(plain.new_memory()), 692.1)
    roster, medium = (run_episode(env, a, seed=0) for a in (agent, plain))
    assert roster["invalid_actions"] == 0
    assert roster["latency_p50_s"] < medium["latency_p50_s"]  # it calls earlier, so half its trays wait less
    with pytest.raises(ConfigError, match="prior = 'crew'"):
        PredictiveDispatcher(env, prior="crew")


def _efficiency_and_latency(agent: str, n_robots: int | None = None, seeds: range = range(3)) -> tuple[float, float]:
    spec = EvaluationSpec(agent=agent, scenario="polytunnel", obs="oracle")
    env = make_env(spec)
    if n_robots is not None:
        sc = env.scenario
        env = TrayDispatchEnv(sc.replace(robots=sc.robots.replace(n_robots=n_robots)), obs_source="oracle")
    policy = make_agent(agent, env)
    runs = [run_episode(env, policy, seed) for seed in seeds]
    return float(np.mean([r["picker_efficiency"] for r in runs])), float(np.mean([r["latency_mean_s"] for r in runs]))


def test_sim_validity_robots_help_and_more_robots_cut_latency() -> None:
    manual_eff, _ = _efficiency_and_latency("no-robots")
    bfl_eff, bfl_latency = _efficiency_and_latency("bfl")
    oracle_eff, oracle_latency = _efficiency_and_latency("oracle")
    assert bfl_eff > manual_eff
    assert oracle_eff > bfl_eff and oracle_latency < bfl_latency  # the privileged lower bound
    latencies = [_efficiency_and_latency("bfl", n, seeds=range(2))[1] for n in (2, 4, 6)]
    assert latencies[0] > latencies[1] > latencies[2]


def test_random_agent_only_sends_valid_orders() -> None:
    result = evaluate(EvaluationSpec(agent="random", scenario="paper", obs="oracle", episodes=1, episode_s=600.0),
                      progress=False)
    assert result.episodes[0]["invalid_actions"] == 0


def test_no_robots_baseline_leaves_robots_parked() -> None:
    result = evaluate(EvaluationSpec(agent="no-robots", scenario="paper", obs="oracle", episodes=1), progress=False)
    ep = result.episodes[0]
    assert ep["robot_distance_m"] == 0 and ep["robot_trays"] == 0 and ep["manual_trays"] >= 4


def test_mean_ci_and_unknown_agent() -> None:
    s = mean_ci(np.array([1.0, 2.0, 3.0, np.nan]))
    assert s["mean"] == pytest.approx(2.0) and s["n"] == 3
    assert s["ci95"] == pytest.approx(4.302653 * 1.0 / np.sqrt(3), rel=1e-5)
    with pytest.raises(UserInputError, match="unknown agent 'smart'"):
        make_agent("smart", make_env(EvaluationSpec(scenario="paper")))
