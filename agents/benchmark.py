"""The main job: agents × observation sources × seeds on one scenario, scored on tray-collection latency.

Sources: ``oracle`` (perfect perception), ``replay`` (the clip library's real perceived labels) and
``confusion`` at the replay library's measured sensitivity / specificity / error persistence, plus an
accuracy ladder of ``confusion`` levels for the latency-vs-accuracy plot. Episodes are appended to
``episodes.jsonl`` as they finish, so an interrupted benchmark resumes where it stopped.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from harvestsim.atomic import atomic_write_csv, atomic_write_json, atomic_write_text, dumps_strict
from harvestsim.parallel import SERIAL, Execution, run_jobs
from harvestsim.world import ScenarioConfig, resolve_scenario, scenario_label, scenario_to_dict

from .evaluation import (
    EvaluationResult,
    EvaluationSpec,
    format_table,
    json_safe,
    paired_difference,
    text_table,
    write_results,
)
from .rules import NoRobots
from .tasks import library_streams, play_episode

DEFAULT_AGENTS = (
    "bfl:lexicographical",
    "bfl:nearest",
    "bfl:uniform_utilisation",
    "call",
    "predictive",
    "predictive:roster",
    "oracle",
    "random",
    "no-robots",
)
LADDER_AGENTS = ("bfl:nearest", "predictive")
BENCHMARK_SOURCES: dict[str, str] = {  # the benchmark's observation conditions (`--sources`)
    "oracle": "perfect perception",
    "replay": "the clip library's perceived streams",
    "confusion": "confusion at replay's measured rates",
}


@dataclass(frozen=True)
class Condition:
    """One row of the benchmark: an agent under one observation source."""

    agent: str
    label: str  # how the table names the source, e.g. "confusion@replay" or "confusion 0.8"
    obs: str
    obs_kwargs: tuple[tuple[str, Any], ...] = ()
    ladder: bool = False

    def key(self, seed: int) -> str:
        return json.dumps([self.agent, self.label, self.obs, list(self.obs_kwargs), seed])


@dataclass(frozen=True)
class BenchmarkSpec:
    name: str = "benchmark"
    scenario: str | ScenarioConfig = "polytunnel"  # a preset name or a config (CLI overrides, scenario file)
    agents: tuple[str, ...] = DEFAULT_AGENTS
    sources: tuple[str, ...] = tuple(BENCHMARK_SOURCES)
    seeds: int = 10  # per condition: about 2 min on 2 cores; the paired table says what that resolves
    seed: int = 0
    episode_s: float = 3600.0
    decision_interval_s: float = 5.0
    library: str = "default"
    cache_dir: str | None = None  # clip-library cache (None: the usual cache location)
    camera_spacing_m: float | str | None = "visible"  # replay cameras along each row (ReplaySource)
    ladder: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9)  # confusion sensitivity = specificity levels

    def evaluation_spec(self, cond: Condition, obs: str) -> EvaluationSpec:
        """The harness spec of one condition (``obs``: the source to run, or the label the table shows)."""
        return EvaluationSpec(
            agent=cond.agent,
            scenario=self.scenario,
            obs=obs,
            obs_kwargs=dict(cond.obs_kwargs),
            episodes=self.seeds,
            seed=self.seed,
            episode_s=self.episode_s,
            decision_interval_s=self.decision_interval_s,
        )


def perception_rates(library: str, root: str | None = None) -> dict[str, float]:
    """The replay library's FL sensitivity, specificity, miss rate and error persistence."""
    from perception.library import load_library_streams

    streams = load_library_streams(library, root)
    rates = streams.accuracy()
    rates["persistence"] = streams.error_persistence()
    return rates


def plan(spec: BenchmarkSpec, rates: dict[str, float] | None) -> list[Condition]:
    """Every (agent, source) condition of the benchmark, table rows first, then the accuracy ladder."""
    conditions = []
    for source in spec.sources:
        for agent in spec.agents:
            if source == "confusion":
                if rates is None:
                    raise ValueError("confusion@replay needs the replay library's measured rates")
                kwargs = (
                    ("sensitivity", round(rates["sensitivity"], 4)),
                    ("specificity", round(rates["specificity"], 4)),
                    ("persistence", round(rates["persistence"], 4)),
                )
                conditions.append(Condition(agent, "confusion@replay", "confusion", kwargs))
            elif source == "replay":
                kwargs = (("library", spec.library),) + ((("root", spec.cache_dir),) if spec.cache_dir else ())
                if spec.camera_spacing_m != "visible":
                    kwargs += (("camera_spacing_m", spec.camera_spacing_m),)
                conditions.append(Condition(agent, source, source, kwargs))
            else:
                conditions.append(Condition(agent, source, source))
    for level in spec.ladder:
        for agent in LADDER_AGENTS:
            if agent in spec.agents:
                kwargs = (("sensitivity", level), ("specificity", level), ("persistence", 0.8))
                conditions.append(Condition(agent, f"confusion {level:g}", "confusion", kwargs, ladder=True))
    return conditions


def load_journal(path: Path) -> dict[str, dict[str, Any]]:
    """Rows of an ``episodes.jsonl`` journal by their ``key`` (a line cut short by an interruption is skipped)."""
    done: dict[str, dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
                row["metrics"] = {k: math.nan if v is None else v for k, v in row["metrics"].items()}
                done[row["key"]] = row
            except (ValueError, KeyError, AttributeError, TypeError):
                continue  # a line cut short by an interruption: that episode is simply run again
    return done


def end_journal_line(path: Path) -> None:
    """End a line cut short by an interruption, so the next row appended starts on a line of its own."""
    if path.exists() and path.stat().st_size:
        with path.open("rb") as fh:
            fh.seek(-1, 2)
            cut = fh.read(1) != b"\n"
        if cut:
            with path.open("a") as fh:
                fh.write("\n")


def run_benchmark(
    spec: BenchmarkSpec,
    out_dir: Path,
    rates: dict[str, float] | None,
    progress: bool = True,
    execution: Execution = SERIAL,
) -> list[tuple[Condition, list[dict[str, Any]]]]:
    """Run (or resume) every condition × seed over ``execution`` (one job per episode); returns per condition its
    episode rows, in seed order. Only this process writes the journal, one line per finished episode."""
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = out_dir / "episodes.jsonl"
    config_path = out_dir / "config.json"
    spec_json = {**asdict(spec), "scenario": scenario_to_dict(resolve_scenario(spec.scenario))}
    config = json_safe({"spec": spec_json, "rates": rates})  # the full scenario: a changed preset starts afresh
    if config_path.exists() and json.loads(config_path.read_text()) != json.loads(json.dumps(config)):
        journal.unlink(missing_ok=True)  # another configuration under the same name: start afresh
    atomic_write_json(config_path, config)
    done = load_journal(journal)
    conditions = plan(spec, rates)
    seeds = [spec.seed + k for k in range(spec.seeds)]
    todo = [(c, s) for c in conditions for s in seeds if c.key(s) not in done]
    replay = next((c for c, _ in todo if c.obs == "replay"), None)
    streams = library_streams("replay", dict(replay.obs_kwargs)) if replay is not None else None
    jobs = [(spec.evaluation_spec(c, c.obs), s, streams if c.obs == "replay" else None) for c, s in todo]
    end_journal_line(journal)
    with journal.open("a") as fh:

        def record(k: int, episode: dict[str, Any]) -> None:
            row = {"key": todo[k][0].key(todo[k][1]), **episode}
            fh.write(dumps_strict(row) + "\n")  # NaN metrics → null; load_journal reads them back as NaN
            fh.flush()
            done[row["key"]] = row

        run_jobs(play_episode, jobs, desc="benchmark", progress=progress, unit="ep", backend=execution,
                 on_result=record)
    return [(c, [done[c.key(s)] for s in seeds]) for c in conditions]


def to_results(
    spec: BenchmarkSpec, rows: Sequence[tuple[Condition, list[dict[str, Any]]]], ladder: bool = False
) -> list[EvaluationResult]:
    out = []
    for cond, episodes in rows:
        if cond.ladder != ladder:
            continue
        out.append(EvaluationResult(spec.evaluation_spec(cond, cond.label), [e["metrics"] for e in episodes]))
    return out


MANUAL_AGENT = NoRobots.name  # the reference every agent is paired against


def paired_rows(rows: Sequence[tuple[Condition, list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """Every agent against ``no-robots`` under the same source on the same seeds (paired by seed), with its latency
    over its own latency on ``oracle`` observations: the two ratios issue 12's dispatch targets read."""
    lat = {(c.agent, c.label): np.array([e["metrics"]["latency_mean_s"] for e in eps], float)
           for c, eps in rows if not c.ladder}
    out = []
    for (agent, label), a in lat.items():
        manual = lat.get((MANUAL_AGENT, label))
        if agent == MANUAL_AGENT or manual is None:
            continue
        oracle = lat.get((agent, "oracle"))
        ratio = float(np.nanmean(a) / np.nanmean(oracle)) if oracle is not None and label != "oracle" else math.nan
        d = paired_difference(a, manual)
        out.append({"agent": agent, "obs": label, "latency_s": float(np.nanmean(a)), "vs_no_robots_s": d["mean"],
                    "vs_no_robots_ci95": d["ci95"], "wilcoxon_p": d["wilcoxon_p"], "faster": d["lower"],
                    "seeds": d["n"], "over_oracle_obs": ratio})
    return out


def format_paired(paired: Sequence[dict[str, Any]]) -> str:
    """The paired comparison as a readable table (``–`` where a value does not apply)."""
    header = ["agent", "obs", "latency s", "vs no robots s", "Wilcoxon p", "faster", "/ oracle obs"]
    body = []
    for r in paired:
        ci = "" if math.isnan(r["vs_no_robots_ci95"]) else f" ± {r['vs_no_robots_ci95']:.1f}"
        body.append([r["agent"], r["obs"], f"{r['latency_s']:.1f}", f"{r['vs_no_robots_s']:+.1f}{ci}",
                     f"{r['wilcoxon_p']:.2g}", f"{r['faster']}/{r['seeds']}",
                     "–" if math.isnan(r["over_oracle_obs"]) else f"{r['over_oracle_obs']:.2f}"])
    return text_table(header, body)


def write_outputs(spec: BenchmarkSpec, rows, rates: dict[str, float] | None, out_dir: Path) -> dict[str, Path]:
    """Results CSV + JSON, the Markdown report and the plots; returns their paths."""
    from .benchmark_plots import plot_latency_cdf, plot_latency_vs_accuracy

    main = to_results(spec, rows)
    csv_path, json_path = write_results(main + to_results(spec, rows, ladder=True), out_dir)
    paired = paired_rows(rows)
    paired_path = atomic_write_csv(out_dir / "paired.csv", paired, None if paired else ["agent"])
    cdf = plot_latency_cdf(rows, out_dir / "latency_cdf.png")
    acc = plot_latency_vs_accuracy(rows, rates, out_dir / "latency_vs_accuracy.png")
    report = out_dir / "report.md"
    lines = [
        f"# Benchmark `{spec.name}`: {scenario_label(spec.scenario)}, {spec.seeds} seeds from {spec.seed}, "
        f"{spec.episode_s / 60:g}-minute shifts",
        "",
        "Mean ± 95 % CI over seeds (Student t). Latency: tray full → robot at the picker (manual trays: until the "
        "picker is back picking). Picking is the positive class.",
        "",
    ]
    if rates:
        lines += [
            f"Replay library `{spec.library}`: FL sensitivity {rates['sensitivity']:.3f}, specificity "
            f"{rates['specificity']:.3f} (detected frames), miss rate {rates['miss_rate']:.3f}, error persistence "
            f"{rates['persistence']:.3f} — the `confusion@replay` rows use these rates.",
            "",
        ]
    lines += [
        "```",
        format_table(main),
        "```",
        "",
    ]
    if paired:
        lines += [
            f"Against `{MANUAL_AGENT}` (pickers carry their own trays) on the same source and seeds, paired by seed: "
            "mean difference ± 95 % CI, Wilcoxon signed-rank p, seeds in which the agent was faster, and its latency "
            "over its own latency on oracle observations. Effects of a few seconds need hundreds of seeds (`--seeds`).",
            "",
            "```",
            format_paired(paired),
            "```",
            "",
        ]
    lines += [
        "![latency CDF](latency_cdf.png)",
        "",
        "![latency vs perception accuracy](latency_vs_accuracy.png)",
        "",
        f"Per-episode results: `{csv_path.name}`; summary: `{json_path.name}`; paired: `{paired_path.name}`.",
        "",
    ]
    atomic_write_text(report, "\n".join(lines))
    return {"csv": csv_path, "json": json_path, "paired": paired_path, "report": report, "cdf": cdf,
            "accuracy": acc}


def balanced_accuracy(kwargs: dict[str, float]) -> float:
    return (kwargs["sensitivity"] + kwargs["specificity"]) / 2 if kwargs else math.nan


def latencies_of(episodes: list[dict[str, Any]]) -> np.ndarray:
    return np.array([x for e in episodes for x in e["latencies"]], dtype=float)
