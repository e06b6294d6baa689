"""Agents by name, as the CLI and benchmarks spell them (``bfl``, ``bfl:lexicographical``, ``predictive``...)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from harvestsim.errors import UserInputError

from .base import Dispatcher
from .oracle import OracleDispatcher
from .predictive import PredictiveDispatcher
from .rules import ROBOT_CHOICES, BFLDispatcher, NoRobots, RandomDispatcher

AgentFactory = Callable[[Any, int], Dispatcher]

_AGENTS: dict[str, AgentFactory] = {
    "bfl": lambda env, seed: BFLDispatcher(env, "nearest"),
    **{f"bfl:{c}": (lambda env, seed, c=c: BFLDispatcher(env, c)) for c in ROBOT_CHOICES},
    "predictive": lambda env, seed: PredictiveDispatcher(env),
    "oracle": lambda env, seed: OracleDispatcher(env),
    "random": lambda env, seed: RandomDispatcher(env, seed=seed),
    "no-robots": lambda env, seed: NoRobots(env),
}
_AGENT_CLASSES: dict[str, type[Dispatcher]] = {
    "bfl": BFLDispatcher,
    "predictive": PredictiveDispatcher,
    "oracle": OracleDispatcher,
    "random": RandomDispatcher,
    "no-robots": NoRobots,
}


def register_agent(name: str, factory: AgentFactory, cls: type[Dispatcher] | None = None) -> None:
    """Make an agent available by name (learned policies register a ``prefix:PATH`` loader this way)."""
    _AGENTS[name] = factory
    if cls is not None:
        _AGENT_CLASSES[name] = cls


def available_agents() -> tuple[str, ...]:
    return tuple(_AGENTS)


def agent_class(name: str) -> type[Dispatcher]:
    """The class behind an agent name (to read ``picker_overrides`` before building the env)."""
    check_agent_name(name)
    return _AGENT_CLASSES.get(name.split(":", 1)[0], Dispatcher)


def check_agent_name(name: str) -> None:
    if name not in _AGENTS:
        raise UserInputError(f"unknown agent {name!r} (allowed: {', '.join(_AGENTS)})")


def make_agent(name: str, env: Any, seed: int = 0) -> Dispatcher:
    """Build the named agent for ``env``."""
    check_agent_name(name)
    return _AGENTS[name](env, seed)
