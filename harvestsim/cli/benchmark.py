"""`harvestsim benchmark`: the main job — agents × observation sources × seeds, table + CSV/JSON + report + plots."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.atomic import check_writable_dir
from harvestsim.errors import UserInputError
from harvestsim.parallel import default_jobs

from .backend_options import add_backend_options, execution_from_args
from .evaluate import add_replay_options, check_replay_settings, prepare_default_library
from .library import add_library_arguments
from .options import (
    add_agent_option,
    add_registry_option,
    add_scenario_option,
    non_negative_int,
    plain_name,
    positive_float,
    positive_int,
)
from .scenario_options import add_scenario_overrides, scenario_from_args

BENCHMARK_SOURCES = "agents.benchmark:BENCHMARK_SOURCES"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "benchmark",
        help="score every agent under oracle, replay and confusion observations",
        description="Run the benchmark (resumable) and write runs/<name>/ with results CSV + JSON, report.md and "
        "plots. Uses the shipped default streams, or builds the default clip library first when needed.",
    )
    add_scenario_option(parser)
    add_agent_option(parser, append=True)
    parser.add_argument("--only", action="store_true", help="run only the --agent ones, not the default set")
    add_registry_option(parser, "--sources", BENCHMARK_SOURCES, "comma list (default: all) of", metavar="LIST",
                        check=False)
    parser.add_argument("--seeds", type=positive_int, default=None,
                        help="episodes per condition (seeds seed, seed+1, ...; default 10, BenchmarkSpec.seeds)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--shift-minutes", type=positive_float, default=60.0)
    parser.add_argument("--no-ladder", action="store_true", help="skip the confusion accuracy ladder")
    parser.add_argument("--name", default="benchmark", help="run name: results go to runs/<name>/")
    parser.add_argument("--out", type=Path, default=None, help="output directory (overrides runs/<name>)")
    add_library_arguments(parser)
    add_replay_options(parser)
    add_backend_options(parser, jobs_default="the cores, at most 4")
    parser.add_argument("--no-progress", action="store_true")
    add_scenario_overrides(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.benchmark import (
        BENCHMARK_SOURCES,
        DEFAULT_AGENTS,
        BenchmarkSpec,
        format_paired,
        paired_rows,
        perception_rates,
        run_benchmark,
        to_results,
        write_outputs,
    )
    from agents.evaluation import format_table
    from agents.registry import check_agent_name

    sources = (tuple(s.strip() for s in args.sources.split(",") if s.strip()) if args.sources is not None
               else BenchmarkSpec.sources)
    bad = [s for s in sources if s not in BENCHMARK_SOURCES]
    if bad or not sources:
        raise UserInputError(f"--sources {args.sources!r}: allowed {', '.join(BENCHMARK_SOURCES)}")
    if args.only and not args.agent:
        raise UserInputError("--only needs at least one --agent")
    agents = (
        tuple(args.agent) if args.only else DEFAULT_AGENTS + tuple(a for a in args.agent if a not in DEFAULT_AGENTS)
    )
    for name in agents:
        check_agent_name(name)
    if args.seeds is None:
        args.seeds = BenchmarkSpec.seeds
    if args.seeds < 1:
        raise UserInputError(f"--seeds must be >= 1 (got {args.seeds})")
    from agents.evaluation import EvaluationSpec

    from .evaluate import validate_spec

    scenario = scenario_from_args(args)
    validate_spec(EvaluationSpec(agent=agents[0], scenario=scenario, episode_s=args.shift_minutes * 60.0))
    out = args.out or Path("runs") / plain_name(args.name, "--name")
    check_writable_dir(out)  # before the library build and the episodes
    # Ray started or reached now: a bad address fails before the work
    execution = execution_from_args(args, default=default_jobs())
    progress = not args.no_progress
    if args.camera_spacing != "visible":
        if "replay" not in sources:
            raise UserInputError("--camera-spacing applies only to the replay source "
                                 f"(got --sources {','.join(sources)})")
        check_replay_settings({"camera_spacing_m": args.camera_spacing})
    rates = None
    if "replay" in sources or "confusion" in sources:
        if args.library == "default":
            prepare_default_library(args, execution)
        rates = perception_rates(args.library, args.cache_dir)
    spec = BenchmarkSpec(
        name=args.name,
        scenario=scenario,
        agents=agents,
        sources=sources,
        seeds=args.seeds,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
        library=args.library,
        cache_dir=str(args.cache_dir) if args.cache_dir else None,
        camera_spacing_m=args.camera_spacing,
        ladder=() if args.no_ladder else BenchmarkSpec.ladder,
    )
    rows = run_benchmark(spec, out, rates, progress=progress, execution=execution)
    paths = write_outputs(spec, rows, rates, out)
    print(
        f"benchmark {args.name!r}: {scenario.name}, {args.seeds} seeds, {args.shift_minutes:g}-minute shifts; "
        "mean ± 95% CI"
    )
    if rates:
        print(
            f"replay library {args.library!r}: FL sensitivity {rates['sensitivity']:.3f}, specificity "
            f"{rates['specificity']:.3f}, miss rate {rates['miss_rate']:.3f}, error persistence "
            f"{rates['persistence']:.3f}"
        )
    print(format_table(to_results(spec, rows)))
    paired = paired_rows(rows)
    if paired:
        print(f"\nagainst no-robots, paired by seed ({args.seeds} seeds; mean difference ± 95% CI, Wilcoxon p, "
              "seeds faster, latency / the agent's oracle-observation latency)")
        print(format_paired(paired))
    print(f"\nwrote {paths['csv']}, {paths['json']}, {paths['paired']}, {paths['report']}, {paths['cdf']} and "
          f"{paths['accuracy']}")
    return 0
