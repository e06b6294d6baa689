"""`harvestsim train`: train an SB3 dispatch policy (PPO, A2C, MaskablePPO, DQN) into runs/NAME; resumable."""

from __future__ import annotations

import argparse
from pathlib import Path

from .evaluate import add_rate_options, add_replay_options, obs_kwargs_from, prepare_observations
from .library import add_library_arguments
from .options import (
    add_obs_option,
    add_registry_option,
    add_scenario_option,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from .scenario_options import add_scenario_overrides, scenario_changed, scenario_from_args
from .train_extras import add_train_extras, config_from_file, run_seeds


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "train",
        help="train a learned dispatch policy (stable-baselines3)",
        description="Train PPO / A2C / MaskablePPO / RecurrentPPO / DQN on TrayDispatch; writes model.zip, "
        "vecnormalize.pkl, "
        "config.json, checkpoints, validation scores and a learning-curve PNG into --out. "
        "Score the result with `harvestsim evaluate --agent ALGO:OUT/model.zip`.",
    )
    add_registry_option(parser, "--algo", "agents.learned.algorithms:ALGORITHMS", "algorithm", "maskable-ppo",
                        metavar="ALGO")
    add_scenario_option(parser)
    add_obs_option(parser, default="confusion")
    add_rate_options(parser)
    parser.add_argument(
        "--action",
        default="",
        help="action mode: call (per-picker 'send a robot', default for PPO/A2C), dispatch (per-robot orders), "
        "discrete (DQN, the only one it supports)",
    )
    parser.add_argument(
        "--features", default="fill", help="extra per-picker observation features: fill (default), none"
    )
    parser.add_argument("--policy", default="auto", help="network: auto (default), mlp, per-picker")
    parser.add_argument("--picker-hidden", type=positive_int, default=64,
                        help="width of the per-picker policy's shared actor (default 64)")
    parser.add_argument("--timesteps", type=positive_int, default=200_000, help="environment steps (5 s decisions)")
    parser.add_argument("--imitation-timesteps", type=non_negative_int, default=0,
                        help="DAgger steps imitating the privileged oracle before RL (native vector env, call "
                        "actions; one episode of every env per round; 0 = none)")
    parser.add_argument("--imitation-lead", type=non_negative_float, default=None, metavar="SECONDS",
                        help="the imitated teacher calls this many seconds before the oracle would (default: "
                        "105, predictive:roster's validation-tuned margin; 0 = the oracle's own calls)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="training seed (episodes use disjoint env seeds)")
    parser.add_argument("--out", type=Path, required=True, help="run directory, e.g. runs/NAME")
    parser.add_argument("--n-envs", type=positive_int, default=1,
                        help="parallel envs (--vector sb3: SubprocVecEnv when > 1, at most 64; native: up to 4096)")
    add_registry_option(parser, "--vector", "agents.learned.algorithms:VECTOR_BACKENDS",
                        "how the envs are stepped", "native")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    parser.add_argument("--shift-minutes", type=positive_float, default=60.0,
                        help="episode length in simulated minutes")
    parser.add_argument("--learning-rate", type=positive_float, default=3e-4)
    parser.add_argument("--n-steps", type=positive_int, default=512, help="PPO/A2C rollout steps per env")
    parser.add_argument("--batch-size", type=positive_int, default=256)
    parser.add_argument("--ent-coef", type=non_negative_float, default=0.0)
    parser.add_argument("--gamma", type=positive_float, default=0.99)
    parser.add_argument("--eval-every", type=positive_int, default=20_000, help="timesteps between validation runs")
    parser.add_argument("--eval-episodes", type=positive_int, default=3, help="validation episodes (seeds 500000, ...)")
    parser.add_argument("--checkpoint-every", type=positive_int, default=20_000, help="timesteps between checkpoints")
    parser.add_argument("--torch-threads", type=positive_int, default=1, help="torch threads per process")
    parser.add_argument(
        "--max-minutes", type=non_negative_float, default=0.0,
        help="wall-clock budget: stop early and save when spent (0 = none)"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_library_arguments(parser)  # replay / live observations: which clip library
    add_replay_options(parser)
    add_train_extras(parser)  # --config FILE, --seeds K, --backend / --ray-address / --jobs
    add_scenario_overrides(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from agents.learned.config import TrainConfig
    from agents.learned.training import train
    from harvestsim.atomic import check_writable_dir
    from harvestsim.world import scenario_to_dict

    cfg = TrainConfig(
        algo=args.algo,
        scenario=scenario_to_dict(scenario_from_args(args)) if scenario_changed(args) else args.scenario,
        obs=args.obs,
        obs_kwargs=obs_kwargs_from(args),
        action=args.action,
        features=args.features,
        policy=args.policy,
        picker_hidden=args.picker_hidden,
        timesteps=args.timesteps,
        imitation_timesteps=args.imitation_timesteps,
        **({} if args.imitation_lead is None else {"imitation_lead_s": args.imitation_lead}),
        seed=args.seed,
        n_envs=args.n_envs,
        vector=args.vector,
        episode_s=args.shift_minutes * 60.0,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        ent_coef=args.ent_coef,
        gamma=args.gamma,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        checkpoint_every=args.checkpoint_every,
        torch_threads=args.torch_threads,
        max_minutes=args.max_minutes,
    )
    if args.config is not None:
        cfg = config_from_file(args.config, cfg)
    check_writable_dir(args.out)  # before the library build and training
    prepare_observations(args)  # checks --obs; builds the default clip library for replay when missing
    if args.seeds > 1 or args.backend != "process":
        return run_seeds(args, cfg)
    result = train(cfg, args.out, resume=args.resume, progress=not args.no_progress)
    print(
        f"trained {cfg.algo} ({cfg.action_mode} actions) for {result.timesteps} steps "
        f"({result.steps_per_s:.0f} steps/s over {result.wall_s:.0f} s this session)"
    )
    if result.last_validation:
        v = result.last_validation
        print(f"validation: latency {v['latency_mean_s']} s, false dispatches {v['false_dispatches']}")
    print(f"wrote {result.model_path} (score it: harvestsim evaluate --agent {cfg.algo}:{result.model_path})")
    print(f"learning curve: {result.curve_path}")
    return 0
