"""Episodes as independent jobs for :func:`harvestsim.parallel.run_jobs` (benchmark, sweeps, evaluate).

A job gets everything it needs as arguments (the evaluation spec, the episode seed and, for replay, the clip
library's streams as a :class:`harvestsim.parallel.Shared`: Ray's object store, not a disk read per task) and
depends on nothing else, so any backend and any number of workers give the same results. Each worker keeps the
env and agent of its last spec alive, so consecutive episodes of one condition do not rebuild them.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from typing import Any

from harvestsim.parallel import Shared

from .evaluation import EvaluationSpec, make_env, run_episode
from .registry import make_agent

REPLAY_SOURCES = ("replay",)  # sources whose factory takes the library's streams as ``streams=``
_cache: dict[str, Any] = {"key": None, "pair": None}  # this worker's env + agent of its last spec


def library_streams(obs: str, obs_kwargs: dict[str, Any]) -> Shared | None:
    """The replay library's streams, loaded once here to be shared with every job (None for other sources)."""
    if obs not in REPLAY_SOURCES or "streams" in obs_kwargs:
        return None
    from perception.library import load_library_streams

    return Shared(load_library_streams(obs_kwargs.get("library", "default"), obs_kwargs.get("root")))


def _fingerprint(streams: Any) -> str:
    if streams is None:
        return ""
    digest = hashlib.blake2b(digest_size=12)
    for name in ("gt_class", "fl", "gt_activity", "band"):
        digest.update(getattr(streams, name).tobytes())
    return digest.hexdigest()


def env_and_agent(spec: EvaluationSpec, streams: Any = None) -> tuple[Any, Any]:
    """The env and agent of ``spec`` (agent seeded with ``spec.seed``), reused while the spec stays the same."""
    key = repr(spec) + _fingerprint(streams)
    if _cache["key"] != key:
        if streams is not None:
            spec = replace(spec, obs_kwargs={**spec.obs_kwargs, "streams": streams})
        env = make_env(spec)
        _cache["key"], _cache["pair"] = None, None  # drop the old env first
        _cache["key"], _cache["pair"] = key, (env, make_agent(spec.agent, env, seed=spec.seed))
    return _cache["pair"]


def play_episode(spec: EvaluationSpec, seed: int, streams: Any = None) -> dict[str, Any]:
    """One seeded episode: ``{"seed", "metrics", "latencies"}`` (a job: depends only on its arguments)."""
    env, agent = env_and_agent(spec, streams)
    metrics = run_episode(env, agent, seed)
    return {"seed": seed, "metrics": metrics, "latencies": [round(x, 3) for x in env.world.latencies]}


def play_episodes(spec: EvaluationSpec, seeds: tuple[int, ...], streams: Any = None) -> list[dict[str, Any]]:
    """Several episodes of one spec in one job, in seed order."""
    return [play_episode(spec, s, streams) for s in seeds]
