"""How many cameras per row? Dispatch latency on ``replay`` against the spacing of the row cameras.

Run: ``.venv/bin/python -m benchmarks.camera_spacing [--spacings 25,15,10,7.5,5] [--episodes 40]`` (about 3 min
on 2 cores, a progress bar per condition). A fixed camera films the pickers ahead of it; the closer the next
camera, the nearer (and the better seen) every picker is (``ReplaySource(camera_spacing_m=...)``,
``harvestsim evaluate --camera-spacing``). Each agent runs on ``replay`` at every spacing and on ``oracle`` (perfect
perception), all on the same seeds, beside the all-manual ``no-robots`` crew. Prints mean latency ± 95 % CI, the
paired difference to no robots with its Wilcoxon p-value, the replay / oracle ratio and the band fallbacks per
episode; writes ``runs/camera_spacing/`` (``camera_spacing.csv``, ``camera_spacing.json``, ``camera_spacing.png``).
Issue 12's dispatch targets: ``bfl:nearest`` on replay faster than no robots and within 1.3 x of itself on oracle.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from agents.evaluation import EvaluationSpec, evaluate, mean_ci, paired_difference
from harvestsim.atomic import atomic_save_figure, atomic_write_csv, atomic_write_json, check_writable_dir
from harvestsim.parallel import Execution, default_jobs

AGENTS = ("bfl:nearest", "predictive", "predictive:roster")
SPACINGS = (25.0, 15.0, 10.0, 7.5, 5.0)


def _episodes(agent: str, obs: str, kwargs: dict, episodes: int, execution: Execution) -> list[dict]:
    spec = EvaluationSpec(agent=agent, obs=obs, obs_kwargs=kwargs, episodes=episodes)
    return evaluate(spec, progress=False, execution=execution).episodes


def _latency(episodes: list[dict]) -> np.ndarray:
    return np.array([e["latency_mean_s"] for e in episodes], dtype=float)


def study(agents: tuple[str, ...], spacings: tuple[float, ...], episodes: int, library: str,
          execution: Execution) -> list[dict]:
    """One row per (agent, spacing) on replay, plus each agent on oracle and no robots, all on seeds 0..n-1."""
    bar = tqdm(total=1 + len(agents) * (1 + len(spacings)), desc="camera spacing", unit="condition")
    manual = _latency(_episodes("no-robots", "oracle", {}, episodes, execution))
    bar.update()
    rows = [{"agent": "no-robots", "obs": "oracle", "spacing_m": None, **mean_ci(manual)}]
    for agent in agents:
        oracle = _latency(_episodes(agent, "oracle", {}, episodes, execution))
        bar.update()
        rows.append({"agent": agent, "obs": "oracle", "spacing_m": None, **mean_ci(oracle)})
        for spacing in spacings:
            eps = _episodes(agent, "replay", {"library": library, "camera_spacing_m": spacing}, episodes, execution)
            bar.update()
            lat = _latency(eps)
            diff = paired_difference(lat, manual)
            rows.append({
                "agent": agent, "obs": "replay", "spacing_m": spacing, **mean_ci(lat),
                "vs_no_robots_s": diff["mean"], "vs_no_robots_ci95": diff["ci95"], "wilcoxon_p": diff["wilcoxon_p"],
                "faster_than_manual": diff["lower"],
                "replay_over_oracle": float(lat.mean() / oracle.mean()),
                "band_fallbacks": float(np.mean([e["replay_band_fallbacks"] for e in eps])),
            })
    bar.close()
    return rows


def format_table(rows: list[dict]) -> str:
    """The study as a readable text table."""
    head = (f"{'agent':<19}{'obs':<8}{'spacing m':>10}{'latency s':>16}{'vs no robots s':>18}{'p':>9}"
            f"{'faster':>8}{'/ oracle':>10}{'fallbacks':>11}")
    lines = [head, "-" * len(head)]
    for r in rows:
        spacing = "" if r["spacing_m"] is None else f"{r['spacing_m']:g}"
        line = f"{r['agent']:<19}{r['obs']:<8}{spacing:>10}{r['mean']:>9.1f} ± {r['ci95']:<4.1f}"
        if "vs_no_robots_s" in r:
            line += (f"{r['vs_no_robots_s']:>+11.1f} ± {r['vs_no_robots_ci95']:<4.1f}{r['wilcoxon_p']:>9.2g}"
                     f"{r['faster_than_manual']:>5}/{r['n']:<2}{r['replay_over_oracle']:>10.2f}"
                     f"{r['band_fallbacks']:>11.1f}")
        lines.append(line)
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    """Mean latency against camera spacing per agent (replay), its oracle level dotted, no robots dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    manual = next(r for r in rows if r["agent"] == "no-robots")
    ax.axhline(manual["mean"], color="0.3", ls="--", lw=1.2, label="no robots")
    for k, agent in enumerate(dict.fromkeys(r["agent"] for r in rows if r["obs"] == "replay")):
        color = f"C{k}"
        rep = [r for r in rows if r["agent"] == agent and r["obs"] == "replay"]
        ax.errorbar([r["spacing_m"] for r in rep], [r["mean"] for r in rep], yerr=[r["ci95"] for r in rep],
                    color=color, marker="o", capsize=3, label=f"{agent} on replay")
        oracle = next(r for r in rows if r["agent"] == agent and r["obs"] == "oracle")
        ax.axhline(oracle["mean"], color=color, ls=":", lw=1.2, label=f"{agent} on oracle")
    ax.set_xlabel("metres between row cameras (each films the pickers ahead of it)")
    ax.set_ylabel("mean tray-collection latency (s)")
    ax.invert_xaxis()  # left to right: fewer cameras to more
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated metres, got {text!r}") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"spacings must be positive metres, got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacings", type=_floats, default=SPACINGS, help="metres, comma-separated")
    parser.add_argument("--agents", default=",".join(AGENTS), help="agents, comma-separated")
    parser.add_argument("--episodes", type=int, default=40, help="paired seeds per condition")
    parser.add_argument("--library", default="default")
    parser.add_argument("--jobs", type=int, default=default_jobs())
    parser.add_argument("--out", type=Path, default=Path("runs/camera_spacing"))
    args = parser.parse_args(argv)
    check_writable_dir(args.out)
    rows = study(tuple(args.agents.split(",")), args.spacings, args.episodes, args.library,
                 Execution("process", max(1, args.jobs)))
    print(f"camera spacing on replay, polytunnel, {args.episodes} paired seeds; mean ± 95 % CI; p: Wilcoxon against "
          "no robots; faster: seeds faster than no robots")
    print(format_table(rows))
    atomic_write_json(args.out / "camera_spacing.json", rows)
    atomic_write_csv(args.out / "camera_spacing.csv", rows)
    plot(rows, args.out / "camera_spacing.png")
    print(f"wrote {args.out}/camera_spacing.csv, camera_spacing.json and camera_spacing.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
