"""How many robots per picker? Agents × robot counts × seeds on one scenario: efficiency and non-productive time.

Robots 0 is the all-manual baseline (``no-robots``: every picker carries her own trays at once). Efficiency is
picking time / total picker time; non-productive time (NPT) is the time not picking, compared with the manual
baseline per unit of picking (``(1 - e) / e``, so a change is a change of NPT per tray, as for a field of fixed
yield) and paired by seed. Episodes go to ``episodes.jsonl`` as they finish, so an interrupted sweep resumes.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from harvestsim.atomic import atomic_write_json, atomic_write_text, dumps_strict
from harvestsim.errors import UserInputError
from harvestsim.parallel import SERIAL, Execution, run_jobs
from harvestsim.world import ScenarioConfig, resolve_scenario, scenario_label, scenario_to_dict

from .benchmark import end_journal_line, load_journal
from .evaluation import EvaluationSpec, json_safe, mean_ci, text_table
from .tasks import library_streams, play_episode

MANUAL = "no-robots"


def parse_robot_counts(text: str) -> tuple[int, ...]:
    """``start:stop`` or ``start:stop:step`` (inclusive) or a comma list of robot counts (0 = no robots)."""
    try:
        if ":" in text:
            parts = [int(x) for x in text.split(":")]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] < 1):
                raise ValueError
            values = list(range(parts[0], parts[1] + 1, parts[2] if len(parts) == 3 else 1))
        else:
            values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserInputError(f"--robots {text!r}: expected start:stop[:step] or a comma list of counts") from None
    if not values or min(values) < 0 or max(values) > 200:
        raise UserInputError(f"--robots {text!r}: robot counts must lie in [0, 200]")
    return tuple(sorted(set(values)))


@dataclass(frozen=True)
class RobotSweepSpec:
    """What to sweep: the scenario (its own robot count is replaced), robot counts, agents and seeds."""

    scenario: str | ScenarioConfig = "ucdavis-field"
    robots: tuple[int, ...] = tuple(range(13))
    agents: tuple[str, ...] = ("call", "bfl", "predictive", "oracle")
    obs: str = "oracle"
    obs_kwargs: dict[str, Any] = field(default_factory=dict)
    seeds: int = 3
    seed: int = 0
    episode_s: float = 7200.0
    decision_interval_s: float = 5.0

    def conditions(self) -> list[tuple[str, int]]:
        """(agent, robots) pairs: the manual baseline once (always, it is the reference), then every agent."""
        return [(MANUAL, 0)] + [(a, r) for r in self.robots if r > 0 for a in self.agents]

    def scenario_with(self, robots: int) -> ScenarioConfig:
        """The scenario with ``robots`` robots (the manual baseline keeps one that never moves)."""
        config = resolve_scenario(self.scenario)
        return config.replace(robots=config.robots.replace(n_robots=max(robots, 1)))

    def to_json(self) -> dict[str, Any]:
        """JSON-safe form (the full scenario config, so a changed preset restarts the journal)."""
        data = asdict(replace(self, scenario="-"))
        data["scenario"] = scenario_to_dict(resolve_scenario(self.scenario))
        return json_safe(data)


@dataclass(frozen=True)
class RobotSweepResult:
    spec: RobotSweepSpec
    episodes: dict[tuple[str, int], list[dict[str, Any]]]  # (agent, robots) → per-seed metrics, seed order

    @property
    def n_pickers(self) -> int:
        return resolve_scenario(self.spec.scenario).pickers.n_pickers

    def rows(self) -> list[dict[str, Any]]:
        """One summary row per condition: efficiency, NPT share, NPT change vs manual (mean, 95 % CI), latency."""
        manual = _npt_ratio(self.episodes[(MANUAL, 0)])
        out = []
        for (agent, robots), eps in self.episodes.items():
            eff = np.array([e["picker_efficiency"] for e in eps], dtype=float)
            change = _npt_ratio(eps) / manual - 1.0
            out.append(
                {
                    "agent": agent,
                    "robots": robots,
                    "robots_per_picker": robots / self.n_pickers,
                    "efficiency": mean_ci(eff),
                    "npt_share": mean_ci(1.0 - eff),
                    "npt_change": mean_ci(change),
                    "latency_mean_s": mean_ci(np.array([e["latency_mean_s"] for e in eps], dtype=float)),
                    "trays_per_hour": mean_ci(np.array([e["trays_per_hour"] for e in eps], dtype=float)),
                    "robot_utilisation": mean_ci(np.array([e["robot_utilisation"] for e in eps], dtype=float)),
                }
            )
        return out

    def curve(self, agent: str, key: str = "efficiency") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(robots, mean, ci95) of one agent's ``key`` over the swept robot counts (manual excluded)."""
        rows = [r for r in self.rows() if r["agent"] == agent]
        rows.sort(key=lambda r: r["robots"])
        return (
            np.array([r["robots"] for r in rows], dtype=float),
            np.array([r[key]["mean"] for r in rows], dtype=float),
            np.array([r[key]["ci95"] for r in rows], dtype=float),
        )

    def manual(self, key: str = "efficiency") -> float:
        return next(r[key]["mean"] for r in self.rows() if r["agent"] == MANUAL)


def _npt_ratio(episodes: list[dict[str, Any]]) -> np.ndarray:
    """Per seed: non-productive time per unit of picking time, ``(1 - e) / e`` (inf when nothing was picked)."""
    eff = np.array([e["picker_efficiency"] for e in episodes], dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(eff > 0, (1.0 - eff) / np.maximum(eff, 1e-12), math.inf)


def run_robot_sweep(spec: RobotSweepSpec, out_dir: Path, progress: bool = True, execution: Execution = SERIAL
                    ) -> RobotSweepResult:
    """Run (or resume) every condition × seed over ``execution`` (one job per episode), journaling episodes in
    ``out_dir/episodes.jsonl`` as they finish (only this process writes it)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = out_dir / "episodes.jsonl"
    config_path = out_dir / "config.json"
    config = {"spec": spec.to_json()}
    if config_path.exists() and json.loads(config_path.read_text()) != config:
        journal.unlink(missing_ok=True)  # another configuration in the same folder: start afresh
    atomic_write_json(config_path, config)
    done = load_journal(journal)
    seeds = [spec.seed + k for k in range(spec.seeds)]
    key = lambda agent, robots, seed: json.dumps([agent, robots, seed])  # noqa: E731
    todo = [(a, r, s) for a, r in spec.conditions() for s in seeds if key(a, r, s) not in done]
    streams = library_streams(spec.obs, spec.obs_kwargs) if todo else None

    def evaluation(agent: str, robots: int) -> EvaluationSpec:
        return EvaluationSpec(agent=agent, scenario=spec.scenario_with(robots), obs=spec.obs,
                              obs_kwargs=dict(spec.obs_kwargs), seed=spec.seed, episode_s=spec.episode_s,
                              decision_interval_s=spec.decision_interval_s)

    end_journal_line(journal)
    with journal.open("a") as fh:

        def record(k: int, episode: dict[str, Any]) -> None:
            row = {"key": key(*todo[k]), "metrics": episode["metrics"]}
            fh.write(dumps_strict(row) + "\n")
            fh.flush()
            done[row["key"]] = row

        run_jobs(play_episode, [(evaluation(a, r), s, streams) for a, r, s in todo],
                 desc=f"sweep-robots {scenario_label(spec.scenario)}", progress=progress, unit="ep",
                 backend=execution, on_result=record)
    episodes = {
        (a, r): [_nan_for_none(done[key(a, r, s)]["metrics"]) for s in seeds] for a, r in spec.conditions()
    }
    return RobotSweepResult(spec, episodes)


def _nan_for_none(metrics: dict[str, Any]) -> dict[str, Any]:
    """Journal rows store NaN as null (strict JSON); read them back as NaN."""
    return {k: (math.nan if v is None else v) for k, v in metrics.items()}


def _cell(stat: dict[str, float], fmt: str, scale: float = 1.0) -> str:
    if math.isnan(stat["mean"]):
        return "–"
    text = fmt.format(stat["mean"] * scale)
    half = fmt.replace("+", "").format(stat["ci95"] * scale)
    return text if math.isnan(stat["ci95"]) else f"{text} ± {half}"


def format_robot_table(result: RobotSweepResult) -> str:
    """Readable table: one line per (robots, agent), mean ± 95 % CI over seeds."""
    header = ["robots", "per picker", "agent", "efficiency %", "NPT %", "NPT vs manual %", "latency s", "robots busy %"]
    body = []
    for r in sorted(result.rows(), key=lambda r: (r["robots"], result.spec.agents.index(r["agent"])
                                                   if r["agent"] in result.spec.agents else -1)):
        body.append(
            [
                str(r["robots"]),
                f"1:{1 / r['robots_per_picker']:.1f}" if r["robots"] else "–",
                r["agent"],
                _cell(r["efficiency"], "{:.1f}", 100),
                _cell(r["npt_share"], "{:.1f}", 100),
                "0 (reference)" if r["agent"] == MANUAL else _cell(r["npt_change"], "{:+.1f}", 100),
                _cell(r["latency_mean_s"], "{:.0f}"),
                "–" if r["agent"] == MANUAL else _cell(r["robot_utilisation"], "{:.0f}", 100),
            ]
        )
    return text_table(header, body)


def write_robot_sweep(result: RobotSweepResult, out_dir: Path) -> dict[str, Path]:
    """``sweep_robots.csv`` (one row per condition), ``sweep_robots.json`` and ``sweep_robots.png``."""
    from .robot_sweep_plots import plot_robot_sweep

    rows = result.rows()
    buf = io.StringIO()
    writer = csv.writer(buf)
    stats = ("efficiency", "npt_share", "npt_change", "latency_mean_s", "trays_per_hour", "robot_utilisation")
    writer.writerow(["agent", "robots", "robots_per_picker", *(f"{s}_{p}" for s in stats for p in ("mean", "ci95")),
                     "seeds"])
    for r in rows:
        writer.writerow([r["agent"], r["robots"], round(r["robots_per_picker"], 6),
                         *(_csv(r[s][p]) for s in stats for p in ("mean", "ci95")), r["efficiency"]["n"]])
    csv_path, json_path = out_dir / "sweep_robots.csv", out_dir / "sweep_robots.json"
    atomic_write_text(csv_path, buf.getvalue())
    body = {"spec": result.spec.to_json(), "n_pickers": result.n_pickers, "rows": rows}
    atomic_write_json(json_path, body)
    png = plot_robot_sweep(result, out_dir / "sweep_robots.png")
    return {"csv": csv_path, "json": json_path, "png": png}


def _csv(value: float) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.6g}"
