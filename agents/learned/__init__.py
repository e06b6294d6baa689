"""Learned dispatch policies (stable-baselines3 / sb3-contrib): train, save, and load as agents ``ALGO:PATH``.

Importing this package is cheap (no torch): it only registers the ``ppo:``, ``a2c:``, ``maskable-ppo:`` and
``dqn:`` agent-name prefixes; SB3 is imported when a model is actually loaded or trained.
"""

from __future__ import annotations

from typing import Any

from agents.registry import register_agent_prefix

from .algorithms import ALGORITHMS, check_model_path

__all__ = ["ALGORITHMS", "check_model_path"]


def _factory(algo: str):
    def build(env: Any, seed: int, path: str):
        from .policy import LearnedDispatcher

        return LearnedDispatcher.load(env, algo, path)

    return build


def _register() -> None:
    from .policy import LearnedDispatcher

    for algo in ALGORITHMS:
        register_agent_prefix(algo, _factory(algo), lambda path, a=algo: check_model_path(a, path), LearnedDispatcher)


_register()
