"""Pose animation from an activity timeline: one pose vector per frame for each sub-activity, a gait cycle
driven by the picker's movement along the row, and smooth blends where activities change."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from harvestsim.activity import ACTIVITY_CODES, Activity, ActivitySegment, frames_to_segments, segments_to_frames

from .figure import (
    CANOPY,
    HAND_L,
    HAND_R,
    HEAD,
    HIP_L,
    HIP_R,
    KNEE_L,
    KNEE_R,
    PITCH,
    POSE_SIZE,
    ROLL,
    RUSTLE,
    TRAY,
    TRAY_GROUND,
    TRAY_HANDS,
    TRAY_NONE,
    TRAY_WAIST,
    YAW,
    Appearance,
    Body,
    X,
)
from .scene import RowGeometry

BLEND_S = 0.5  # seconds over which one activity's pose blends into the next
WALK_SPEED = {Activity.WALKING: 1.15, Activity.TRANSPORT: 0.9}  # nominal m/s for the gait when not moving


@dataclass(frozen=True)
class PickerAnimation:
    """Per-frame poses of one picker, ready for the renderer."""

    poses: np.ndarray  # (n_frames, POSE_SIZE) float64
    trays: np.ndarray  # (n_frames,) int8 tray state
    distances: np.ndarray  # (n_frames,) float64 metres along the row
    appearance: Appearance
    body: Body


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3 - 2 * x)


def _phase(u: float, a: float, b: float) -> float:
    return _smooth((u - a) / (b - a))


class _Animator:
    def __init__(self, body: Body, geometry: RowGeometry, side: float, rng: np.random.Generator, fps: float) -> None:
        self.body, self.geo, self.side, self.fps = body, geometry, side, fps
        self.pace = float(rng.uniform(0.8, 1.25))
        self.seed = int(rng.integers(2**31))
        self.stand_pelvis = body.ankle + body.thigh + body.shin - 0.02
        self._segment_params: dict[int, dict] = {}

    def params(self, index: int, seg: ActivitySegment) -> dict:
        """Per-segment random choices (seeded by picker and segment index, so order never matters)."""
        if index in self._segment_params:
            return self._segment_params[index]
        rng = np.random.default_rng([self.seed, index])
        length_s = seg.length / self.fps
        p: dict = {"yaw_offset": float(rng.normal(0, 0.18)), "length_s": length_s}
        if seg.activity is Activity.PICKING:
            durations = rng.uniform(1.0, 2.8, 64) / self.pace  # one berry from the plant to the tray each 1-3 s
            p["cycle_starts"] = np.concatenate(([0.0], np.cumsum(durations)))
            p["targets"] = np.stack(  # along the bed, height, depth into the canopy (body frame)
                [rng.uniform(-0.25, 0.25, 64), rng.uniform(*self.geo.reach_y, 64), rng.uniform(0.0, 0.2, 64)], axis=1
            )
            p["arm"] = rng.random(64) < 0.5
            p["both"] = rng.random(64) < 0.3
            p["bend"] = self.geo.torso_bend * float(rng.uniform(0.75, 1.25))
            p["lean"] = float(rng.uniform(0.12, 0.24))
            # the tray rides on the hip, mostly on the camera's side (body +x faces the camera for side +1)
            p["tray_x"] = self.side * 0.24 * (1.0 if rng.random() < 0.75 else -1.0)
        elif seg.activity in (Activity.UNLOADING, Activity.LOADING):
            p["motion_s"] = min(length_s, float(rng.uniform(3.0, 5.5)) / self.pace)
            p["turn"] = self.side * float(rng.uniform(0.9, 1.6))
            p["crouch"] = float(rng.uniform(0.6, 1.0))
        elif seg.activity is Activity.IDLE:
            p["yaw"] = float(rng.choice([np.pi, np.pi + 0.6 * self.side, self.side * np.pi / 2]))
            p["sway_phase"] = float(rng.uniform(0, 2 * np.pi))
            # hands hanging, clasped in front, behind the back, or holding the full tray at the chest
            p["style"] = int(rng.choice(4, p=[0.25, 0.2, 0.15, 0.4]))
        return p

    # -- pieces -------------------------------------------------------------------------------------
    def _stand_legs(self, pose: np.ndarray, t: float, shift: float = 0.03) -> None:
        w = shift * np.sin(2 * np.pi * t / 5.0)
        pose[HIP_L], pose[KNEE_L] = 0.03 + w, 0.06 + max(0.0, 2 * w)
        pose[HIP_R], pose[KNEE_R] = 0.03 - w, 0.06 + max(0.0, -2 * w)

    def _gait_legs(self, pose: np.ndarray, phi: float, amp: float) -> None:
        for hip, knee, offset in ((HIP_L, KNEE_L, 0.0), (HIP_R, KNEE_R, np.pi)):
            a = 2 * np.pi * phi + offset
            pose[hip] = 0.05 + amp * 0.42 * np.sin(a)
            pose[knee] = 0.08 + amp * (0.15 + 0.75 * max(0.0, np.cos(a)) ** 1.5)

    def _shoulder(self, pitch: float) -> np.ndarray:
        b = self.body
        return np.array(
            [0.0, self.stand_pelvis + (b.torso - 0.05) * np.cos(pitch), (b.torso - 0.05) * np.sin(pitch)]
        )

    def _hang(self, pose: np.ndarray, swing_l: float = 0.0, swing_r: float = 0.0) -> None:
        arm = self.body.upper_arm + self.body.forearm - 0.03
        pose[HAND_L] = (-0.04, -arm * np.cos(swing_l), arm * np.sin(swing_l) + 0.03)
        pose[HAND_R] = (0.04, -arm * np.cos(swing_r), arm * np.sin(swing_r) + 0.03)

    def _chest_hold(self, pose: np.ndarray, low: float = 0.0) -> None:
        pose[HAND_L] = (0.1, -0.32 - low, 0.33 - 0.1 * low)
        pose[HAND_R] = (-0.1, -0.32 - low, 0.33 - 0.1 * low)

    # -- activities ---------------------------------------------------------------------------------
    def pose(self, activity: Activity, p: dict, t: float, tau: float, phi: float, amp: float, direction: float):
        pose = np.zeros(POSE_SIZE)
        walk_yaw = 0.0 if direction > 0 else np.pi
        pose[X] = self.side * self.geo.lane_x
        tray = TRAY_NONE
        if activity is Activity.PICKING:
            tray = self._picking(pose, p, t, tau)
        elif activity in (Activity.WALKING, Activity.TRANSPORT):
            pose[YAW] = walk_yaw + p["yaw_offset"]
            pose[X] = self.side * self.geo.walk_x
            self._gait_legs(pose, phi, amp)
            pose[PITCH] = 0.06 if activity is Activity.WALKING else -0.03
            pose[HEAD] = 0.05
            if activity is Activity.WALKING:
                swing = 0.4 * amp * np.sin(2 * np.pi * phi)
                self._hang(pose, -swing, swing)
            else:
                self._chest_hold(pose, low=0.05 * np.sin(4 * np.pi * phi))
                tray = TRAY_HANDS
        elif activity in (Activity.UNLOADING, Activity.LOADING):
            tray = self._tray_exchange(pose, p, activity, t, tau)
        else:
            tray = self._idle(pose, p, t)
        if amp > 0 and activity not in (Activity.WALKING, Activity.TRANSPORT):
            self._gait_legs(pose, phi, amp)  # shuffling steps while picking or idling
        return pose, tray

    def _picking(self, pose: np.ndarray, p: dict, t: float, tau: float) -> int:
        """One berry per cycle: reach into the plant, twist it off, bring it over the hip tray, drop it; the torso
        leans in with each reach and the hips shift towards the canopy."""
        starts = p["cycle_starts"]
        tau_c = tau % starts[-1]  # a run longer than the drawn cycles repeats them (it must never freeze mid-run)
        i = min(int(np.searchsorted(starts, tau_c, side="right") - 1), len(starts) - 2)
        u = (tau_c - starts[i]) / max(starts[i + 1] - starts[i], 1e-6)
        reach = _phase(u, 0.0, 0.28) * (1 - _phase(u, 0.55, 0.85))  # 0 over the tray, 1 in the plant
        grasp = float(0.28 < u < 0.55)
        pose[YAW] = self.side * np.pi / 2 + p["yaw_offset"] + 0.12 * (1 - reach) * np.sign(p["tray_x"]) * self.side
        pose[PITCH] = p["bend"] + p["lean"] * reach + 0.02 * np.sin(2 * np.pi * t / 4.3)
        pose[ROLL] = 0.03 * np.sin(2 * np.pi * t / 6.1)
        pose[HEAD] = 0.2 + 0.2 * reach
        pose[X] = self.side * (self.geo.lane_x + 0.06 * reach)
        self._stand_legs(pose, t, 0.02)
        tray = np.array([p["tray_x"], self.stand_pelvis - 0.1, 0.08])
        pose[TRAY] = tray
        drop = tray + np.array([0.0, 0.14, 0.04])
        target = p["targets"][i] + np.array([0.0, 0.0, self.geo.canopy_x - self.geo.lane_x])
        twist = 0.03 * grasp * np.array([np.sin(2 * np.pi * 3.1 * tau), np.cos(2 * np.pi * 2.3 * tau), 0.0])
        dip = np.array([0.0, -0.05 * np.sin(np.pi * _phase(u, 0.85, 1.0)), 0.0])
        hand = drop + reach * (target - drop) + np.array([0.0, 0.1 * np.sin(np.pi * reach), 0.0]) + twist + dip
        if p["both"][i]:  # the other hand parts the leaves
            other = drop + 0.85 * reach * (target + np.array([0.08, 0.1, -0.04]) - drop)
        else:  # ... or steadies itself on the bed's edge
            other = np.array([0.15 if p["arm"][i] else -0.15, self.geo.reach_y[0] + 0.05, target[2] - 0.12])
        shoulder = self._shoulder(pose[PITCH])
        width = np.array([self.body.shoulder_w, 0.0, 0.0])
        left_active = bool(p["arm"][i])
        pose[HAND_L] = (hand if left_active else other) - (shoulder - width)
        pose[HAND_R] = (other if left_active else hand) - (shoulder + width)
        pose[RUSTLE] = _phase(reach, 0.55, 0.95) * (0.7 + 0.3 * grasp)
        pose[CANOPY] = target
        return TRAY_WAIST

    def _tray_exchange(self, pose: np.ndarray, p: dict, activity: Activity, t: float, tau: float) -> int:
        u = tau / p["motion_s"]
        unloading = activity is Activity.UNLOADING
        yaw0 = np.pi + p["yaw_offset"]
        if unloading:
            turn, bend = _phase(u, 0.12, 0.35), _phase(u, 0.35, 0.6) * (1 - _phase(u, 0.68, 0.92))
            holding = u < 0.62
        else:
            turn, bend = 1 - _phase(u, 0.62, 0.85), _phase(u, 0.0, 0.3) * (1 - _phase(u, 0.38, 0.62))
            holding = u >= 0.32
        pose[YAW] = yaw0 + p["turn"] * turn
        crouch = p["crouch"] * bend
        pose[PITCH] = 0.05 + 0.9 * bend
        pose[HIP_L] = pose[HIP_R] = 0.9 * crouch
        pose[KNEE_L] = pose[KNEE_R] = 0.06 + 1.5 * crouch
        pose[HEAD] = 0.1 + 0.3 * bend
        if u >= 1.0:  # motion done: stand with a slight sway until the segment ends
            pose[ROLL] = 0.02 * np.sin(2 * np.pi * t / 3.7)
        if holding:
            self._chest_hold(pose, low=0.45 * bend)
        else:
            self._hang(pose, 0.3 * bend, 0.3 * bend)
            pose[HAND_L][1] += 0.2 * bend
            pose[HAND_R][1] += 0.2 * bend
        pose[TRAY] = (0.0, 0.0, 0.5)
        if holding:
            return TRAY_HANDS
        return TRAY_GROUND if bend > 0.05 or u < 0.5 else TRAY_NONE

    def _idle(self, pose: np.ndarray, p: dict, t: float) -> int:
        pose[YAW] = p["yaw"] + p["yaw_offset"] + 0.15 * np.sin(2 * np.pi * t / 7.0)
        pose[X] = self.side * self.geo.lane_x * 0.8
        pose[ROLL] = 0.025 * np.sin(2 * np.pi * t / 3.5 + p["sway_phase"])
        pose[PITCH] = 0.03 + 0.015 * np.sin(2 * np.pi * t / 4.5)
        pose[HEAD] = 0.1 * np.sin(2 * np.pi * t / 9.0)
        self._stand_legs(pose, t)
        style = p["style"]
        if style == 0:
            self._hang(pose, 0.05, 0.05)
        elif style == 1:
            pose[HAND_L] = (0.18, -0.3, 0.22)
            pose[HAND_R] = (-0.18, -0.28, 0.22)
        elif style == 2:
            pose[HAND_L] = (-0.16, -0.38, -0.05)
            pose[HAND_R] = (0.16, -0.38, -0.05)
        else:
            self._chest_hold(pose)
            return TRAY_HANDS
        return TRAY_NONE


def _blend(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    out = a + w * (b - a)
    dyaw = (b[YAW] - a[YAW] + np.pi) % (2 * np.pi) - np.pi
    out[YAW] = a[YAW] + w * dyaw
    return out


def animate_picker(
    segments: Sequence[ActivitySegment],
    distances: np.ndarray,
    fps: float,
    geometry: RowGeometry,
    side: float,
    rng: np.random.Generator,
    motion_distances: np.ndarray | None = None,
) -> PickerAnimation:
    """Poses for every frame of one picker's timeline (uncovered frames are animated as idle).

    ``distances`` place the figure; ``motion_distances`` (default: the same) drive the gait, so a picker
    clamped to the far end of the visible range still steps and walks as the world model says.
    """
    n = len(distances)
    appearance = Appearance.sample(rng)
    body = Body.of(appearance)
    anim = _Animator(body, geometry, side, rng, fps)
    codes = segments_to_frames(segments, n)
    filled = _fill_uncovered(codes)
    seg_of = np.empty(n, dtype=np.int64)
    for k, seg in enumerate(filled):
        seg_of[seg.start : seg.end] = k
    moving = np.asarray(distances if motion_distances is None else motion_distances, dtype=np.float64)
    velocity = np.gradient(moving) * fps if n > 1 else np.zeros(n)
    velocity = np.convolve(velocity, np.ones(3) / 3, mode="same")
    step = 0.36 * appearance.height_m
    poses = np.zeros((n, POSE_SIZE))
    trays = np.zeros(n, dtype=np.int8)
    phi = 0.0
    direction = -1.0
    for f in range(n):
        seg = filled[seg_of[f]]
        speed = abs(float(velocity[f]))
        if speed > 0.05:
            direction = float(np.sign(velocity[f]))
        nominal = WALK_SPEED.get(seg.activity, 0.0)
        gait_speed = max(speed, nominal)
        phi += gait_speed / (2 * step) / fps
        amp = min(1.0, gait_speed / 1.1) if gait_speed > 0.08 else 0.0
        if nominal:
            amp = max(amp, 0.7)
        t = f / fps
        tau = (f - seg.start) / fps
        pose, tray = anim.pose(seg.activity, anim.params(seg_of[f], seg), t, tau, phi, amp, direction)
        if seg_of[f] > 0 and tau < BLEND_S:
            prev = filled[seg_of[f] - 1]
            if prev.end == seg.start:
                before, _ = anim.pose(prev.activity, anim.params(seg_of[f] - 1, prev), t, (f - prev.start) / fps,
                                      phi, amp, direction)
                pose = _blend(before, pose, _smooth(tau / BLEND_S))
        poses[f], trays[f] = pose, tray
    return PickerAnimation(poses, trays, np.asarray(distances, dtype=np.float64), appearance, body)


def _fill_uncovered(codes: np.ndarray) -> list[ActivitySegment]:
    """The timeline with gaps filled by idle segments, so every frame has something to animate."""
    return frames_to_segments(np.where(codes < 0, ACTIVITY_CODES[Activity.IDLE], codes))
