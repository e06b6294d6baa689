"""Run independent, seeded jobs (one video each) over worker processes, with a progress bar.

Each job must depend only on its arguments, so results are the same whatever ``jobs`` is; workers run OpenCV
and torch single-threaded so two processes share two cores without oversubscription.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")


def default_jobs() -> int:
    """Worker processes to use by default: the CPU cores available to this process, at most 4."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(4, cores))


def _single_threaded() -> None:
    import cv2

    cv2.setNumThreads(1)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def run_jobs(
    fn: Callable[..., T],
    args: Sequence[tuple[Any, ...]],
    jobs: int = 1,
    desc: str = "",
    progress: bool = True,
    unit: str = "job",
) -> list[T]:
    """``[fn(*a) for a in args]``, in that order, over ``jobs`` processes (in this process when ``jobs <= 1``)."""
    if jobs <= 1 or len(args) <= 1:
        return [fn(*a) for a in tqdm(args, desc=desc, unit=unit, disable=not progress)]
    results: list[Any] = [None] * len(args)
    # "spawn", not fork: the parent may hold OpenCV / torch thread pools, which a forked child can deadlock on
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(args)), mp_context=context, initializer=_single_threaded
    ) as pool:
        futures = {pool.submit(fn, *a): k for k, a in enumerate(args)}
        for future in tqdm(as_completed(futures), total=len(futures), desc=desc, unit=unit, disable=not progress):
            results[futures[future]] = future.result()
    return results
