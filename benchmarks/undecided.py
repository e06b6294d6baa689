"""The undecided FL band: where to put the activity model's ``np_threshold``, chosen and tested on dispatch latency.

Run: ``.venv/bin/python -m benchmarks.undecided [--candidates none,0.6,0.5,0.4,0.3,0.2,0.1,0.05]
[--episodes 400]`` (about 25 min on 2 cores, measured 2026-12-18; a progress bar per
condition).

A frame whose P(picking) lies between ``np_threshold`` and the model's threshold is neither P nor NP: its FL is
missing, it casts no BFL vote, and the BFL keeps its decision (``harvestsim.bfl``). The band is a hysteresis: a
picker seen picking is called NP only on confident NP frames.

1. **Select** on the shipped model's own held-out sessions (its ``training_data`` record; rendered and perceived
   under the cache's ``activity/sessions`` when missing), replayed as a library, ``bfl:nearest`` on validation
   seeds ``--select-seed`` … (default 100 000 …): every candidate paired against no band. The choice is the
   narrowest band that the best one does not beat significantly (paired Wilcoxon, p >= 0.05; a one-standard-error
   rule: candidates within the noise of the best, the smallest change wins).
2. **Test** the chosen band on the default library (the streams' stored P(picking)), seeds 0 … n-1, for
   ``bfl:nearest``, ``predictive`` and ``predictive:roster``, beside the all-manual ``no-robots`` crew, with paired
   differences and Wilcoxon p-values.

Writes ``runs/undecided/undecided.csv`` and ``undecided.json``. Issue 12's dispatch target: ``bfl:nearest`` on
replay faster than no robots.
"""

from __future__ import annotations

import argparse
import copy
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from agents.evaluation import EvaluationSpec, evaluate, mean_ci, paired_difference
from harvestsim.activity import class_of_codes
from harvestsim.atomic import atomic_write_csv, atomic_write_json, check_writable_dir
from harvestsim.parallel import Execution, default_jobs
from perception.activity.default import load_activity_model
from perception.activity.model import N_CLASSES, ActivityClassifier, band_within
from perception.activity.training import SessionRows, TrainingSpec, build_sessions
from perception.library import cache_root, load_library_streams
from perception.streams import ReplayStreams

TEST_AGENTS = ("bfl:nearest", "predictive", "predictive:roster")


def _candidates(text: str) -> tuple[float | None, ...]:
    out = []
    for part in text.split(","):
        part = part.strip().lower()
        try:
            value = None if part == "none" else float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected none or numbers in (0, 1), got {part!r}") from None
        if value is not None and not 0 < value < 1:
            raise argparse.ArgumentTypeError(f"np_threshold candidates must lie in (0, 1), got {part!r}")
        out.append(value)
    if None not in out:
        out.insert(0, None)  # the reference every candidate is paired against
    return tuple(out)


def with_band(model: ActivityClassifier, np_threshold: float | None) -> ActivityClassifier:
    """A shallow copy of ``model`` with another undecided band (the trees are shared)."""
    out = copy.copy(model)
    out.np_threshold = band_within(np_threshold, model.threshold)
    return out


def relabel(streams: ReplayStreams, model: ActivityClassifier) -> ReplayStreams:
    """The streams with FL recomputed from their stored sub-activity distribution by ``model``'s rule."""
    if streams.activity_proba is None:
        raise SystemExit("these replay streams store no P(picking): rebuild the library with the window classifier")
    return replace(streams, fl=model.labels_from_proba(streams.activity_proba))


def session_streams(sessions: list[SessionRows], model: ActivityClassifier) -> ReplayStreams:
    """Perceived sessions as replay streams (every picker one stream), their distribution from ``model``."""
    parts = []
    for s in sessions:
        proba = np.full((*s.detected.shape, N_CLASSES), np.nan, np.float32)
        proba[s.detected] = model.predict_proba(s.windows[s.detected])
        for j in range(s.detected.shape[1]):
            g = s.gt_activity[:, j]
            parts.append((class_of_codes(g), model.labels_from_proba(proba[:, j]), g, s.mor_height[:, j],
                          proba[:, j]))
    return ReplayStreams.from_streams(parts)


def _latency(agent: str, obs: str, kwargs: dict, episodes: int, seed: int, execution: Execution) -> np.ndarray:
    spec = EvaluationSpec(agent=agent, obs=obs, obs_kwargs=kwargs, episodes=episodes, seed=seed)
    return np.array([e["latency_mean_s"] for e in evaluate(spec, progress=False, execution=execution).episodes])


def _paired(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    d = paired_difference(a, b)
    return {"paired_s": d["mean"], "paired_ci95": d["ci95"], "wilcoxon_p": d["wilcoxon_p"]}


def _name(t: float | None) -> str:
    return "none" if t is None else f"{t:g}"


def select(model: ActivityClassifier, candidates, episodes: int, seed: int, execution: Execution,
           progress: bool) -> tuple[list[dict], float | None]:
    """BFL latency per candidate band on replay of the model's held-out sessions (rows, the chosen band)."""
    spec = TrainingSpec.from_record(model.metadata.get("training_data") or {})
    _, held_out = spec.split()
    rows = build_sessions(held_out, cache_root() / "activity" / "sessions", spec.detector, model.window,
                          execution.jobs, progress)
    base = session_streams(rows, model)
    bar = tqdm(total=len(candidates), desc="select (held-out sessions)", unit="band", disable=not progress)
    lat, table = {}, []
    for t in candidates:
        streams = relabel(base, with_band(model, t))
        lat[t] = _latency("bfl:nearest", "replay", {"streams": streams}, episodes, seed, execution)
        bar.update()
        table.append({"stage": "select", "np_threshold": _name(t), "agent": "bfl:nearest", **mean_ci(lat[t]),
                      **_paired(lat[t], lat[None])})
    bar.close()
    return table, one_se_choice(lat)


def one_se_choice(latencies: dict[float | None, np.ndarray], alpha: float = 0.05) -> float | None:
    """The narrowest band (highest ``np_threshold``, ``None`` narrowest of all) whose latency the best candidate
    does not beat significantly (paired Wilcoxon p >= ``alpha``): the one-standard-error rule's preference for the
    smallest change among those the data cannot tell apart from the best."""
    best = min(latencies, key=lambda t: float(latencies[t].mean()))
    order = sorted(latencies, key=lambda t: 2.0 if t is None else t, reverse=True)  # narrowest band first
    for t in order:
        a, b = latencies[t], latencies[best]
        if t == best or paired_difference(a, b)["wilcoxon_p"] >= alpha:
            return t
    return best


def test(model: ActivityClassifier, chosen: float | None, episodes: int, execution: Execution,
         progress: bool) -> list[dict]:
    """Each test agent on the default library without a band and with the chosen one, beside no robots."""
    library = load_library_streams("default")
    bands = [None] if chosen is None else [None, chosen]
    bar = tqdm(total=1 + len(TEST_AGENTS) * len(bands), desc="test (default library)", unit="condition",
               disable=not progress)
    manual = _latency("no-robots", "oracle", {}, episodes, 0, execution)
    bar.update()
    table = [{"stage": "test", "np_threshold": "-", "agent": "no-robots", **mean_ci(manual)}]
    for agent in TEST_AGENTS:
        ref = None
        for t in bands:
            lat = _latency(agent, "replay", {"streams": relabel(library, with_band(model, t))}, episodes, 0,
                           execution)
            bar.update()
            ref = lat if ref is None else ref
            vs_manual = _paired(lat, manual)
            table.append({"stage": "test", "np_threshold": _name(t), "agent": agent, **mean_ci(lat),
                          **_paired(lat, ref), "vs_no_robots_s": vs_manual["paired_s"],
                          "vs_no_robots_ci95": vs_manual["paired_ci95"], "vs_no_robots_p": vs_manual["wilcoxon_p"]})
    bar.close()
    return table


def _fmt(v) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else (
        f"{v:.3g}" if isinstance(v, float) and abs(v) < 0.01 else f"{v:.1f}" if isinstance(v, float) else str(v))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=_candidates, default=_candidates("none,0.6,0.5,0.4,0.3,0.2,0.1,0.05"),
                        help="np_threshold values, comma-separated (none = no band, always included)")
    parser.add_argument("--episodes", type=int, default=400, help="paired seeds per condition")
    parser.add_argument("--select-seed", type=int, default=100_000, help="first validation seed of the selection")
    parser.add_argument("--jobs", type=int, default=default_jobs())
    parser.add_argument("--out", type=Path, default=Path("runs/undecided"))
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    if args.episodes < 2 or args.jobs < 1:
        parser.error("--episodes must be >= 2 and --jobs >= 1")
    check_writable_dir(args.out)
    execution = Execution("process", args.jobs)
    model = load_activity_model()
    progress = not args.no_progress
    chosen_rows, chosen = select(model, args.candidates, args.episodes, args.select_seed, execution, progress)
    rows = chosen_rows + test(model, chosen, args.episodes, execution, progress)
    keys = ("stage", "np_threshold", "agent", "mean", "ci95", "paired_s", "paired_ci95", "wilcoxon_p",
            "vs_no_robots_s", "vs_no_robots_ci95", "vs_no_robots_p")
    print(f"shipped model: threshold {model.threshold:g}, np_threshold {_name(model.np_threshold)}; "
          f"chosen on held-out sessions: {_name(chosen)}")
    print(" | ".join(f"{k:>14}" for k in keys))
    for r in rows:
        print(" | ".join(f"{_fmt(r.get(k)):>14}" for k in keys))
    atomic_write_csv(args.out / "undecided.csv", rows, keys, extrasaction="ignore")
    atomic_write_json(args.out / "undecided.json", {"chosen": chosen, "episodes": args.episodes, "rows": rows})
    print(f"wrote {args.out / 'undecided.csv'} and {args.out / 'undecided.json'}")


if __name__ == "__main__":
    main()
