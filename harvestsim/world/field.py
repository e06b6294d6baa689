"""Topological fork map: a head lane (y = 0) with rows branching off at fixed x; route distances on it.

A position is ``(x, y)``: on the head lane when ``y == 0``, otherwise inside the row whose entrance is at
``x``. Every route between two rows goes down one row, along the head lane and up the other, as in the
RASberry DES topological maps.
"""

from __future__ import annotations

from typing import NamedTuple

from .config import FieldConfig

_EPS = 1e-9


class Position(NamedTuple):
    """A point of the fork map: ``x`` along the head lane, ``y`` metres into the row at ``x`` (0 = head lane).

    A NamedTuple rather than a dataclass: positions are made every tick for every moving entity.
    """

    x: float
    y: float = 0.0


class FieldMap:
    """Route geometry of one field: row entrances, stations, distances and movement along routes."""

    def __init__(self, config: FieldConfig) -> None:
        self.config = config
        self.row_x = tuple(config.row_x(r) for r in range(config.n_rows))
        self.stations = tuple(Position(x, 0.0) for x in config.station_positions_m)
        self.row_length = config.row_length_m
        # Longest possible route (used to normalise distances in observations).
        self.max_route_m = 2 * config.row_length_m + config.head_lane_length_m

    def row_position(self, row: int, along_m: float) -> Position:
        return Position(self.row_x[row], min(max(along_m, 0.0), self.row_length))

    @staticmethod
    def distance(a: Position, b: Position) -> float:
        """Route distance: straight within one row, else out of one row, along the head lane, into the other."""
        if abs(a.x - b.x) < _EPS:
            return abs(a.y - b.y)
        return a.y + abs(a.x - b.x) + b.y

    def nearest_station(self, p: Position) -> Position:
        return min(self.stations, key=lambda s: self.distance(p, s))

    @staticmethod
    def advance(p: Position, target: Position, step_m: float) -> tuple[Position, float]:
        """Move up to ``step_m`` along the route from ``p`` to ``target``; returns the new position and metres moved."""
        x, y = p.x, p.y
        left = step_m
        if abs(x - target.x) < _EPS:
            d = target.y - y
            move = min(abs(d), left)
            return Position(target.x, y + (move if d > 0 else -move)), move
        moved = 0.0
        if y > 0.0:  # leave the current row towards the head lane
            move = min(y, left)
            y -= move
            left -= move
            moved += move
            if y > _EPS:
                return Position(x, y), moved
            y = 0.0
        dx = target.x - x
        move = min(abs(dx), left)
        x += move if dx > 0 else -move
        left -= move
        moved += move
        if abs(x - target.x) > _EPS:
            return Position(x, 0.0), moved
        move = min(target.y, left)
        return Position(target.x, move), moved + move
