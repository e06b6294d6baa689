"""`harvestsim evaluate`: score one agent over seeded episodes; prints a table, writes CSV + JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.errors import UserInputError

from .library import add_library_arguments


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Scenario, observation-source and episode options shared by evaluate-like commands."""
    parser.add_argument(
        "--scenario", default="polytunnel", help="scenario preset: paper, polytunnel, orchard"
    )
    parser.add_argument(
        "--obs", default="replay", help="observation source: replay (default), oracle, confusion, live"
    )
    parser.add_argument("--sensitivity", type=float, default=None, help="confusion source: P(FL=P | picking)")
    parser.add_argument(
        "--specificity", type=float, default=None, help="confusion source: P(FL=NP | not picking)"
    )
    parser.add_argument(
        "--persistence", type=float, default=None, help="confusion source: error run persistence"
    )
    parser.add_argument("--episodes", type=int, default=10, help="episodes (seeds seed, seed+1, ...)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--shift-minutes", type=float, default=60.0, help="episode length in simulated minutes"
    )
    parser.add_argument(
        "--decision-interval", type=float, default=5.0, help="seconds between dispatch decisions"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
    add_library_arguments(parser)


def obs_kwargs_from(args: argparse.Namespace) -> dict[str, float | str]:
    """Keyword arguments of the chosen observation source (confusion rates; replay's library and cache)."""
    kwargs: dict[str, float | str] = {
        k: getattr(args, k)
        for k in ("sensitivity", "specificity", "persistence")
        if getattr(args, k) is not None
    }
    if kwargs and args.obs != "confusion":
        raise UserInputError(f"--{next(iter(kwargs))} applies only to --obs confusion (got --obs {args.obs})")
    if args.obs in ("replay", "live"):
        kwargs["library"] = getattr(args, "library", "default")
        if getattr(args, "cache_dir", None) is not None:
            kwargs["root"] = str(args.cache_dir)
    return kwargs


def validate_spec(spec) -> None:
    """Build the env once with the cheap oracle source, so a bad setting fails before any long preparation."""
    from dataclasses import replace

    from agents.evaluation import make_env

    make_env(replace(spec, obs="oracle", obs_kwargs={}))
    if spec.obs == "confusion":
        from harvestsim.observations import ConfusionConfig

        ConfusionConfig(**spec.obs_kwargs)


def prepare_observations(args: argparse.Namespace) -> None:
    """Check ``--obs`` and, for replay on the default library, build that library first when it is missing."""
    import envs  # noqa: F401  (registers the replay sources)
    from harvestsim.observations import available_sources

    if args.obs not in available_sources():
        raise UserInputError(f"unknown --obs {args.obs!r} (allowed: {', '.join(available_sources())})")
    if args.obs in ("replay", "live") and args.library == "default":
        from perception.default_library import DefaultLibrarySpec, ensure_default_library

        ensure_default_library(DefaultLibrarySpec(detector=args.detector), args.cache_dir, not args.no_progress)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "evaluate",
        help="score an agent on tray-collection latency",
        description="Run seeded episodes of TrayDispatch with one agent; print mean ± 95%% CI and write CSV/JSON.",
    )
    parser.add_argument(
        "--agent",
        default="bfl",
        help="bfl, bfl:lexicographical, bfl:nearest, "
        "bfl:uniform_utilisation, predictive, oracle, random, no-robots",
    )
    add_scenario_arguments(parser)
    parser.add_argument("--out", type=Path, default=None, help="output directory (default runs/evaluate-...)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.evaluation import EvaluationSpec, evaluate, format_table, write_results
    from agents.registry import check_agent_name
    from harvestsim.world import ScenarioConfig

    check_agent_name(args.agent)
    ScenarioConfig.preset(args.scenario)
    if args.episodes < 1:
        raise UserInputError(f"--episodes must be >= 1 (got {args.episodes})")
    obs_kwargs = obs_kwargs_from(args)
    spec = EvaluationSpec(
        agent=args.agent,
        scenario=args.scenario,
        obs=args.obs,
        obs_kwargs=obs_kwargs,
        episodes=args.episodes,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
        decision_interval_s=args.decision_interval,
    )
    validate_spec(spec)
    prepare_observations(args)
    result = evaluate(spec, progress=not args.no_progress)
    out = args.out or Path("runs") / f"evaluate-{args.agent.replace(':', '-')}-{args.scenario}-{args.obs}"
    csv_path, json_path = write_results([result], out)
    print(
        f"{args.agent} on {args.scenario} with {args.obs} observations, {args.episodes} episodes "
        f"(seeds {args.seed}..{args.seed + args.episodes - 1}), mean ± 95% CI"
    )
    print(format_table([result]))
    print(f"\nwrote {csv_path} and {json_path}")
    return 0
