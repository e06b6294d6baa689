"""The ``ray`` execution backend of :func:`harvestsim.parallel.run_jobs`: one Ray task per job.

Ray is imported here only (never at ``import harvestsim``). Without an address a local cluster with ``jobs``
CPUs is started; ``auto`` / ``HOST:PORT`` connect to a running one (``ray start --head``; docs/cluster.md). A
task whose worker dies is re-run up to ``max_retries`` times (jobs are seeded on their own, so a retry gives the
same result); an exception raised by the job itself is not retried and reaches the caller unchanged.
"""

from __future__ import annotations

import logging
import re
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from harvestsim.errors import UserInputError
from harvestsim.parallel import Execution, Shared, single_threaded

_ADDRESS = re.compile(r"^(?:ray://)?(?P<host>[A-Za-z0-9_.\-]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})$")
_threads_set = False


def check_address(address: str) -> None:
    """``auto`` or ``HOST:PORT`` that accepts a TCP connection now, else one line naming the address."""
    if address == "auto":
        return
    match = _ADDRESS.match(address)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise UserInputError(f"--ray-address {address!r}: expected auto or HOST:PORT (e.g. 10.0.0.5:6379)")
    host = match["host"].strip("[]")
    try:
        with socket.create_connection((host, int(match["port"])), timeout=5.0):
            pass
    except OSError as exc:
        raise UserInputError(f"--ray-address {address!r}: no Ray head answers there ({exc.strerror or exc})"
                             ) from None


def connect(execution: Execution) -> None:
    """Make sure this process is a Ray driver: reuse an initialised Ray, else connect or start a local cluster."""
    import ray

    address = execution.ray_address
    if address is not None:
        check_address(address)
    if ray.is_initialized():
        return
    try:
        if address is None:
            ray.init(num_cpus=execution.jobs, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING)
        else:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = "a local Ray" if address is None else f"the Ray cluster at --ray-address {address!r}"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserInputError(f"cannot start or reach {where}: {first}") from None


def _task(fn: Callable[..., Any], *args: Any) -> Any:
    """One job in a Ray worker (object-store arguments already resolved), OpenCV/torch single-threaded."""
    global _threads_set
    if not _threads_set:
        single_threaded()
        _threads_set = True
    return fn(*args)


def ray_backend(fn: Callable[..., Any], args: Sequence[tuple[Any, ...]], jobs: int, execution: Execution
                ) -> Iterator[tuple[int, Any]]:
    """Submit every job as a task; yield ``(index, result)`` as they finish."""
    import ray
    from ray.exceptions import RayTaskError

    connect(execution)
    remote = ray.remote(num_cpus=1, max_retries=execution.max_retries, retry_exceptions=False)(_task)
    refs: dict[int, Any] = {}  # id(Shared) -> ObjectRef: every Shared value goes to the object store once
    keep: list[Shared] = []  # ids stay unique while the Shared objects live

    def resolve(value: Any) -> Any:
        if isinstance(value, Shared):
            if id(value) not in refs:
                refs[id(value)] = ray.put(value.value)
                keep.append(value)
            return refs[id(value)]  # a top-level ObjectRef argument: the worker gets the value, zero-copy
        return value

    fn_ref = ray.put(fn)
    pending = {remote.remote(fn_ref, *(resolve(a) for a in job)): k for k, job in enumerate(args)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                k = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except RayTaskError as exc:  # the job raised: the same exception as in the process backend
                    raise exc.as_instanceof_cause() from None
                except ray.exceptions.RayError as exc:
                    raise RuntimeError(f"ray task {k} failed after {execution.max_retries} retries: "
                                       f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                                       ) from None
                yield k, result
    finally:
        for ref in pending:  # an error or Ctrl-C here: do not leave the cluster busy with orphaned tasks
            ray.cancel(ref, force=True)
