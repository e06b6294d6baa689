"""Gymnasium adapter for the harvest world: ``harvestsim/TrayDispatch-v0``, plus the video-replay sources."""

from harvestsim.observations import register_source

from .layout import PICKER_FEATURES, ROBOT_FEATURES, DecodedObservation, ObservationLayout
from .registration import ENV_ID, register_envs
from .replay import LiveSource, ReplaySource, ReplayStreams
from .tray_dispatch import TrayDispatchEnv

register_envs()
register_source("replay", ReplaySource)
register_source("live", LiveSource)

__all__ = [
    "ENV_ID",
    "PICKER_FEATURES",
    "ROBOT_FEATURES",
    "DecodedObservation",
    "LiveSource",
    "ObservationLayout",
    "ReplaySource",
    "ReplayStreams",
    "TrayDispatchEnv",
    "register_envs",
]
