"""Idempotent Gymnasium registration (entry-point plugins are gone since Gymnasium 1.0)."""

from __future__ import annotations

ENV_ID = "harvestsim/TrayDispatch-v0"


def register_envs() -> None:
    """Register ``harvestsim/TrayDispatch-v0`` once; safe to call any number of times."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="envs.tray_dispatch:TrayDispatchEnv")
