"""`harvestsim evaluate`: score one agent over seeded episodes; prints a table, writes CSV + JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.errors import UserInputError


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Scenario, observation-source and episode options shared by evaluate-like commands."""
    parser.add_argument(
        "--scenario", default="polytunnel", help="scenario preset: paper, polytunnel, orchard"
    )
    parser.add_argument("--obs", default="confusion", help="observation source: oracle, confusion (default)")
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


def obs_kwargs_from(args: argparse.Namespace) -> dict[str, float]:
    kwargs = {
        k: getattr(args, k)
        for k in ("sensitivity", "specificity", "persistence")
        if getattr(args, k) is not None
    }
    if kwargs and args.obs != "confusion":
        raise UserInputError(f"--{next(iter(kwargs))} applies only to --obs confusion (got --obs {args.obs})")
    return kwargs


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
    from harvestsim.observations import available_sources
    from harvestsim.world import ScenarioConfig

    check_agent_name(args.agent)
    ScenarioConfig.preset(args.scenario)
    if args.obs not in available_sources():
        raise UserInputError(f"unknown --obs {args.obs!r} (allowed: {', '.join(available_sources())})")
    if args.episodes < 1:
        raise UserInputError(f"--episodes must be >= 1 (got {args.episodes})")
    spec = EvaluationSpec(
        agent=args.agent,
        scenario=args.scenario,
        obs=args.obs,
        obs_kwargs=obs_kwargs_from(args),
        episodes=args.episodes,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
        decision_interval_s=args.decision_interval,
    )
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
