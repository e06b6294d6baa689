"""`harvestsim sweep-perception`: latency and false dispatches over a sensitivity × specificity grid."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.atomic import check_writable_dir
from harvestsim.errors import UserInputError

from .backend_options import add_backend_options, execution_from_args
from .options import (
    add_agent_option,
    add_scenario_option,
    agent_slug,
    library_name,
    non_negative_int,
    positive_float,
    positive_int,
    probability,
)
from .scenario_options import add_scenario_overrides, scenario_from_args


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "sweep-perception",
        help="how good must perception be? a confusion-source grid",
        description="Run one agent with the confusion source over a sensitivity x specificity grid; print tables, "
        "write CSV/JSON and a heat-map PNG marking the replay pipeline's measured rates.",
    )
    add_agent_option(parser)
    add_scenario_option(parser)
    parser.add_argument("--sensitivity", default="0.5:1.0:0.1", help="start:stop:step (inclusive) or a comma list")
    parser.add_argument("--specificity", default="0.5:1.0:0.1", help="start:stop:step (inclusive) or a comma list")
    parser.add_argument("--persistence", type=probability, default=0.8)
    parser.add_argument("--seeds", type=positive_int, default=2)
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--shift-minutes", type=positive_float, default=60.0)
    parser.add_argument("--library", type=library_name, default="default",
                        help="replay library whose rates are marked (if built)")
    parser.add_argument("--cache-dir", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=None, help="output directory (default runs/sweep-<agent>)")
    add_backend_options(parser)
    parser.add_argument("--no-progress", action="store_true")
    add_scenario_overrides(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.benchmark import perception_rates
    from agents.registry import check_agent_name
    from agents.sweep import SweepSpec, format_grid, parse_grid, run_sweep, write_sweep
    from harvestsim.observations import ConfusionConfig

    check_agent_name(args.agent)
    ConfusionConfig(persistence=args.persistence)
    if args.seeds < 1:
        raise UserInputError(f"--seeds must be >= 1 (got {args.seeds})")
    spec = SweepSpec(
        agent=args.agent,
        scenario=scenario_from_args(args),
        sensitivities=parse_grid(args.sensitivity, "sensitivity"),
        specificities=parse_grid(args.specificity, "specificity"),
        persistence=args.persistence,
        seeds=args.seeds,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
    )
    out = args.out or Path("runs") / f"sweep-{agent_slug(args.agent)}"
    check_writable_dir(out)  # before the grid runs
    execution = execution_from_args(args)
    try:
        rates = perception_rates(args.library, args.cache_dir)
    except UserInputError:
        rates = None
    result = run_sweep(spec, progress=not args.no_progress, execution=execution)
    paths = write_sweep(result, out, rates)
    print(format_grid(result, result.latency, "mean tray-collection latency (s)"))
    print()
    print(format_grid(result, result.false_dispatches, "false dispatches per shift"))
    if rates:
        print(
            f"\nthe replay pipeline ({args.library!r}) sits at sensitivity {rates['sensitivity']:.3f}, "
            f"specificity {rates['specificity']:.3f}"
        )
    print(f"\nwrote {paths['csv']}, {paths['json']} and {paths['png']}")
    return 0
