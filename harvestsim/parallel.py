"""Run independent, seeded jobs over workers, with a progress bar: one entry point (:func:`run_jobs`), two backends.

Backends (:data:`BACKENDS`, the CLI's ``--backend`` choices): ``process`` (default; in this process when ``jobs <=
1``, else a spawn process pool) and ``ray`` (tasks on a Ray cluster, :mod:`harvestsim.ray_backend`; Ray is
imported only there). Each job must depend only on its arguments, so results are the same whatever the backend
and ``jobs`` are; workers run OpenCV and torch single-threaded so N workers share N cores without
oversubscription. Large read-only inputs go in :class:`Shared` (Ray: put in the object store once).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, TypeVar

from tqdm import tqdm

from harvestsim.errors import UserInputError
from harvestsim.registry import Registry

T = TypeVar("T")

# A backend: ``(fn, args, jobs, execution) -> iterator of (index, result)`` in completion order.
Backend = Callable[[Callable[..., Any], Sequence[tuple[Any, ...]], int, "Execution"], Iterator[tuple[int, Any]]]
BACKENDS: Registry[Backend] = Registry("execution backend", error=UserInputError)


def default_jobs() -> int:
    """Worker processes to use by default: the CPU cores available to this process, at most 4."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(4, cores))


@dataclass(frozen=True)
class Execution:
    """Where jobs run: ``backend`` (a :data:`BACKENDS` name), ``jobs`` (process workers; for Ray the CPUs of a
    local cluster started here), ``ray_address`` (``auto`` or ``HOST:PORT`` of a running cluster; None starts a
    local one) and ``max_retries`` (Ray re-runs a task whose worker died this many times)."""

    backend: str = "process"
    jobs: int = 1
    ray_address: str | None = None
    max_retries: int = 3

    def __post_init__(self) -> None:
        BACKENDS.get(self.backend)  # unknown backend: one line naming the allowed ones
        if not isinstance(self.jobs, int) or self.jobs < 1:
            raise UserInputError(f"jobs must be an integer >= 1 (got {self.jobs!r})")
        if self.ray_address is not None and self.backend != "ray":
            raise UserInputError(f"--ray-address applies to --backend ray, not {self.backend!r}")
        if self.max_retries < 0:
            raise UserInputError(f"max_retries must be >= 0 (got {self.max_retries!r})")

    @property
    def parallel(self) -> bool:
        """Whether jobs leave this process (then each must rebuild what it needs from its arguments)."""
        return self.backend != "process" or self.jobs > 1

    def check(self) -> None:
        """Connect now (Ray: start or reach the cluster), so a bad address fails before any long work."""
        if self.backend == "ray":
            from harvestsim.ray_backend import connect

            connect(self)



class Shared:
    """A large read-only job argument (e.g. replay streams): the ``ray`` backend puts it in the object store once
    and hands every task the same copy; the process backend passes the value itself."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value


def unwrap(value: Any) -> Any:
    """The value behind a :class:`Shared` (or the value itself)."""
    return value.value if isinstance(value, Shared) else value


def single_threaded() -> None:
    """OpenCV, OpenMP/BLAS and torch on one thread each (worker initializer of every backend). torch is not
    imported for this: one imported later reads ``OMP_NUM_THREADS``."""
    import sys

    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[name] = "1"
    import cv2

    cv2.setNumThreads(1)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


_single_threaded = single_threaded  # the old private name


def call_unwrapped(fn: Callable[..., T], *args: Any) -> T:
    return fn(*(unwrap(a) for a in args))


def _process_backend(fn: Callable[..., Any], args: Sequence[tuple[Any, ...]], jobs: int, execution: Execution
                     ) -> Iterator[tuple[int, Any]]:
    if jobs <= 1 or len(args) <= 1:
        for k, a in enumerate(args):
            yield k, call_unwrapped(fn, *a)
        return
    # "spawn", not fork: the parent may hold OpenCV / torch thread pools, which a forked child can deadlock on
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(args)), mp_context=context, initializer=single_threaded) as pool:
        futures = {pool.submit(call_unwrapped, fn, *a): k for k, a in enumerate(args)}
        for future in as_completed(futures):
            yield futures[future], future.result()


BACKENDS.register("process", _process_backend, help="this machine's process pool (default)")
BACKENDS.register("ray", "harvestsim.ray_backend:ray_backend",
                  help="tasks on a Ray cluster (--ray-address auto|HOST:PORT, else a local one)")
SERIAL = Execution()  # in this process, one job after the other


def run_jobs(
    fn: Callable[..., T],
    args: Sequence[tuple[Any, ...]],
    jobs: int = 1,
    desc: str = "",
    progress: bool = True,
    unit: str = "job",
    backend: str | Execution = "process",
    ray_address: str | None = None,
    on_result: Callable[[int, T], None] | None = None,
) -> list[T]:
    """``[fn(*a) for a in args]``, in that order, over ``jobs`` workers of ``backend`` (a name or an
    :class:`Execution`, which then also gives ``jobs``). ``on_result(index, result)`` runs in this process as each
    job finishes (journals: a killed run keeps what finished)."""
    execution = backend if isinstance(backend, Execution) else Execution(backend, max(1, jobs), ray_address)
    run = BACKENDS.get(execution.backend).load()
    results: list[Any] = [None] * len(args)
    with tqdm(total=len(args), desc=desc, unit=unit, disable=not progress) as bar:
        for k, result in run(fn, args, execution.jobs, execution):
            results[k] = result
            if on_result is not None:
                on_result(k, result)
            bar.update()
    return results
