"""How good must perception be? One agent under the ``confusion`` source over a sensitivity × specificity grid."""

from __future__ import annotations

import csv
import io
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from harvestsim.atomic import atomic_write_json, atomic_write_text
from harvestsim.errors import UserInputError
from harvestsim.parallel import SERIAL, Execution, run_jobs
from harvestsim.world import ScenarioConfig

from .evaluation import EvaluationSpec
from .tasks import play_episodes


def parse_grid(text: str, name: str) -> tuple[float, ...]:
    """``start:stop:step`` (inclusive) or a comma list, each value in [0, 1]."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0:
                raise ValueError
            values = np.arange(start, stop + step / 2, step)
        else:
            values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise UserInputError(f"--{name} {text!r}: expected start:stop:step or a comma list of numbers") from None
    if values.size == 0 or values.min() < 0 or values.max() > 1 + 1e-9:
        raise UserInputError(f"--{name} {text!r}: values must lie in [0, 1]")
    return tuple(round(float(v), 6) for v in np.minimum(values, 1.0))


@dataclass(frozen=True)
class SweepSpec:
    agent: str = "bfl"
    scenario: str | ScenarioConfig = "polytunnel"  # a preset name or a config
    sensitivities: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    specificities: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    persistence: float = 0.8
    seeds: int = 2
    seed: int = 0
    episode_s: float = 3600.0


@dataclass(frozen=True)
class SweepResult:
    spec: SweepSpec
    latency: np.ndarray  # (n_sens, n_spec) mean latency over seeds
    false_dispatches: np.ndarray
    efficiency: np.ndarray


def cell_specs(spec: SweepSpec) -> list[tuple[int, int, EvaluationSpec]]:
    """Every grid cell ``(i, j)`` with the evaluation spec of its confusion rates."""
    cells = []
    for i, sens in enumerate(spec.sensitivities):
        for j, spc in enumerate(spec.specificities):
            kwargs = {"sensitivity": sens, "specificity": spc, "persistence": spec.persistence}
            ev = EvaluationSpec(agent=spec.agent, scenario=spec.scenario, obs="confusion", obs_kwargs=kwargs,
                                seed=spec.seed, episode_s=spec.episode_s)
            cells.append((i, j, ev))
    return cells


def sweep_cell(ev: EvaluationSpec, seeds: tuple[int, ...]) -> tuple[float, float, float]:
    """One cell (a job): mean latency, false dispatches and efficiency over ``seeds``."""
    runs = [e["metrics"] for e in play_episodes(ev, seeds)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a cell where no tray was collected: NaN latency
        latency = float(np.nanmean([r["latency_mean_s"] for r in runs]))
    return (latency, float(np.mean([r["false_dispatches"] for r in runs])),
            float(np.mean([r["picker_efficiency"] for r in runs])))


def assemble(spec: SweepSpec, cells: list[tuple[int, int, EvaluationSpec]],
             values: list[tuple[float, float, float]]) -> SweepResult:
    """The grids from the cells' results (``values[k]`` belongs to ``cells[k]``)."""
    shape = (len(spec.sensitivities), len(spec.specificities))
    grids = [np.full(shape, np.nan) for _ in range(3)]
    for (i, j, _), cell in zip(cells, values, strict=True):
        for grid, value in zip(grids, cell, strict=True):
            grid[i, j] = value
    return SweepResult(spec, *grids)


def run_sweep(spec: SweepSpec, progress: bool = True, execution: Execution = SERIAL) -> SweepResult:
    """Every cell as one job over ``execution`` (each cell's seeds run in order inside its job)."""
    cells = cell_specs(spec)
    seeds = tuple(spec.seed + k for k in range(spec.seeds))
    values = run_jobs(sweep_cell, [(ev, seeds) for _, _, ev in cells], desc=f"sweep {spec.agent}", progress=progress,
                      unit="cell", backend=execution)
    return assemble(spec, cells, values)


def format_grid(result: SweepResult, values: np.ndarray, title: str, fmt: str = "{:.1f}") -> str:
    spec = result.spec
    head = [
        f"{title} (rows: sensitivity, columns: specificity)",
        "sens \\ spec " + "".join(f"{s:>8.2f}" for s in spec.specificities),
    ]
    for i, sens in enumerate(spec.sensitivities):
        head.append(f"{sens:>11.2f} " + "".join(f"{fmt.format(v):>8}" for v in values[i]))
    return "\n".join(head)


def write_sweep(result: SweepResult, out_dir: Path, replay_rates: dict[str, float] | None) -> dict[str, Path]:
    """CSV + JSON of every cell and a heat-map PNG (latency, false dispatches) marking the replay pipeline."""
    from .benchmark_plots import plot_sweep

    spec = result.spec
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["sensitivity", "specificity", "latency_mean_s", "false_dispatches", "picker_efficiency"])
    for i, sens in enumerate(spec.sensitivities):
        for j, spc in enumerate(spec.specificities):
            writer.writerow([sens, spc, result.latency[i, j], result.false_dispatches[i, j], result.efficiency[i, j]])
    csv_path, json_path = out_dir / "sweep.csv", out_dir / "sweep.json"
    atomic_write_text(csv_path, buf.getvalue())
    body = {
        "spec": asdict(spec),
        "replay_rates": replay_rates,
        "latency_mean_s": result.latency.tolist(),
        "false_dispatches": result.false_dispatches.tolist(),
        "picker_efficiency": result.efficiency.tolist(),
    }
    atomic_write_json(json_path, body, default=str)
    png = plot_sweep(result, replay_rates, out_dir / "sweep_heatmap.png")
    return {"csv": csv_path, "json": json_path, "png": png}
