"""Agents by name, as the CLI and benchmarks spell them (``bfl``, ``bfl:lexicographical``, ``predictive``...).

Names ``PREFIX:ARG`` whose prefix was registered with :func:`register_agent_prefix` (e.g. ``ppo:runs/x/model.zip``
from ``agents.learned``, imported lazily on first use) resolve through that prefix's loader.
"""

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


# prefix → (factory(env, seed, arg), check(arg) raising UserInputError, class); see register_agent_prefix
_PREFIXES: dict[str, tuple[Callable[[Any, int, str], Dispatcher], Callable[[str], None], type[Dispatcher]]] = {}
_PLUGINS = ("agents.learned",)  # modules that register prefixes; imported on first use (they may be heavy)
_plugins_loaded = False


def register_agent_prefix(
    prefix: str,
    factory: Callable[[Any, int, str], Dispatcher],
    check: Callable[[str], None],
    cls: type[Dispatcher] = Dispatcher,
) -> None:
    """Make ``PREFIX:ARG`` names resolve: ``check(arg)`` validates (UserInputError), ``factory`` builds."""
    _PREFIXES[prefix] = (factory, check, cls)


def _prefixed(name: str) -> tuple[str, str] | None:
    """``(prefix, arg)`` when ``name`` is not a plain agent name but a registered ``PREFIX:ARG``."""
    global _plugins_loaded
    if name in _AGENTS or ":" not in name:
        return None
    if not _plugins_loaded:
        import importlib

        _plugins_loaded = True
        for module in _PLUGINS:
            importlib.import_module(module)
    prefix, _, arg = name.partition(":")
    return (prefix, arg) if prefix in _PREFIXES else None


def agent_prefixes() -> tuple[str, ...]:
    """Registered ``PREFIX:ARG`` prefixes (learned policies: ``ppo``, ``a2c``, ``maskable-ppo``, ``dqn``)."""
    _prefixed("_:_")
    return tuple(_PREFIXES)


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
    prefixed = _prefixed(name)
    if prefixed:
        return _PREFIXES[prefixed[0]][2]
    return _AGENT_CLASSES.get(name.split(":", 1)[0], Dispatcher)


def check_agent_name(name: str) -> None:
    prefixed = _prefixed(name)
    if prefixed:
        _PREFIXES[prefixed[0]][1](prefixed[1])
    elif name not in _AGENTS:
        allowed = [*_AGENTS, *(f"{p}:PATH" for p in agent_prefixes())]
        raise UserInputError(f"unknown agent {name!r} (allowed: {', '.join(allowed)})")


def make_agent(name: str, env: Any, seed: int = 0) -> Dispatcher:
    """Build the named agent for ``env``."""
    check_agent_name(name)
    prefixed = _prefixed(name)
    if prefixed:
        return _PREFIXES[prefixed[0]][0](env, seed, prefixed[1])
    return _AGENTS[name](env, seed)
