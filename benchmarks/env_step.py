"""Env throughput: TrayDispatch-v0 steps/s beside CartPole-v1 measured in the same run, printed as a ratio.

Run: ``.venv/bin/python -m benchmarks.env_step`` (or ``make bench``). Goal: >= 0.25 of CartPole's raw rate.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import harvestsim  # noqa: F401  (registers the env)
from envs import TrayDispatchEnv


def raw_rate(env: gym.Env, steps: int, seed: int = 0) -> float:
    """Steps/s of ``env.step`` with a fixed valid action, resetting on episode end (the reset is timed too)."""
    env.reset(seed=seed)
    action = env.action_space.sample() * 0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def random_agent_rate(env_id: str, steps: int, **kwargs: object) -> float:
    """Steps/s of a random agent through ``gym.make`` (its checker / order-enforcing / time-limit wrappers)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def replay_vs_oracle(steps: int, repeats: int, library: str) -> None:
    """Replay-source step cost next to the oracle source's, same scenario, same run (goal: <= 1.5x)."""
    from harvestsim.errors import UserInputError

    try:
        replay = TrayDispatchEnv("polytunnel", obs_source="replay", obs_kwargs={"library": library})
        replay.reset(seed=0)
    except UserInputError as exc:
        print(f"replay vs oracle: skipped ({exc})")
        return
    oracle_rate = max(raw_rate(TrayDispatchEnv("polytunnel", obs_source="oracle"), steps) for _ in range(repeats))
    replay_rate = max(raw_rate(replay, steps) for _ in range(repeats))
    print(f"replay ({library!r} library) vs oracle, polytunnel: {replay_rate:.0f} vs {oracle_rate:.0f} steps/s, "
          f"replay costs {oracle_rate / replay_rate:.2f}x oracle (goal <= 1.5x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3, help="best of N (least disturbed) runs")
    parser.add_argument("--library", default="default", help="clip library for the replay measurement")
    args = parser.parse_args()
    rows = []
    cart = max(raw_rate(gym.make("CartPole-v1").unwrapped, args.steps * 4) for _ in range(args.repeats))
    for preset in ("paper", "polytunnel", "orchard"):
        for obs in ("oracle", "confusion"):
            rate = max(raw_rate(TrayDispatchEnv(preset, obs_source=obs), args.steps) for _ in range(args.repeats))
            rows.append((f"TrayDispatch {preset}/{obs}", rate, rate / cart))
    default_rate = next(rate for name, rate, _ in rows if name == "TrayDispatch polytunnel/confusion")  # env defaults
    print(f"{'env (raw env.step, 5 s decisions = 5 ticks)':<46}{'steps/s':>10}{'x CartPole':>12}")
    print(f"{'CartPole-v1':<46}{cart:>10.0f}{1.0:>12.3f}")
    for name, rate, ratio in rows:
        print(f"{name:<46}{rate:>10.0f}{ratio:>12.3f}")
    print(f"\nsimulated seconds per wall second (polytunnel/confusion): {default_rate * 5:.0f}")
    wrapped = random_agent_rate("harvestsim/TrayDispatch-v0", 1000, obs_source="confusion")
    cart_wrapped = random_agent_rate("CartPole-v1", 1000)
    print(f"random agent, 1000 steps under gym.make wrappers: TrayDispatch {wrapped:.0f} steps/s, "
          f"CartPole {cart_wrapped:.0f} steps/s, ratio {wrapped / cart_wrapped:.3f}")
    replay_vs_oracle(args.steps, args.repeats, args.library)
    ratio = default_rate / cart
    verdict = "meets" if ratio >= 0.25 else "misses"
    print(f"default TrayDispatch-v0 / CartPole-v1 = {ratio:.3f} ({verdict} the 0.25 goal)")


if __name__ == "__main__":
    main()
