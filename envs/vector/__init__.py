"""The native vector env: ``TrayDispatchVectorEnv`` (N worlds as arrays, one numba kernel), made by
``gym.make_vec("harvestsim/TrayDispatch-v0", num_envs=N, vectorization_mode="vector_entry_point", ...)``."""

from .env import TrayDispatchVectorEnv
from .sources import VECTOR_SOURCES

__all__ = ["VECTOR_SOURCES", "TrayDispatchVectorEnv"]
