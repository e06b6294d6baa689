"""``--backend`` / ``--ray-address`` / ``--jobs``: where a command's jobs run (:mod:`harvestsim.parallel`)."""

from __future__ import annotations

import argparse

from .options import add_registry_option, positive_int

BACKENDS = "harvestsim.parallel:BACKENDS"


def add_backend_options(parser: argparse.ArgumentParser, jobs: bool = True, jobs_default: str = "1") -> None:
    """The execution options; ``jobs=False`` where the command already has its own ``--jobs``."""
    add_registry_option(parser, "--backend", BACKENDS, "where jobs run", "process", metavar="BACKEND")
    parser.add_argument("--ray-address", default=None, metavar="ADDRESS",
                        help="--backend ray: auto or HOST:PORT of a running cluster (`ray start --head`); "
                             "default: start a local Ray with --jobs CPUs")
    if jobs:
        parser.add_argument("--jobs", type=positive_int, default=None,
                            help=f"parallel workers (default {jobs_default}; local Ray: the cores, at most 4)")


def execution_from_args(args: argparse.Namespace, default: int = 1):
    """The :class:`harvestsim.parallel.Execution` the options describe, connected (Ray started or reached) so a bad
    address is one line before any long work."""
    from harvestsim.parallel import Execution, default_jobs

    jobs = args.jobs if getattr(args, "jobs", None) is not None else (
        default_jobs() if args.backend == "ray" else default)
    execution = Execution(backend=args.backend, jobs=jobs, ray_address=args.ray_address)
    execution.check()
    return execution
