"""Learned dispatch on ``replay`` observations with the native vector env vs the rule-based dispatchers (issue 14.4).

    python -m benchmarks.learned_vector                      # rules, 5 native seeds x 3 min, old path: ~24 min
    python -m benchmarks.learned_vector --seeds 3            # the same with 3 seeds: ~15 min
    python -m benchmarks.learned_vector --parts long,recurrent --long-minutes 10   # longer run, RecurrentPPO
    python -m benchmarks.learned_vector --parts rules,native --seeds 1 --minutes 1   # a 2-minute smoke run
    python -m benchmarks.learned_vector --parts rules,imitation         # DAgger from the oracle, 5 seeds x 3 min
    python -m benchmarks.learned_vector --parts rules,imitation-long --long-minutes 10   # one longer DAgger run

Parts (``--parts``, comma-separated): ``rules`` (BFL, predictive, call button, no robots, oracle dispatcher on the
test seeds), ``native`` (``--seeds`` training runs on ``TrayDispatchVectorEnv``, ``--n-envs`` worlds, ``--minutes``
wall each), ``sb3`` (the old path: SB3 SubprocVecEnv, ``--n-envs 2``, same budget, one seed), ``long`` (one native
run of ``--long-minutes``), ``recurrent`` (RecurrentPPO on the native env, ``--minutes``), ``imitation``
(``--seeds`` runs of DAgger from the privileged oracle, ``agents.learned.imitation``, then PPO in what is left of
``--minutes``, on ``--imitation-envs`` worlds), ``imitation-long`` (one such run of ``--long-minutes``).
Every policy is scored by ``agents.evaluate`` on the single env (test seeds 0, 1, ...; training and validation
seeds are disjoint). Writes ``results.json`` + ``results.csv`` to ``--out`` and the learning curves
(training-episode mean latency vs wall-clock seconds, per path) to ``docs/img/learning_curves_vector.png``.
The machine's cores may be shared: the numbers are wall-clock.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents import EvaluationSpec, evaluate
from agents.learned.config import TrainConfig
from agents.learned.training import train
from harvestsim.atomic import atomic_save_figure, atomic_write_json, atomic_write_text, check_writable_dir

RULES = ("bfl", "predictive", "predictive:roster", "call", "no-robots", "oracle")
PERCEPTION_RULES = ("bfl", "predictive", "predictive:roster")  # rules that see only the perceived (replay) observations
IMITATION_LONG_STEPS = 32 * 720 * 40  # 40 episodes of 32 worlds, or --long-minutes, whichever ends first
CURVES = Path("docs/img/learning_curves_vector.png")


class WallClockCurve(BaseCallback):
    """Records (wall seconds since start, timesteps, mean latency, return) for every finished training episode."""

    def __init__(self) -> None:
        super().__init__(verbose=0)
        self.t0 = time.perf_counter()
        self.rows: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if "episode" in info:
                latency = info.get("episode_metrics", {}).get("latency_mean_s", math.nan)
                self.rows.append({"wall_s": time.perf_counter() - self.t0, "timesteps": int(self.num_timesteps),
                                  "latency_mean_s": float(latency), "return": float(info["episode"]["r"])})
        return True


def ci95(values: list[float]) -> tuple[float, float]:
    """Mean and 95 % CI half-width (Student t) of finite values."""
    from scipy import stats

    arr = np.array([v for v in values if math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return math.nan, math.nan
    if arr.size == 1:
        return float(arr[0]), math.nan
    half = stats.t.ppf(0.975, arr.size - 1) * arr.std(ddof=1) / math.sqrt(arr.size)
    return float(arr.mean()), float(half)


def score(agent: str, episodes: int) -> list[float]:
    """Per-episode mean latency of ``agent`` on polytunnel / replay, test seeds 0 .. episodes - 1."""
    spec = EvaluationSpec(agent=agent, scenario="polytunnel", obs="replay", episodes=episodes, seed=0)
    return [float(e["latency_mean_s"]) for e in evaluate(spec, progress=False).episodes]


def base_config(args: argparse.Namespace) -> TrainConfig:
    return TrainConfig(
        algo=args.algo, scenario="polytunnel", obs="replay", n_envs=args.n_envs, vector="native",
        timesteps=10**8, max_minutes=args.minutes, n_steps=args.n_steps, batch_size=args.batch_size,
        n_epochs=args.n_epochs, learning_rate=args.learning_rate, ent_coef=args.ent_coef,
        eval_every=10**8, checkpoint_every=10**8, eval_episodes=1, torch_threads=args.torch_threads,
        picker_hidden=args.picker_hidden,
    )


def run(name: str, cfg: TrainConfig, out: Path, episodes: int) -> dict[str, Any]:
    """Train ``cfg`` into ``out / name`` with a wall-clock curve, then score the final policy on the test seeds."""
    curve = WallClockCurve()
    result = train(cfg, out / name, progress=False, log=lambda _: None, callbacks=[curve])
    latencies = score(f"{cfg.algo}:{result.model_path}", episodes)
    mean, half = ci95(latencies)
    rounds = json.loads((out / name / "progress.json").read_text()).get("imitation", [])
    imitation_s = rounds[-1]["wall_s"] if rounds else 0.0
    points = [{"wall_s": r["wall_s"], "timesteps": r["timesteps"], "latency_mean_s": r["latency_mean_s"]}
              for r in rounds if r["latency_mean_s"] is not None]  # DAgger rounds in which episodes ended
    points += [{**c, "wall_s": c["wall_s"] + imitation_s} for c in curve.rows]
    row = {"run": name, "algo": cfg.algo, "vector": cfg.vector, "n_envs": cfg.n_envs, "seed": cfg.seed,
           "imitation_timesteps": rounds[-1]["timesteps"] if rounds else 0, "imitation_wall_s": imitation_s,
           "timesteps": result.timesteps, "wall_s": round(result.wall_s, 1), "steps_per_s": result.steps_per_s,
           "latency_mean_s": mean, "latency_ci95_s": half, "curve": points}
    print(f"{name}: {row['imitation_timesteps']} imitation + {result.timesteps} RL steps in {result.wall_s:.0f} s, "
          f"test latency {mean:.1f} ± {half:.1f} s", flush=True)
    return row


def plot_curves(runs: list[dict[str, Any]], rules: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    colours = {"native": "C0", "sb3": "C3", "imitation": "C1"}
    labelled: set[str] = set()
    for r in runs:
        rows = [c for c in r["curve"] if math.isfinite(c["latency_mean_s"])]
        if not rows:
            continue
        steps = np.array([c["timesteps"] for c in rows])
        batches = np.unique(steps)  # the envs finish their episodes together: one point per batch of them
        t = np.array([np.mean([c["wall_s"] for c in rows if c["timesteps"] == b]) for b in batches])
        lat = np.array([np.mean([c["latency_mean_s"] for c in rows if c["timesteps"] == b]) for b in batches])
        k = max(1, min(8, len(lat) // 4))
        smooth = np.convolve(lat, np.ones(k) / k, mode="valid")
        kind = "recurrent" if r["algo"] == "recurrent-ppo" else r["vector"]
        kind = "imitation" if r.get("imitation_timesteps") else kind
        label = {"native": f"PPO, native vector env, {r['n_envs']} envs",
                 "sb3": f"PPO, old path (SB3, {r['n_envs']} envs)",
                 "recurrent": "RecurrentPPO, native",
                 "imitation": f"DAgger from the oracle (+ PPO), {r['n_envs']} envs: training episodes "
                              "(teacher share 0.5^episodes)"}[kind]
        ax.plot(t[k - 1:], smooth, color=colours.get(kind, "C2"), alpha=0.8, ls=":" if kind == "imitation" else "-",
                label=None if label in labelled else label)
        labelled.add(label)
        if kind == "imitation":  # the student alone, on the test seeds, at the end of its budget
            final = "DAgger: the final policy alone, test seeds"
            ax.plot([r["wall_s"]], [r["latency_mean_s"]], "o", color=colours["imitation"],
                    label=None if final in labelled else final)
            labelled.add(final)
    for i, name in enumerate(r for r in RULES if r in rules):
        ax.axhline(rules[name]["latency_mean_s"], ls=("--", ":", "-.")[i % 3], color=f"C{i + 4}", lw=1.2,
                   label=f"{name}: {rules[name]['latency_mean_s']:.0f} s (test seeds)")
    ax.set(xlabel="wall-clock seconds of training", ylabel="mean tray-collection latency (s), training episodes",
           title="Learned dispatch on polytunnel / replay observations")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", default="rules,native,sb3")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--minutes", type=float, default=3.0)
    p.add_argument("--long-minutes", type=float, default=10.0)
    p.add_argument("--episodes", type=int, default=10, help="test episodes per policy / rule")
    p.add_argument("--algo", default="ppo")
    p.add_argument("--n-envs", type=int, default=16)
    p.add_argument("--n-steps", type=int, default=256)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--n-epochs", type=int, default=10)
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--imitation-envs", type=int, default=64, help="worlds for the imitation part")
    p.add_argument("--imitation-threads", type=int, default=2, help="torch threads for the imitation part")
    p.add_argument("--imitation-lead", type=float, default=105.0,
                   help="seconds the teacher calls before the oracle would (105: predictive:roster's margin, "
                        "tuned on validation seeds; 0 = the oracle's own calls)")
    p.add_argument("--torch-threads", type=int, default=1)
    p.add_argument("--picker-hidden", type=int, default=64, help="width of the per-picker actor")
    p.add_argument("--out", type=Path, default=Path("runs/learned_vector"))
    p.add_argument("--curves", type=Path, default=CURVES)
    p.add_argument("--replot", type=Path, help="only redraw the curves from a results.json of an earlier run")
    args = p.parse_args(argv)
    if args.replot:
        saved = json.loads(args.replot.read_text())
        plot_curves(saved["runs"], saved["rules"], args.curves)
        print(f"curves: {args.curves}")
        return 0
    parts = set(args.parts.split(","))
    check_writable_dir(args.out)
    check_writable_dir(args.curves.parent)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = args.out / stamp
    results: dict[str, Any] = {"args": {k: str(v) for k, v in vars(args).items()}, "rules": {}, "runs": []}
    if "rules" in parts:
        for name in RULES:
            mean, half = ci95(score(name, args.episodes))
            results["rules"][name] = {"latency_mean_s": mean, "latency_ci95_s": half}
            print(f"{name}: {mean:.1f} ± {half:.1f} s", flush=True)
    cfg = base_config(args)
    if "native" in parts:
        for seed in range(args.seeds):
            results["runs"].append(run(f"native-s{seed}", replace(cfg, seed=seed), out, args.episodes))
    if "sb3" in parts:
        old = replace(cfg, vector="sb3", n_envs=2, n_steps=512, batch_size=256, n_epochs=10, torch_threads=1)
        results["runs"].append(run("sb3-s0", old, out, args.episodes))
    if "long" in parts:
        results["runs"].append(run("native-long-s0", replace(cfg, max_minutes=args.long_minutes), out, args.episodes))
    if "imitation" in parts or "imitation-long" in parts:
        dagger = replace(cfg, n_envs=args.imitation_envs, imitation_timesteps=10**8, learning_rate=1e-4,
                         torch_threads=args.imitation_threads, imitation_lead_s=args.imitation_lead)
        if "imitation" in parts:
            for seed in range(args.seeds):
                results["runs"].append(run(f"imitation-s{seed}", replace(dagger, seed=seed), out, args.episodes))
        if "imitation-long" in parts:
            long = replace(dagger, max_minutes=args.long_minutes, imitation_timesteps=IMITATION_LONG_STEPS)
            results["runs"].append(run("imitation-long-s0", long, out, args.episodes))
    if "recurrent" in parts:
        rec = replace(cfg, algo="recurrent-ppo", policy="auto", n_epochs=2)
        results["runs"].append(run("recurrent-s0", rec, out, args.episodes))
    summarise(results)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results, indent=1)
    header = ("run,algo,vector,n_envs,seed,imitation_timesteps,imitation_wall_s,timesteps,wall_s,steps_per_s,"
              "latency_mean_s,latency_ci95_s\n")
    lines = [",".join(str(r[k]) for k in header.strip().split(",")) for r in results["runs"]]
    atomic_write_text(out / "results.csv", header + "\n".join(lines) + "\n")
    if results["runs"]:
        plot_curves(results["runs"], results["rules"], args.curves)
        print(f"curves: {args.curves}")
    print(f"results: {out / 'results.json'}")
    return 0


def summarise(results: dict[str, Any]) -> None:
    """Seed mean ± CI of the native PPO runs and of the imitation runs against the targets (25 % under the best
    perception rule; half the gap from it to the oracle dispatcher with the longer run)."""
    rules = results["rules"]
    if not rules:
        return
    best = min(PERCEPTION_RULES, key=lambda k: rules[k]["latency_mean_s"])
    rule, oracle = rules[best]["latency_mean_s"], rules["oracle"]["latency_mean_s"]
    summary: dict[str, Any] = {"best_rule": best, "best_rule_latency_s": rule, "target_25pct_s": 0.75 * rule,
                               "half_gap_target_s": (rule + oracle) / 2}
    for kind in ("native", "imitation"):
        short = [r["latency_mean_s"] for r in results["runs"] if r["run"].startswith(f"{kind}-s")]
        long = [r["latency_mean_s"] for r in results["runs"] if r["run"].startswith(f"{kind}-long")]
        if short:
            mean, half = ci95(short)
            summary[kind] = {"seeds": len(short), "latency_mean_s": mean, "ci95_s": half,
                             "improvement_vs_best_rule": 1.0 - mean / rule, "target_25pct_met": mean <= 0.75 * rule}
            print(f"{kind}, {len(short)} seeds: {mean:.1f} ± {half:.1f} s vs {best} {rule:.1f} s "
                  f"({100 * (1.0 - mean / rule):.0f} % better; target 25 %: "
                  f"{'met' if mean <= 0.75 * rule else 'missed'})")
        if long:
            summary.setdefault(kind, {})["long_latency_mean_s"] = long[0]
            summary[kind]["half_gap_met"] = long[0] <= (rule + oracle) / 2
            print(f"{kind}, longer run: {long[0]:.1f} s vs half-gap target {(rule + oracle) / 2:.1f} s")
    results["summary"] = summary


if __name__ == "__main__":
    raise SystemExit(main())
