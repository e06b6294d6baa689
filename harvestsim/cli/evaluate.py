"""`harvestsim evaluate`: score one agent over seeded episodes; prints a table, writes CSV + JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.atomic import check_writable_dir
from harvestsim.errors import UserInputError

from .backend_options import add_backend_options, execution_from_args
from .library import add_library_arguments
from .options import (
    add_agent_option,
    add_obs_option,
    add_scenario_option,
    agent_slug,
    detector_spec,
    non_negative_int,
    positive_float,
    positive_int,
    probability,
)
from .scenario_options import add_scenario_overrides, scenario_from_args, scenario_slug

RATE_FLAGS = ("sensitivity", "specificity", "persistence")  # settings of sources with a confusion-rate config


def add_rate_options(parser: argparse.ArgumentParser) -> None:
    """The confusion source's rates as flags (``ConfusionConfig`` fields; see :func:`obs_kwargs_from`)."""
    parser.add_argument("--sensitivity", type=probability, default=None, help="confusion source: P(FL=P | picking)")
    parser.add_argument("--specificity", type=probability, default=None,
                        help="confusion source: P(FL=NP | not picking)")
    parser.add_argument("--persistence", type=probability, default=None, help="confusion source: error run persistence")


def camera_spacing(text: str) -> float | str | None:
    """``--camera-spacing``: metres between the cameras along a row, ``headland`` (one camera per row) or ``visible``
    (the default: the library's filmed range)."""
    word = text.strip().lower()
    if word in ("headland", "visible"):
        return None if word == "headland" else "visible"
    return positive_float(text)


def add_replay_options(parser: argparse.ArgumentParser) -> None:
    """Settings of a source that replays a clip library: where the cameras stand (``ReplaySource``)."""
    parser.add_argument(
        "--camera-spacing", type=camera_spacing, default="visible", metavar="M",
        help="replay: metres between the cameras along each row, each filming the pickers ahead of it (default: the "
             "library's filmed range, 25 m), or 'headland' for one camera per row")


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Scenario, observation-source and episode options shared by evaluate-like commands."""
    add_scenario_option(parser)
    add_obs_option(parser)
    add_rate_options(parser)
    parser.add_argument("--episodes", type=positive_int, default=10, help="episodes (seeds seed, seed+1, ...)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument(
        "--shift-minutes", type=positive_float, default=60.0, help="episode length in simulated minutes"
    )
    parser.add_argument(
        "--decision-interval", type=positive_float, default=5.0, help="seconds between dispatch decisions"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
    add_library_arguments(parser)
    add_replay_options(parser)


def _source_settings(name: str) -> set[str]:
    """Fields of observation source ``name``'s config dataclass (none when it has no config)."""
    from dataclasses import fields

    from harvestsim.observations import SOURCES

    ctype = SOURCES.get(name).config_type()
    return {f.name for f in fields(ctype)} if ctype is not None else set()


def reads_library(name: str) -> bool:
    """Whether observation source ``name`` replays a clip library (its factory takes ``library=``)."""
    import inspect

    from harvestsim.observations import SOURCES

    return "library" in inspect.signature(SOURCES.get(name).load()).parameters


def obs_kwargs_from(args: argparse.Namespace) -> dict[str, float | str]:
    """Keyword arguments of the chosen observation source: its config settings given as flags (confusion rates),
    and the clip library and cache for a source that reads one."""
    from harvestsim.observations import SOURCES

    kwargs: dict[str, float | str] = {k: getattr(args, k) for k in RATE_FLAGS if getattr(args, k) is not None}
    bad = sorted(set(kwargs) - _source_settings(args.obs))
    if bad:
        takes = [s for s in SOURCES if bad[0] in _source_settings(s)]
        raise UserInputError(f"--{bad[0]} applies only to --obs {' / '.join(takes)} (got --obs {args.obs})")
    spacing = getattr(args, "camera_spacing", "visible")
    if reads_library(args.obs):
        kwargs["library"] = getattr(args, "library", "default")
        if getattr(args, "cache_dir", None) is not None:
            kwargs["root"] = str(args.cache_dir)
        if spacing != "visible":
            kwargs["camera_spacing_m"] = spacing
    elif spacing != "visible":
        raise UserInputError(f"--camera-spacing applies only to a source that replays a clip library (got --obs "
                             f"{args.obs})")
    return kwargs


def validate_spec(spec) -> None:
    """Build the env once with the cheap oracle source, so a bad setting fails before any long preparation."""
    from dataclasses import replace

    from agents.evaluation import make_env
    from harvestsim.observations import SOURCES

    make_env(replace(spec, obs="oracle", obs_kwargs={}))
    config = SOURCES.get(spec.obs).config_type()
    if config is not None:  # the source's settings (confusion rates) fail here, not in the first episode
        config(**spec.obs_kwargs)
    check_replay_settings(spec.obs_kwargs)


def check_replay_settings(obs_kwargs: dict) -> None:
    """A replay setting that would fail the first episode fails now, before any library build (one line)."""
    if "camera_spacing_m" in obs_kwargs:
        from envs.replay import check_camera_spacing

        check_camera_spacing(obs_kwargs["camera_spacing_m"])


def prepare_observations(args: argparse.Namespace, execution=None) -> None:
    """For a source that replays the default clip library, build that library (with ``--detector``/``--weights``)
    first when it is missing (on Ray when ``execution`` is the ray backend)."""
    if reads_library(args.obs) and args.library == "default":
        prepare_default_library(args, execution)


def prepare_default_library(args: argparse.Namespace, execution=None) -> None:
    """The default library for ``--detector``/``--weights``: the streams shipped with the package when they match
    (nothing to build: a fresh install replays at once), else built in the cache (on Ray with that backend)."""
    from perception.default_library import DefaultLibrarySpec, ensure_default_library, shipped_serves

    spec = DefaultLibrarySpec(detector=detector_spec(args))
    if shipped_serves(spec, args.cache_dir):
        print("replay library 'default': the streams shipped with the package (no build needed)")
        return
    ray = execution if execution is not None and execution.backend == "ray" else None
    ensure_default_library(spec, args.cache_dir, not args.no_progress, execution=ray)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "evaluate",
        help="score an agent on tray-collection latency",
        description="Run seeded episodes of TrayDispatch with one agent; print mean ± 95%% CI and write CSV/JSON.",
    )
    add_agent_option(parser)
    add_scenario_arguments(parser)
    parser.add_argument("--out", type=Path, default=None, help="output directory (default runs/evaluate-...)")
    add_backend_options(parser)
    add_scenario_overrides(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.evaluation import EvaluationSpec, evaluate, format_table, write_results
    from agents.registry import check_agent_name

    check_agent_name(args.agent)  # a learned policy's model file
    if args.episodes < 1:
        raise UserInputError(f"--episodes must be >= 1 (got {args.episodes})")
    obs_kwargs = obs_kwargs_from(args)
    scenario = scenario_from_args(args)
    spec = EvaluationSpec(
        agent=args.agent,
        scenario=scenario,
        obs=args.obs,
        obs_kwargs=obs_kwargs,
        episodes=args.episodes,
        seed=args.seed,
        episode_s=args.shift_minutes * 60.0,
        decision_interval_s=args.decision_interval,
    )
    validate_spec(spec)
    out = args.out or Path("runs") / f"evaluate-{agent_slug(args.agent)}-{scenario_slug(scenario)}-{args.obs}"
    check_writable_dir(out)  # before any episode runs: a bad --out must not cost the work
    execution = execution_from_args(args)
    prepare_observations(args, execution)
    result = evaluate(spec, progress=not args.no_progress, execution=execution)
    csv_path, json_path = write_results([result], out)
    print(
        f"{args.agent} on {scenario.name} with {args.obs} observations, {args.episodes} episodes "
        f"(seeds {args.seed}..{args.seed + args.episodes - 1}), mean ± 95% CI"
    )
    print(format_table([result]))
    print(f"\nwrote {csv_path} and {json_path}")
    return 0
