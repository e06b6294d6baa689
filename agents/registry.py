"""Agents by name, as the CLI and benchmarks spell them (``bfl``, ``bfl:lexicographical``, ``predictive``, ...).

:data:`AGENTS` maps each name to a :class:`~agents.base.Dispatcher` subclass (or ``"module:Class"``, imported
when first used) plus the fixed settings it is built with; ``Dispatcher.create`` builds it. Learned policies are
``ALGO:PATH`` names (``ppo:runs/x/model.zip``): SB3 is imported only when one is loaded.

Add an agent: a ``Dispatcher`` subclass in its own module plus one ``AGENTS.register`` line below.
"""

from __future__ import annotations

from typing import Any

from harvestsim.errors import UserInputError
from harvestsim.registry import Registry

from .base import Dispatcher
from .learned.algorithms import ALGORITHMS
from .oracle import OracleDispatcher
from .predictive import PredictiveDispatcher
from .rules import ROBOT_CHOICES, BFLDispatcher, NoRobots, RandomDispatcher

AGENTS: Registry[Dispatcher] = Registry("agent", error=UserInputError)
AGENTS.register("bfl", BFLDispatcher, options={"robot_choice": "nearest"},
                help="the paper's BFL rule: call a robot when BFL says NP, nearest free robot")
for _choice in ROBOT_CHOICES:
    AGENTS.register(f"bfl:{_choice}", BFLDispatcher, options={"robot_choice": _choice},
                    help=f"BFL rule with RASberry's {_choice.replace('_', ' ')} robot choice")
AGENTS.register("call", "agents.call_button:CallButtonDispatcher", options={"robot_choice": "nearest"},
                help="call button pressed on a full tray, served FCFS, nearest free robot (reactive baseline)")
for _choice in ROBOT_CHOICES:
    AGENTS.register(f"call:{_choice}", "agents.call_button:CallButtonDispatcher", options={"robot_choice": _choice},
                    help=f"call button, FCFS, with RASberry's {_choice.replace('_', ' ')} robot choice")
AGENTS.register("predictive", PredictiveDispatcher, help="dispatch before the tray fills, from learned fill times")
AGENTS.register("predictive:roster", PredictiveDispatcher, options={"prior": "roster", "margin_s": 105.0,
                                                                   "prior_weight": 10.0},
                help="predictive with each picker's class mean from the crew roster as prior, calling earlier")
AGENTS.register("oracle", OracleDispatcher, help="privileged: knows the true tray fill, a lower bound")
AGENTS.register("random", RandomDispatcher, help="a random valid order per robot, a floor")
AGENTS.register("no-robots", NoRobots, help="manual baseline: pickers carry every tray")
for _algo in ALGORITHMS:
    AGENTS.register(_algo, "agents.learned.policy:LearnedDispatcher", options={"algo": _algo}, arg="PATH",
                    help=f"{_algo} policy from `harvestsim train`, PATH = model.zip or its run folder")


def available_agents() -> tuple[str, ...]:
    """Agent names that need no argument (every rule-based agent)."""
    return tuple(name for name in AGENTS.names() if AGENTS.get(name).arg is None)


def agent_prefixes() -> tuple[str, ...]:
    """Prefixes of ``PREFIX:ARG`` agents (learned policies: ``ppo``, ``a2c``, ``maskable-ppo``, ``dqn``)."""
    return tuple(name for name in AGENTS.names() if AGENTS.get(name).arg is not None)


def agent_class(name: str) -> type[Dispatcher]:
    """The class behind an agent name (to read ``picker_overrides`` before building the env)."""
    return AGENTS.get(name).load()  # type: ignore[return-value]


def check_agent_name(name: str) -> None:
    """Raise UserInputError unless ``name`` builds (unknown name, missing or wrong model file...)."""
    entry, arg = AGENTS.resolve(name)
    entry.load().check_arg(arg, **entry.options)  # type: ignore[attr-defined]


def make_agent(name: str, env: Any, seed: int = 0) -> Dispatcher:
    """Build the named agent for ``env``."""
    entry, arg = AGENTS.resolve(name)
    cls: type[Dispatcher] = entry.load()  # type: ignore[assignment]
    return cls.create(env, seed=seed, arg=arg, **entry.options)
