"""Gymnasium adapter for the harvest world: ``harvestsim/TrayDispatch-v0``."""

from .layout import PICKER_FEATURES, ROBOT_FEATURES, DecodedObservation, ObservationLayout
from .registration import ENV_ID, register_envs
from .tray_dispatch import TrayDispatchEnv

register_envs()

__all__ = [
    "ENV_ID",
    "PICKER_FEATURES",
    "ROBOT_FEATURES",
    "DecodedObservation",
    "ObservationLayout",
    "TrayDispatchEnv",
    "register_envs",
]
