"""Scale-out benchmark (issue 15): the same perception sweep on 1 and 2 workers of the process pool and of Ray.

Prints wall time and speed-up per backend (target >= 1.7x with 2 workers on a 2-core machine), Ray's overhead
against the pool (target <= 10 % on a sweep of >= 1 min), and runs the sweep split into 64 tasks on a local Ray
with ``num_cpus=8`` (over-subscribed) to check it finishes with results identical to the serial run.

    python -m benchmarks.scale_out [--grid 6] [--seeds 2] [--shift-minutes 60] [--out runs/scale_out]

Times are wall-clock on whatever else the machine is running: say so when quoting them.
"""

from __future__ import annotations

import argparse
import io
import time
from pathlib import Path

import numpy as np

from agents.sweep import SweepSpec, run_sweep
from harvestsim.atomic import atomic_write_json
from harvestsim.parallel import Execution


def grid(n: int) -> tuple[float, ...]:
    return tuple(round(float(x), 4) for x in np.linspace(0.5, 1.0, n))


def as_text(result) -> str:
    """The sweep's three grids as text (what the CSV holds), for an exact comparison."""
    buf = io.StringIO()
    for values in (result.latency, result.false_dispatches, result.efficiency):
        np.savetxt(buf, values, fmt="%.17g")
    return buf.getvalue()


def timed(spec: SweepSpec, execution: Execution) -> tuple[float, str]:
    t0 = time.perf_counter()
    result = run_sweep(spec, progress=False, execution=execution)
    return time.perf_counter() - t0, as_text(result)


def start_ray(cpus: int) -> float:
    """A fresh local Ray with ``cpus`` CPUs; returns its start-up time (not counted in the sweep times)."""
    import logging

    import ray

    if ray.is_initialized():
        ray.shutdown()
    t0 = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=6, help="sensitivity x specificity grid size (default 6 x 6)")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--shift-minutes", type=float, default=60.0)
    ap.add_argument("--scenario", default="polytunnel")
    ap.add_argument("--tasks-shift-minutes", type=float, default=20.0, help="episode length of the 64-task run")
    ap.add_argument("--out", type=Path, default=Path("runs/scale_out"))
    args = ap.parse_args()
    import ray

    spec = SweepSpec(agent="bfl", scenario=args.scenario, sensitivities=grid(args.grid),
                     specificities=grid(args.grid), seeds=args.seeds, episode_s=args.shift_minutes * 60.0)
    cells = args.grid * args.grid
    print(f"sweep: {cells} cells x {args.seeds} seeds of {args.shift_minutes:g} min on {args.scenario} "
          f"({cells * args.seeds} episodes), one task per cell")
    rows: dict[str, dict[str, float]] = {}
    reference = None
    for name, execution in (("process x1", Execution()), ("process x2", Execution(jobs=2))):
        wall, text = timed(spec, execution)
        reference = reference or text
        rows[name] = {"wall_s": wall, "identical": text == reference}
        print(f"  {name:<11} {wall:7.1f} s")
    ray_start = {}
    for jobs in (1, 2):
        ray_start[jobs] = start_ray(jobs)
        wall, text = timed(spec, Execution(backend="ray", jobs=jobs))
        rows[f"ray x{jobs}"] = {"wall_s": wall, "identical": text == reference}
        print(f"  {'ray x' + str(jobs):<11} {wall:7.1f} s  (ray.init {ray_start[jobs]:.1f} s, not counted)")
    ray.shutdown()

    speed = {b: rows[f"{b} x1"]["wall_s"] / rows[f"{b} x2"]["wall_s"] for b in ("process", "ray")}
    overhead = {n: rows[f"ray x{n}"]["wall_s"] / rows[f"process x{n}"]["wall_s"] - 1.0 for n in (1, 2)}
    long_enough = rows["process x1"]["wall_s"] >= 60.0

    tasks_spec = SweepSpec(agent="bfl", scenario=args.scenario, sensitivities=grid(8), specificities=grid(8),
                           seeds=1, episode_s=args.tasks_shift_minutes * 60.0)
    serial_wall, serial_text = timed(tasks_spec, Execution())
    start_ray(8)
    tasks_wall, tasks_text = timed(tasks_spec, Execution(backend="ray", jobs=8))
    ray.shutdown()
    identical_64 = tasks_text == serial_text

    print()
    print("| backend | 1 worker s | 2 workers s | speed-up (target >= 1.7x) | same results |")
    print("| --- | --- | --- | --- | --- |")
    for b in ("process", "ray"):
        same = rows[f"{b} x1"]["identical"] and rows[f"{b} x2"]["identical"]
        print(f"| {b} | {rows[f'{b} x1']['wall_s']:.1f} | {rows[f'{b} x2']['wall_s']:.1f} | {speed[b]:.2f}x "
              f"({'met' if speed[b] >= 1.7 else 'missed'}) | {'yes' if same else 'NO'} |")
    print(f"\nRay overhead vs the pool (target <= 10 % on a sweep >= 1 min; this one: "
          f"{rows['process x1']['wall_s']:.0f} s serial): 1 worker {overhead[1]:+.1%}, 2 workers {overhead[2]:+.1%} "
          f"({'met' if max(overhead.values()) <= 0.10 and long_enough else 'missed'})")
    print(f"64 tasks on a local Ray with num_cpus=8 (over-subscribed on this machine): {tasks_wall:.1f} s "
          f"(serial {serial_wall:.1f} s), results identical to serial: {'yes' if identical_64 else 'NO'}")
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "scale_out.json", {
        "sweep": {"cells": cells, "seeds": args.seeds, "shift_minutes": args.shift_minutes,
                  "scenario": args.scenario},
        "runs": rows, "speed_up": speed, "ray_overhead": overhead, "ray_init_s": ray_start,
        "tasks_64": {"wall_s": tasks_wall, "serial_wall_s": serial_wall, "identical": identical_64},
    })
    print(f"wrote {args.out / 'scale_out.json'}")


if __name__ == "__main__":
    main()
