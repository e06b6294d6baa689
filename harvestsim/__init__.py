"""harvestsim: a testbed for scheduling tray-transport robots around human fruit pickers.

Gymnasium registration rule: ``harvestsim/TrayDispatch-v0`` is registered with Gymnasium as soon as both
``harvestsim`` and ``gymnasium`` are imported, in either order, so ``import gymnasium as gym, harvestsim`` and
``import harvestsim, gymnasium`` both allow ``gym.make(ENV_ID)``. Importing ``harvestsim`` never imports
Gymnasium itself (nor ``perception``, ``envs`` or ``agents``): when Gymnasium is not loaded yet, a one-shot import
hook registers the env right after Gymnasium's own import. The entry point is the string
``"envs.tray_dispatch:TrayDispatchEnv"``, so the env modules load only when ``gym.make`` is called. So
``harvestsim.world``, ``harvestsim.video`` and ``harvestsim.dataset`` stay free of Gymnasium and the upper layers.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from types import ModuleType

__version__ = "0.1.0"

ENV_ID = "harvestsim/TrayDispatch-v0"
ENV_ENTRY_POINT = "envs.tray_dispatch:TrayDispatchEnv"
VECTOR_ENTRY_POINT = "envs.vector:TrayDispatchVectorEnv"  # gym.make_vec(..., vectorization_mode="vector_entry_point")


def register_env() -> None:
    """Register ``ENV_ID`` with Gymnasium once (idempotent); this call imports Gymnasium."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENV_ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT)


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds nothing itself; when ``gymnasium`` is first imported it lets the usual finders load it, then registers."""

    def find_spec(self, fullname: str, path: object = None, target: ModuleType | None = None):
        if fullname != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)  # one shot; also keeps the lookup below from finding this hook again
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_register(module: ModuleType) -> None:
            exec_module(module)
            register_env()

        loader.exec_module = exec_then_register
        return spec


def _register_when_gymnasium_is_imported() -> None:
    if "gymnasium" in sys.modules:
        if sys.modules["gymnasium"] is not None:
            register_env()
    elif importlib.util.find_spec("gymnasium") is not None and not any(
        isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path
    ):
        sys.meta_path.insert(0, _RegisterAfterGymnasium())


_register_when_gymnasium_is_imported()
