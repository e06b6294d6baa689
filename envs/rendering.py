"""Top-down field view (RGB array via OpenCV) and a compact text view of the dispatch world."""

from __future__ import annotations

import cv2
import numpy as np

from harvestsim.world import PickerState, RobotState, World

from .perceived import PerceivedPickers

# BGR-free: we draw in RGB order directly.
PICKER_COLOURS = {
    PickerState.PICKING: (40, 170, 60),
    PickerState.TRAY_FULL: (220, 40, 40),
    PickerState.EXCHANGE: (240, 160, 20),
    PickerState.WALKING: (90, 140, 230),
    PickerState.TURNING: (90, 140, 230),
    PickerState.BREAK: (150, 150, 150),
    PickerState.MANUAL_TRANSPORT: (170, 60, 200),
    PickerState.MANUAL_RETURN: (170, 120, 200),
}
BFL_COLOURS = {1: (40, 170, 60), 0: (220, 40, 40), -1: (120, 120, 120)}
ROBOT_COLOUR = (30, 30, 30)


def render_rgb(world: World, perceived: PerceivedPickers, width: int = 640, height: int = 480) -> np.ndarray:
    """Rows, stations, pickers coloured by true state with a ring for the perceived BFL, robots and targets."""
    img = np.full((height, width, 3), 245, dtype=np.uint8)
    cfg = world.scenario.field
    margin, header = 30, 40
    sx = (width - 2 * margin) / max(cfg.head_lane_length_m, 1e-6)
    sy = (height - header - margin) / max(cfg.row_length_m, 1e-6)

    def px(x: float, y: float) -> tuple[int, int]:
        return round(margin + x * sx), round(header + y * sy)

    cv2.line(img, px(0, 0), px(cfg.head_lane_length_m, 0), (160, 130, 90), 3)
    for x in world.field.row_x:
        cv2.line(img, px(x, 0), px(x, cfg.row_length_m), (140, 200, 140), 2)
    for s in world.field.stations:
        cx, cy = px(s.x, 0)
        cv2.rectangle(img, (cx - 8, cy - 14), (cx + 8, cy - 2), (120, 80, 40), -1)
    for p in world.pickers:
        c = px(p.position.x, p.position.y)
        cv2.circle(img, c, 9, BFL_COLOURS[int(perceived.bfl[p.index])], 2, cv2.LINE_AA)
        cv2.circle(img, c, 6, PICKER_COLOURS[p.state], -1, cv2.LINE_AA)
    for r in world.robots:
        c = px(r.position.x, r.position.y)
        if r.state is RobotState.TO_PICKER and r.target_picker >= 0:
            t = world.pickers[r.target_picker].position
            cv2.line(img, c, px(t.x, t.y), (60, 60, 200), 1, cv2.LINE_AA)
        cv2.rectangle(img, (c[0] - 5, c[1] - 5), (c[0] + 5, c[1] + 5), ROBOT_COLOUR, -1)
    waiting = sum(p.state is PickerState.TRAY_FULL for p in world.pickers)
    text = f"t={world.time_s:7.0f}s  waiting={waiting}  trays={sum(p.trays_filled for p in world.pickers)}"
    cv2.putText(img, text, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
    return img


def render_ansi(world: World, perceived: PerceivedPickers) -> str:
    """One line per picker and robot: position, true state, perceived BFL, assignment."""
    lines = [f"t={world.time_s:.0f}s"]
    bfl_text = {1: "P ", 0: "NP", -1: "--"}
    for p in world.pickers:
        robot = f"R{p.assigned_robot}" if p.assigned_robot >= 0 else "--"
        lines.append(
            f"P{p.index:02d} row {p.row:2d} y={p.position.y:6.1f}m {p.state.name:<16} "
            f"bfl={bfl_text[int(perceived.bfl[p.index])]} tray={p.tray_fill_s / p.tray_capacity_s:4.0%} {robot}"
        )
    for r in world.robots:
        target = f"->P{r.target_picker:02d}" if r.target_picker >= 0 else ""
        lines.append(
            f"R{r.index} x={r.position.x:5.1f} y={r.position.y:6.1f}m {r.state.name:<10} load={r.load} {target}"
        )
    return "\n".join(lines)
