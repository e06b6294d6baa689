"""`harvestsim sweep-robots`: efficiency and non-productive time against robots per picker, beside published points."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.atomic import check_writable_dir
from harvestsim.errors import UserInputError

from .backend_options import add_backend_options, execution_from_args
from .evaluate import add_rate_options, add_replay_options, obs_kwargs_from, prepare_observations, validate_spec
from .library import add_library_arguments
from .options import add_obs_option, add_scenario_option, non_negative_int, positive_float, positive_int
from .scenario_options import add_scenario_overrides, scenario_from_args, scenario_slug


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "sweep-robots",
        help="how many robots per picker? efficiency and non-productive time over a robot-count range",
        description="Run agents over a range of robot counts (0 = all-manual) on one scenario; print a table, write "
        "CSV/JSON and a PNG of efficiency and non-productive time against robots per picker with the published UC "
        "Davis points on the same axes. Resumable: rerun the same command to finish an interrupted sweep.",
    )
    add_scenario_option(parser, default="ucdavis-field")
    parser.add_argument("--robots", dest="robot_counts", default="0:12", metavar="RANGE",
                        help="robot counts: start:stop[:step] (inclusive) or a comma list; 0 = no robots")
    parser.add_argument("--agents", default="call,bfl,predictive,oracle", help="comma list of agents "
                        "(default call,bfl,predictive,oracle; the no-robots baseline is always run)")
    add_obs_option(parser, default="oracle")
    add_rate_options(parser)
    parser.add_argument("--seeds", type=positive_int, default=3,
                        help="episodes per condition (seeds seed, seed+1, ...)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--shift-minutes", type=positive_float, default=120.0, help="episode length (default 120)")
    parser.add_argument("--decision-interval", type=positive_float, default=5.0,
                        help="seconds between dispatch decisions")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweep-robots-SCENARIO)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_backend_options(parser)
    add_scenario_overrides(parser, robots=False)
    add_library_arguments(parser)
    add_replay_options(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.evaluation import EvaluationSpec
    from agents.registry import check_agent_name
    from agents.robot_sweep import (
        RobotSweepSpec,
        format_robot_table,
        parse_robot_counts,
        run_robot_sweep,
        write_robot_sweep,
    )

    robots = parse_robot_counts(args.robot_counts)
    agents = tuple(dict.fromkeys(a.strip() for a in args.agents.split(",") if a.strip()))
    if not agents:
        raise UserInputError("--agents needs at least one agent")
    for name in agents:
        check_agent_name(name)
    if args.seeds < 1:
        raise UserInputError(f"--seeds must be >= 1 (got {args.seeds})")
    scenario = scenario_from_args(args)
    spec = RobotSweepSpec(
        scenario=scenario,
        robots=robots,
        agents=agents,
        obs=args.obs,
        obs_kwargs=obs_kwargs_from(args),
        seeds=args.seeds,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
        decision_interval_s=args.decision_interval,
    )
    for agent in agents:  # every agent builds on the largest robot count before any long work
        validate_spec(EvaluationSpec(agent=agent, scenario=spec.scenario_with(max(robots)), obs=args.obs,
                                     obs_kwargs=spec.obs_kwargs, episode_s=spec.episode_s,
                                     decision_interval_s=spec.decision_interval_s))
    out = args.out or Path("runs") / f"sweep-robots-{scenario_slug(scenario)}"
    check_writable_dir(out)  # before the library build and the sweep
    execution = execution_from_args(args)
    prepare_observations(args, execution)
    result = run_robot_sweep(spec, out, progress=not args.no_progress, execution=execution)
    paths = write_robot_sweep(result, out)
    print(f"{scenario.name}: {result.n_pickers} pickers, {args.obs} observations, {args.seeds} seeds of "
          f"{args.shift_minutes:g} min; mean ± 95% CI; NPT change per tray against no robots")
    print(format_robot_table(result))
    print(f"\nwrote {paths['csv']}, {paths['json']} and {paths['png']}")
    return 0
