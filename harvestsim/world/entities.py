"""Pickers and robots: their states, the paper-class mapping, and the mutable per-entity records."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from harvestsim.activity import ACTIVITY_CODES, Activity

from .config import PickerClass
from .field import Position


class PickerState(IntEnum):
    """What a picker is doing. Only PICKING is the paper's class P; TRAY_FULL starts the latency clock."""

    PICKING = 0
    TRAY_FULL = 1  # waiting for a robot with a full tray
    EXCHANGE = 2  # a robot is at the picker: full tray out, empty tray in
    WALKING = 3  # to the next section of the row (no robot needed)
    TURNING = 4  # at the row end, to pick the other side on the way back
    BREAK = 5  # short break (no robot needed)
    MANUAL_TRANSPORT = 6  # carrying the full tray to a station herself
    MANUAL_RETURN = 7  # walking back from the station with an empty tray


class RobotState(IntEnum):
    IDLE = 0
    TO_PICKER = 1  # driving to (or, when early, waiting beside) the assigned picker
    EXCHANGE = 2
    TO_STATION = 3
    UNLOADING = 4


# Ground-truth sub-activity a camera would see in each picker state (EXCHANGE is split in halves).
STATE_ACTIVITY: dict[PickerState, Activity] = {
    PickerState.PICKING: Activity.PICKING,
    PickerState.TRAY_FULL: Activity.IDLE,
    PickerState.EXCHANGE: Activity.UNLOADING,
    PickerState.WALKING: Activity.WALKING,
    PickerState.TURNING: Activity.WALKING,
    PickerState.BREAK: Activity.IDLE,
    PickerState.MANUAL_TRANSPORT: Activity.TRANSPORT,
    PickerState.MANUAL_RETURN: Activity.WALKING,
}
STATE_ACTIVITY_CODE: tuple[int, ...] = tuple(ACTIVITY_CODES[STATE_ACTIVITY[s]] for s in PickerState)
LOADING_CODE = ACTIVITY_CODES[Activity.LOADING]


@dataclass(slots=True)
class Picker:
    """One human picker working one row; all times in simulated seconds."""

    index: int
    klass: PickerClass
    row: int
    position: Position
    direction: int  # +1 picking away from the head lane, -1 picking back towards it
    state: PickerState = PickerState.PICKING
    timer_s: float = 0.0  # time left in a timed state (EXCHANGE, WALKING, TURNING, BREAK)
    state_duration_s: float = 0.0  # full length of the current timed state
    tray_fill_s: float = 0.0  # picking seconds put into the current tray
    tray_capacity_s: float = 600.0  # picking seconds this tray takes to fill
    next_walk_in_s: float = 0.0  # picking seconds until the next walk to a new section
    next_break_in_s: float = 0.0
    full_since_s: float = -1.0  # when the current tray became full (-1: not full)
    unserved_s: float = 0.0  # seconds full with no robot assigned (drives manual carrying)
    assigned_robot: int = -1
    last_collection_s: float = 0.0  # when the last tray was taken away (by a robot or at a station)
    return_position: Position | None = None  # where to resume picking after a manual trip
    picking_s: float = 0.0  # total seconds spent picking (efficiency)
    trays_filled: int = 0

    @property
    def activity_code(self) -> int:
        if self.state is PickerState.EXCHANGE and self.timer_s <= self.state_duration_s / 2:
            return LOADING_CODE
        return STATE_ACTIVITY_CODE[self.state]


@dataclass(slots=True)
class Robot:
    """One tray-transport robot."""

    index: int
    position: Position
    state: RobotState = RobotState.IDLE
    target_picker: int = -1
    load: int = 0  # full trays on board
    timer_s: float = 0.0
    waited_s: float = 0.0  # time spent beside a picker whose tray is not full yet
    distance_m: float = 0.0
    busy_s: float = 0.0  # time not IDLE (utilisation)
    dispatched_at_s: float = 0.0
    collections: int = 0
