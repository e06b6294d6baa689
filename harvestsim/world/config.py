"""Frozen scenario configs for the harvest world, with literature presets and field-naming validation.

Defaults and their sources (see README "Sources"): picker classes and tray-fill times from the UC Davis
picker–robot studies (Seyyedhasani, Peng & Vougioukas 2020); robot speed 1.0 m/s and 10 s tray exchange /
unload from both those studies and the RASberry discrete-event simulation (LCAS).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from dataclasses import field as dc_field
from typing import Any

from harvestsim.errors import ConfigError
from harvestsim.registry import Registry


def _check_range(owner: str, name: str, value: float, low: float, high: float = math.inf) -> None:
    """Raise ConfigError naming ``owner.name`` unless ``low <= value <= high`` (NaN and bools rejected)."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and not math.isnan(value)
    if not ok or not low <= value <= high:
        raise ConfigError(f"{owner}.{name} = {value!r} is outside the allowed range [{low}, {high}]")


def _check_int(owner: str, name: str, value: object, low: int, high: int) -> None:
    """Raise ConfigError naming ``owner.name`` unless ``value`` is an integer (not a bool, not 2.5) in range."""
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise ConfigError(f"{owner}.{name} = {value!r} must be an integer in [{low}, {high}]")
    _check_range(owner, name, int(value), low, high)


def _check_type(owner: str, name: str, value: object, kind: type | tuple[type, ...], what: str) -> None:
    if not isinstance(value, kind):
        raise ConfigError(f"{owner}.{name} = {value!r} must be {what}")


class _Validated:
    """Mixin: ``replace(**changes)`` that re-validates, and a helpful error for unknown field names."""

    def replace(self, **changes: Any):
        known = {f.name for f in fields(self)}  # type: ignore[arg-type]
        for key in changes:
            if key not in known:
                raise ConfigError(
                    f"{type(self).__name__} has no field {key!r} (fields: {', '.join(sorted(known))})"
                )
        return replace(self, **changes)  # type: ignore[type-var]


@dataclass(frozen=True)
class PickerClass(_Validated):
    """A speed class of human picker: tray-fill time distribution (s) and speeds (m/s)."""

    name: str
    fill_time_mean_s: float
    fill_time_std_s: float
    picking_speed_mps: float
    walking_speed_mps: float

    def __post_init__(self) -> None:
        owner = f"PickerClass[{self.name}]"
        _check_range(owner, "fill_time_mean_s", self.fill_time_mean_s, 10.0, 36_000.0)
        _check_range(owner, "fill_time_std_s", self.fill_time_std_s, 0.0, self.fill_time_mean_s)
        _check_range(owner, "picking_speed_mps", self.picking_speed_mps, 0.0, 2.0)
        _check_range(owner, "walking_speed_mps", self.walking_speed_mps, 0.05, 5.0)


# UC Davis strawberry picker classes (Seyyedhasani et al. 2020).
FAST = PickerClass("fast", 477.1, 42.4, 0.057, 1.47)
MEDIUM = PickerClass("medium", 692.1, 92.5, 0.042, 1.12)
SLOW = PickerClass("slow", 941.0, 144.4, 0.034, 0.77)
PICKER_CLASSES: dict[str, PickerClass] = {c.name: c for c in (FAST, MEDIUM, SLOW)}


@dataclass(frozen=True)
class FieldConfig(_Validated):
    """Fork map: a head lane along x with ``n_rows`` rows branching off at ``row_spacing_m`` intervals."""

    n_rows: int = 2
    row_length_m: float = 137.0
    row_spacing_m: float = 1.5
    head_lane_margin_m: float = 5.0  # head lane extends this far before the first / after the last row
    station_positions_m: tuple[float, ...] = (0.0,)  # x of each collection station on the head lane

    def __post_init__(self) -> None:
        _check_int("FieldConfig", "n_rows", self.n_rows, 1, 1000)
        _check_range("FieldConfig", "row_length_m", self.row_length_m, 1.0, 5000.0)
        _check_range("FieldConfig", "row_spacing_m", self.row_spacing_m, 0.1, 100.0)
        _check_range("FieldConfig", "head_lane_margin_m", self.head_lane_margin_m, 0.0, 1000.0)
        _check_type("FieldConfig", "station_positions_m", self.station_positions_m, tuple | list, "a list of numbers")
        if not self.station_positions_m:
            raise ConfigError("FieldConfig.station_positions_m must list at least one station")
        for x in self.station_positions_m:
            _check_range("FieldConfig", "station_positions_m[]", x, 0.0, self.head_lane_length_m)

    @property
    def head_lane_length_m(self) -> float:
        return 2 * self.head_lane_margin_m + (self.n_rows - 1) * self.row_spacing_m

    def row_x(self, row: int) -> float:
        return self.head_lane_margin_m + row * self.row_spacing_m


@dataclass(frozen=True)
class PickerConfig(_Validated):
    """How pickers behave: class mix, NP interruptions that need no robot, and manual tray carrying."""

    n_pickers: int = 2
    class_mix: tuple[str | PickerClass, ...] = ("fast", "medium", "slow")  # round-robin by picker index
    exchange_time_s: float = 10.0  # tray swap with a robot present
    walk_rate_per_h: float = 4.0  # walks to the next section (no robot needed)
    walk_distance_m: float = 6.0
    break_rate_per_h: float = 1.0
    break_duration_s: float = 90.0
    turn_duration_s: float = 30.0  # turning at the row end to pick the other side
    manual_wait_s: float = 600.0  # carry the tray to a station after this long without a robot; inf = never
    station_time_s: float | None = None  # at the station with a hand-carried tray (None: exchange_time_s)
    start_spread: float = 1.0  # initial tray fill drawn uniformly in [0, start_spread) of a tray
    start_position_spread: float = 1.0  # start drawn uniformly over this share of (half) the row
    start_anywhere: bool = False  # start anywhere along the whole row, either way (a crew already in mid-furrow)
    fill_time_scale: float = 1.0  # multiplies every class's fill time (orchard bags/bins take longer)

    def __post_init__(self) -> None:
        _check_int("PickerConfig", "n_pickers", self.n_pickers, 1, 500)
        _check_type("PickerConfig", "class_mix", self.class_mix, tuple | list, "a list of picker classes")
        _check_type("PickerConfig", "start_anywhere", self.start_anywhere, bool, "true or false")
        for name in self.class_mix:
            if not isinstance(name, PickerClass) and name not in PICKER_CLASSES:
                raise ConfigError(
                    f"PickerConfig.class_mix has unknown class {name!r} (allowed: {', '.join(PICKER_CLASSES)})"
                )
        if not self.class_mix:
            raise ConfigError("PickerConfig.class_mix must name at least one class")
        _check_range("PickerConfig", "exchange_time_s", self.exchange_time_s, 0.0, 600.0)
        _check_range("PickerConfig", "walk_rate_per_h", self.walk_rate_per_h, 0.0, 120.0)
        _check_range("PickerConfig", "walk_distance_m", self.walk_distance_m, 0.0, 200.0)
        _check_range("PickerConfig", "break_rate_per_h", self.break_rate_per_h, 0.0, 60.0)
        _check_range("PickerConfig", "break_duration_s", self.break_duration_s, 0.0, 3600.0)
        _check_range("PickerConfig", "turn_duration_s", self.turn_duration_s, 0.0, 600.0)
        _check_range("PickerConfig", "manual_wait_s", self.manual_wait_s, 0.0, math.inf)
        if self.station_time_s is not None:
            _check_range("PickerConfig", "station_time_s", self.station_time_s, 0.0, 3600.0)
        _check_range("PickerConfig", "start_spread", self.start_spread, 0.0, 1.0)
        _check_range("PickerConfig", "start_position_spread", self.start_position_spread, 0.0, 1.0)
        _check_range("PickerConfig", "fill_time_scale", self.fill_time_scale, 0.05, 20.0)

    @property
    def station_time(self) -> float:
        """Seconds at the collection station with a hand-carried tray (queue, check-in, new tray)."""
        return self.exchange_time_s if self.station_time_s is None else self.station_time_s

    def picker_class(self, index: int) -> PickerClass:
        """The speed class of picker ``index`` (round-robin over ``class_mix``)."""
        entry = self.class_mix[index % len(self.class_mix)]
        return entry if isinstance(entry, PickerClass) else PICKER_CLASSES[entry]

    def mean_fill_times_s(self) -> tuple[float, ...]:
        """Each picker's class mean tray-fill time (scaled): the crew roster, as a farm knows its pickers."""
        return tuple(self.picker_class(i).fill_time_mean_s * self.fill_time_scale for i in range(self.n_pickers))


@dataclass(frozen=True)
class RobotConfig(_Validated):
    """Tray-transport robots: count, speed, capacity (trays) and unloading time at a station."""

    n_robots: int = 1
    speed_mps: float = 1.0
    capacity_trays: int = 1
    unload_time_s: float = 10.0
    max_wait_at_picker_s: float = 120.0  # an early robot waits this long for the tray, then gives up

    def __post_init__(self) -> None:
        _check_int("RobotConfig", "n_robots", self.n_robots, 0, 200)
        _check_range("RobotConfig", "speed_mps", self.speed_mps, 0.05, 10.0)
        _check_int("RobotConfig", "capacity_trays", self.capacity_trays, 1, 100)
        _check_range("RobotConfig", "unload_time_s", self.unload_time_s, 0.0, 600.0)
        _check_range("RobotConfig", "max_wait_at_picker_s", self.max_wait_at_picker_s, 0.0, 3600.0)


@dataclass(frozen=True)
class ScenarioConfig(_Validated):
    """A whole world: field, pickers, robots and the simulation tick."""

    name: str = "custom"
    field: FieldConfig = dc_field(default_factory=FieldConfig)
    pickers: PickerConfig = dc_field(default_factory=PickerConfig)
    robots: RobotConfig = dc_field(default_factory=RobotConfig)
    tick_s: float = 1.0
    fps: float = 10.0  # video rate of activity observations (FL labels per second)

    def __post_init__(self) -> None:
        _check_type("ScenarioConfig", "name", self.name, str, "a string")
        _check_type("ScenarioConfig", "field", self.field, FieldConfig, "a FieldConfig")
        _check_type("ScenarioConfig", "pickers", self.pickers, PickerConfig, "a PickerConfig")
        _check_type("ScenarioConfig", "robots", self.robots, RobotConfig, "a RobotConfig")
        _check_range("ScenarioConfig", "tick_s", self.tick_s, 0.1, 60.0)
        _check_range("ScenarioConfig", "fps", self.fps, 1.0, 120.0)
        frames = self.tick_s * self.fps
        if abs(frames - round(frames)) > 1e-9:
            raise ConfigError(
                f"ScenarioConfig.tick_s * fps = {frames:g} must be a whole number of frames per tick"
            )
        if self.pickers.n_pickers > self.field.n_rows * 2:
            raise ConfigError(
                f"ScenarioConfig: {self.pickers.n_pickers} pickers need at least "
                f"{(self.pickers.n_pickers + 1) // 2} rows (field.n_rows = {self.field.n_rows}); two per row at most"
            )

    @property
    def frames_per_tick(self) -> int:
        return round(self.tick_s * self.fps)

    @classmethod
    def preset(cls, name: str) -> ScenarioConfig:
        """A named preset from :data:`SCENARIOS` (``paper``, ``polytunnel``, ``orchard``, ...)."""
        return SCENARIOS.make(name)

    @classmethod
    def from_file(cls, path: Any, base: str | ScenarioConfig = "polytunnel") -> ScenarioConfig:
        """A ``.toml`` / ``.json`` scenario file on top of ``base`` (``harvestsim.world.scenario_io``)."""
        from .scenario_io import load_scenario_file

        return load_scenario_file(path, base)


SCENARIOS: Registry[ScenarioConfig] = Registry("scenario preset")
"""Scenario presets by name. Add one: a builder ``() -> ScenarioConfig`` here (or ``"module:function"`` in its own
module) plus one ``SCENARIOS.register`` line; the CLI's ``--scenario`` lists it."""


@SCENARIOS.register("paper", help="the seed paper's filmed row pair: 2 pickers, 1 robot")
def _paper() -> ScenarioConfig:
    """The seed paper's data setup: one row pair filmed from its headland, 2 pickers, 1 robot."""
    return ScenarioConfig(
        name="paper",
        field=FieldConfig(n_rows=2, row_length_m=137.0, row_spacing_m=1.5),
        pickers=PickerConfig(n_pickers=2, class_mix=("fast", "medium")),
        robots=RobotConfig(n_robots=1),
    )


@SCENARIOS.register("polytunnel", help="strawberry polytunnel: 12 pickers, 12 rows of 120 m, 4 two-tray robots")
def _polytunnel() -> ScenarioConfig:
    """A strawberry polytunnel block: 12 pickers in 12 table-top rows of 120 m, 4 two-tray robots, 1 station."""
    return ScenarioConfig(
        name="polytunnel",
        field=FieldConfig(n_rows=12, row_length_m=120.0, row_spacing_m=1.6, station_positions_m=(0.0,)),
        pickers=PickerConfig(n_pickers=12),
        robots=RobotConfig(n_robots=4, capacity_trays=2),
    )


@SCENARIOS.register("orchard", help="apple orchard: 8 pickers, wide 200 m rows, slower fills, 3 robots")
def _orchard() -> ScenarioConfig:
    """An apple orchard block: wide rows (3.5 m), longer fills (bags into bins), 8 pickers, 3 robots."""
    return ScenarioConfig(
        name="orchard",
        field=FieldConfig(n_rows=8, row_length_m=200.0, row_spacing_m=3.5, station_positions_m=(0.0, 29.5)),
        pickers=PickerConfig(
            n_pickers=8,
            class_mix=("fast", "medium", "slow"),
            walk_rate_per_h=6.0,
            walk_distance_m=4.0,
            exchange_time_s=20.0,
            fill_time_scale=1.5,
        ),
        robots=RobotConfig(n_robots=3, capacity_trays=2, unload_time_s=20.0),
    )


SCENARIOS.register("ucdavis-field", "harvestsim.world.ucdavis:ucdavis_field",
                   help="UC Davis field study: 25 pickers, 137 m furrows, 5 one-tray robots at 1.0 m/s")
SCENARIOS.register("ucdavis-scheduling", "harvestsim.world.ucdavis:ucdavis_scheduling",
                   help="UC Davis scheduling study: 15 pickers, 100 m furrows, 5 one-tray robots at 1.2 m/s")
