"""Native vector env throughput and fidelity: CartPole-v1, our single env and TrayDispatchVectorEnv at several N,
plus two-sample tests (200 single-env vs 2000 vector-env episodes) that the vector env's dynamics match the single
env's.

Run: ``.venv/bin/python -m benchmarks.vector_env`` (not a timed test; minutes). Targets (issue 14, 2 cores):
>= 1 M env-steps/s aggregate at the best N with ``confusion``, >= 300 k with ``replay``, >= 30x our single env.
Rates are the best of ``--repeats`` runs (the least disturbed: the machine is shared), each over whole episodes.
``--episodes 0`` skips the tests, ``--sizes 4096 --sources confusion`` times a subset.
"""

from __future__ import annotations

import argparse
import math
import time
import tracemalloc
from pathlib import Path

import gymnasium as gym
import numpy as np
from scipy import stats
from tqdm import tqdm

import harvestsim  # noqa: F401  (registers the env)
from benchmarks.env_step import raw_rate
from envs import TrayDispatchEnv
from envs.layout import PICKER_FEATURES, ROBOT_FEATURES
from envs.vector import TrayDispatchVectorEnv
from harvestsim.atomic import atomic_write_json, check_writable_file

DIST_KEYS = ("latency_mean_s", "picker_efficiency", "false_dispatches")


def vector_rate(env: TrayDispatchVectorEnv, env_steps: int, repeats: int) -> float:
    """Aggregate env-steps/s of ``env.step`` with a fixed valid action, best of repeats. Each timed run starts at a
    reset and covers whole episodes (about ``env_steps`` env-steps, at least one episode): a step's cost changes
    through a shift (trays fill, pickers wait and walk to the station). Before 2026-12-17 large N timed only the
    first ~150 steps of 720 (at N = 4096, one run: confusion 1.22x, replay 0.87x the whole-episode rate)."""
    per_episode = math.ceil(env.episode_s / env.reference.decision_interval_s - 1e-9)
    steps = per_episode * max(1, round(env_steps / (env.num_envs * per_episode)))
    action = np.zeros((env.num_envs, env.n_robots), np.int64)
    env.reset(seed=0)
    for _ in range(3):  # compile and warm the kernels
        env.step(action)
    best = np.inf
    for rep in range(repeats):
        env.reset(seed=rep)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = min(best, time.perf_counter() - start)
    return steps * env.num_envs / best


def traced_peak_bytes(n: int, source: str, threads: int | None) -> int:
    """Peak bytes Python allocates to build an N-world env and step it through a few steps (apart from the timed
    runs: tracemalloc slows every allocation, which cost the timed rates up to 1.5x before 2026-12-17)."""
    tracemalloc.start()
    env = TrayDispatchVectorEnv(n, scenario="polytunnel", obs_source=source, num_threads=threads, copy=True)
    action = np.zeros((n, env.n_robots), np.int64)
    env.reset(seed=0)
    for _ in range(3):
        env.step(action)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def call_on_np(obs: np.ndarray, masks: np.ndarray, n_pickers: int, n_robots: int) -> np.ndarray:
    """A batched rule used for the fidelity test: each robot not already on its way, in order, serves the unserved
    picker whose perceived NP has lasted longest (BFL says NP for >= 15 s). Same function for both envs (N = 1 for
    the single env)."""
    n = obs.shape[0]
    f = len(PICKER_FEATURES)
    pick = obs[:, : n_pickers * f].reshape(n, n_pickers, f)
    robots = obs[:, n_pickers * f : n_pickers * f + n_robots * len(ROBOT_FEATURES)].reshape(n, n_robots, -1)
    busy = robots[:, :, ROBOT_FEATURES.index("state_to_picker")] > 0.5
    score = np.where((pick[:, :, 0] == 1.0) & (pick[:, :, 2] * 1800.0 >= 15.0), pick[:, :, 2] + 1.0, 0.0)
    masks = masks.reshape(n, n_robots, n_pickers + 1)
    taken = pick[:, :, 6] > 0.5
    act = np.zeros((n, n_robots), np.int64)
    for j in range(n_robots):
        s = np.where(masks[:, j, 1:] & ~taken & ~busy[:, j, None], score, 0.0)
        best = s.argmax(axis=1)
        go = s[np.arange(n), best] > 0
        act[go, j] = best[go] + 1
        taken[np.flatnonzero(go), best[go]] = True
    return act


def single_episodes(source: str, episodes: int, episode_s: float) -> dict[str, list[float]]:
    env = TrayDispatchEnv("polytunnel", obs_source=source, episode_s=episode_s)
    out: dict[str, list[float]] = {k: [] for k in DIST_KEYS}
    for seed in tqdm(range(episodes), desc=f"single env, {source}", unit="episode"):
        obs, _ = env.reset(seed=10_000 + seed)
        done = False
        while not done:
            act = call_on_np(obs[None], env.action_masks()[None], env.n_pickers, env.n_robots)[0]
            obs, _, done, _, info = env.step(act)
        for k in DIST_KEYS:
            out[k].append(float(info["episode_metrics"][k]))
    return out


def vector_episodes(source: str, episodes: int, episode_s: float) -> dict[str, list[float]]:
    env = TrayDispatchVectorEnv(episodes, scenario="polytunnel", obs_source=source, episode_s=episode_s)
    obs, _ = env.reset(seed=20_000)
    while True:
        obs, _, term, _, info = env.step(call_on_np(obs, env.action_masks(), env.n_pickers, env.n_robots))
        if term.all():
            return {k: [float(v) for v in info["episode_metrics"][k]] for k in DIST_KEYS}


def distribution_tests(source: str, episodes: int, episode_s: float,
                       vector_episodes_n: int | None = None) -> list[dict[str, float | str]]:
    """KS and Mann-Whitney p per metric: ``episodes`` single-env episodes against ``vector_episodes_n`` (default the
    same number) vector-env ones; the vector side is cheap, so a larger sample there sharpens the test."""
    a = single_episodes(source, episodes, episode_s)
    b = vector_episodes(source, vector_episodes_n or episodes, episode_s)
    rows = []
    for k in DIST_KEYS:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        x, y = x[np.isfinite(x)], y[np.isfinite(y)]
        rows.append({"source": source, "metric": k, "single_mean": float(x.mean()), "vector_mean": float(y.mean()),
                     "ks_p": float(stats.ks_2samp(x, y).pvalue),
                     "mannwhitney_p": float(stats.mannwhitneyu(x, y).pvalue)})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="64,256,1024,4096", help="comma-separated num_envs")
    parser.add_argument("--sources", default="confusion,replay")
    parser.add_argument("--env-steps", type=int, default=200_000,
                        help="env-steps per timed vector run, rounded to whole episodes (at least one)")
    parser.add_argument("--repeats", type=int, default=3, help="best of N (least disturbed) runs")
    parser.add_argument("--threads", type=int, default=None, help="numba threads (default: one per core)")
    parser.add_argument("--episodes", type=int, default=200,
                        help="single-env episodes for the distribution tests (0: skip them)")
    parser.add_argument("--vector-episodes", type=int, default=2000, help="vector-env episodes for those tests")
    parser.add_argument("--episode-s", type=float, default=3600.0)
    parser.add_argument("--out", type=Path, default=None, help="also write the results as JSON here")
    args = parser.parse_args()
    if args.out is not None:
        check_writable_file(args.out)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    sources = [s.strip() for s in args.sources.split(",")]
    cart = max(raw_rate(gym.make("CartPole-v1").unwrapped, 20_000) for _ in range(args.repeats))
    single = {s: max(raw_rate(TrayDispatchEnv("polytunnel", obs_source=s), 3000) for _ in range(args.repeats))
              for s in sources}
    print(f"{'env (polytunnel, raw step, fixed action)':<44}{'steps/s':>12}{'x CartPole':>12}{'x single':>10}"
          f"{'bytes/env':>11}")
    print(f"{'CartPole-v1 (single)':<44}{cart:>12,.0f}{1.0:>12.2f}")
    for s in sources:
        print(f"{'TrayDispatchEnv ' + s:<44}{single[s]:>12,.0f}{single[s] / cart:>12.3f}{1.0:>10.1f}")
    rows = []
    for s in sources:
        for n in tqdm(sizes, desc=f"vector env, {s}", unit="size", leave=False):
            peak = traced_peak_bytes(n, s, args.threads)
            env = TrayDispatchVectorEnv(n, scenario="polytunnel", obs_source=s, num_threads=args.threads, copy=True)
            rate = vector_rate(env, args.env_steps, args.repeats)  # untraced: tracemalloc slows every allocation
            rows.append({"source": s, "num_envs": n, "steps_per_s": rate, "x_cartpole": rate / cart,
                         "x_single": rate / single[s], "state_bytes_per_env": env.memory_bytes() / n,
                         "peak_bytes_per_env": peak / n})
            print(f"{f'TrayDispatchVectorEnv {s} N={n}':<44}{rate:>12,.0f}{rate / cart:>12.2f}"
                  f"{rate / single[s]:>10.1f}{env.memory_bytes() / n:>11,.0f}  (traced peak {peak / n:,.0f})")
    for s, target in (("confusion", 1e6), ("replay", 3e5)):
        best = max((r for r in rows if r["source"] == s), key=lambda r: r["steps_per_s"], default=None)
        if best is not None:
            ok = best["steps_per_s"] >= target and best["x_single"] >= 30
            print(f"best {s}: {best['steps_per_s']:,.0f} env-steps/s at N={best['num_envs']} "
                  f"({best['x_single']:.0f}x single env; target >= {target:,.0f} and >= 30x: "
                  f"{'met' if ok else 'missed'})")
    tests = []
    for s in sources if args.episodes > 0 else ():
        tests += distribution_tests(s, args.episodes, args.episode_s, args.vector_episodes)
    if tests:
        print(f"\n{args.episodes} single-env vs {args.vector_episodes} vector-env episodes (polytunnel, "
              f"{args.episode_s:g} s, call-on-NP rule):")
        print(f"{'source':<11}{'metric':<20}{'single mean':>13}{'vector mean':>13}{'KS p':>8}{'MWU p':>8}")
    for t in tests:
        print(f"{t['source']:<11}{t['metric']:<20}{t['single_mean']:>13.3f}{t['vector_mean']:>13.3f}"
              f"{t['ks_p']:>8.3f}{t['mannwhitney_p']:>8.3f}")
    if args.out is not None:
        atomic_write_json(args.out, {"cartpole_steps_per_s": cart, "single_steps_per_s": single, "vector": rows,
                                     "distribution_tests": tests})


if __name__ == "__main__":
    main()
