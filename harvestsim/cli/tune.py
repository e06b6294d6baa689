"""`harvestsim tune`: PPO hyper-parameter search with Ray Tune (ASHA) on the replay env; saves best.json."""

from __future__ import annotations

import argparse
from pathlib import Path

from .evaluate import add_rate_options, add_replay_options, obs_kwargs_from, prepare_observations
from .library import add_library_arguments
from .options import (
    add_obs_option,
    add_scenario_option,
    non_negative_int,
    positive_float,
    positive_int,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "tune",
        help="search PPO hyper-parameters with Ray Tune (ASHA); saves the best config",
        description="Sample PPO hyper-parameters (learning rate, n_steps, gamma, ent_coef, network width), train each "
        "trial with validation every --eval-every steps, let ASHA stop the poor ones, and write OUT/best.json "
        "(reproduce it: harvestsim train --config OUT/best.json --out DIR), OUT/trials.csv and Tune's checkpoints "
        "under OUT/tune. Runs on a local Ray, or on a cluster with --ray-address.",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder, e.g. runs/tune")
    parser.add_argument("--algo", choices=("ppo", "maskable-ppo"), default="ppo")
    add_scenario_option(parser)
    add_obs_option(parser, default="replay")
    add_rate_options(parser)
    parser.add_argument("--trials", type=positive_int, default=4, help="sampled configurations (default 4)")
    parser.add_argument("--timesteps", type=positive_int, default=8192, help="steps per trial (default 8192)")
    parser.add_argument("--eval-every", type=positive_int, default=2048,
                        help="steps between validations = ASHA's rungs (default 2048)")
    parser.add_argument("--eval-episodes", type=positive_int, default=2)
    parser.add_argument("--shift-minutes", type=positive_float, default=30.0, help="episode length (default 30)")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    add_library_arguments(parser)
    add_replay_options(parser)
    parser.add_argument("--ray-address", default=None, metavar="ADDRESS",
                        help="auto or HOST:PORT of a running Ray cluster (default: start a local one)")
    parser.add_argument("--jobs", type=positive_int, default=None,
                        help="CPUs of the local Ray = concurrent trials (default: the cores, at most 4)")
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.learned.config import TrainConfig
    from agents.learned.tune import BEST_FILE, METRIC, tune_ppo
    from harvestsim.atomic import check_writable_dir
    from harvestsim.parallel import Execution, default_jobs

    base = TrainConfig(algo=args.algo, scenario=args.scenario, obs=args.obs, obs_kwargs=obs_kwargs_from(args),
                       timesteps=args.timesteps, seed=args.seed, episode_s=args.shift_minutes * 60.0,
                       eval_every=args.eval_every, eval_episodes=args.eval_episodes)
    check_writable_dir(args.out)
    execution = Execution(backend="ray", jobs=args.jobs or default_jobs(), ray_address=args.ray_address)
    execution.check()  # start or reach Ray now: a bad address is one line
    prepare_observations(args)  # builds the default clip library when the shipped streams do not serve
    from agents.learned.tune import TuneSpec

    summary = tune_ppo(base, args.out, TuneSpec(trials=args.trials), progress=not args.no_progress)
    best = summary["best"]
    print(f"tune {args.algo} on {args.scenario}/{args.obs}: {len(summary['trials'])} trials, best validation "
          f"latency {best[METRIC]:.1f} s with " + ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                                                           for k, v in best.items() if k != METRIC))
    print(f"wrote {args.out / BEST_FILE} (train it: harvestsim train --config {args.out / BEST_FILE} --out DIR), "
          f"{args.out / 'trials.csv'}; checkpoints in {summary['storage']}")
    return 0
