"""Ground truth a privileged teacher may read from a ``TrayDispatchVectorEnv`` (never part of the observation).

``agents.oracle.OracleDispatcher`` reads ``env.world`` of the single env; these are the same quantities for all N
worlds at once, so a policy can be trained to imitate that teacher from perceived observations alone.
"""

from __future__ import annotations

import numpy as np

from .state import CAP, FILL, STATE, VectorState
from .world_kernel import MANUAL_TRANSPORT, PICKING, TRAY_FULL


def true_remaining_fill_s(state: VectorState) -> np.ndarray:
    """(num_envs, n_pickers) picking seconds left in each tray: 0 for a full tray (waiting or carried by hand)."""
    picker_state = state.pi[:, :, STATE]
    full = (picker_state == TRAY_FULL) | (picker_state == MANUAL_TRANSPORT)
    return np.where(full, 0.0, state.pf[:, :, CAP] - state.pf[:, :, FILL])


def picking_or_waiting(state: VectorState) -> np.ndarray:
    """(num_envs, n_pickers) bool: the picker is picking or waiting with a full tray (the oracle's 'picking')."""
    picker_state = state.pi[:, :, STATE]
    return (picker_state == PICKING) | (picker_state == TRAY_FULL)
