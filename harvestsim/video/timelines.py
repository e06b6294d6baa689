"""Seeded activity timelines for the paper-layout clips, and picker distances along the row synthesised from
a timeline (used when no world model supplies them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from harvestsim.activity import Activity, ActivitySegment

from .config import RenderConfig

DATASET_KINDS = ("picking", "unloading", "mixed")
NOT_PICKING = (Activity.IDLE, Activity.UNLOADING, Activity.LOADING, Activity.TRANSPORT, Activity.WALKING)
# A picker's not-picking routine in the order it happens; unloading clips show a window of it.
NP_CYCLE = (Activity.TRANSPORT, Activity.UNLOADING, Activity.IDLE, Activity.LOADING, Activity.WALKING)


def _split(n: int, rng: np.random.Generator, low: int, high: int) -> list[int]:
    """Split ``n`` frames into runs of roughly ``low..high`` frames."""
    lengths: list[int] = []
    left = n
    while left > 0:
        length = int(rng.integers(low, high + 1))
        if left - length < low:
            length = left
        lengths.append(length)
        left -= length
    return lengths


def _segments(activities: Sequence[Activity], lengths: Sequence[int]) -> list[ActivitySegment]:
    out, start = [], 0
    for activity, length in zip(activities, lengths, strict=True):
        out.append(ActivitySegment(start, start + length, activity))
        start += length
    return out


MIXED_MIN_RUN = 15  # frames (1.5 s at the paper's 10 fps) an activity in a mixed clip lasts at least; a tray
# exchange alone takes 3-5 s
# what a picker does right after picking stops (tray full: carry it off or wait for a robot; or step to the next
# plant) and right before it starts (a fresh tray was just loaded, or she arrived at the plant)
AFTER_PICKING = (Activity.TRANSPORT, Activity.IDLE, Activity.WALKING)
BEFORE_PICKING = (Activity.LOADING, Activity.WALKING)


def _mixed_timeline(n_frames: int, rng: np.random.Generator) -> list[ActivitySegment]:
    """Picking and not picking in one clip, as a picker's day has them: one or two switches, each activity lasting
    seconds (at least ``MIXED_MIN_RUN`` frames where the clip allows), and the not-picking run what naturally follows
    or precedes picking (``AFTER_PICKING`` / ``BEFORE_PICKING``)."""
    if n_frames < 2:
        raise ValueError(f"a mixed clip needs at least 2 frames, got {n_frames}")
    low = max(1, min(MIXED_MIN_RUN, n_frames // 3))
    n_runs = 3 if n_frames >= 3 * low and rng.random() < 0.5 else 2
    lengths = _split(n_frames, rng, low, max(low, n_frames // n_runs + low // 2))[:n_runs]
    lengths[-1] += n_frames - sum(lengths)  # runs of at most 2n/3 frames: always two or more
    picking_first = rng.random() < 0.5
    acts: list[Activity] = []
    for i in range(len(lengths)):
        if (i % 2 == 0) == picking_first:
            acts.append(Activity.PICKING)
        elif i > 0:  # not picking right after picking
            acts.append(AFTER_PICKING[int(rng.integers(len(AFTER_PICKING)))])
        else:  # the clip opens on the routine's end, just before picking starts
            acts.append(BEFORE_PICKING[int(rng.integers(len(BEFORE_PICKING)))])
    return _segments(acts, lengths)


def paper_timeline(kind: str, n_frames: int, rng: np.random.Generator) -> list[ActivitySegment]:
    """One picker's timeline for a clip of the paper's ``picking``, ``unloading`` or ``mixed`` dataset."""
    if kind == "picking":
        if rng.random() < 0.75:
            return [ActivitySegment(0, n_frames, Activity.PICKING)]
        short = int(rng.integers(5, 11))
        other = NOT_PICKING[int(rng.choice([0, 4]))]  # a pause or a step to the next plant
        if rng.random() < 0.5:
            return _segments([other, Activity.PICKING], [short, n_frames - short])
        return _segments([Activity.PICKING, other], [n_frames - short, short])
    if kind == "unloading":
        lengths = _split(n_frames, rng, 12, 30)
        start = int(rng.integers(len(NP_CYCLE)))
        return _segments([NP_CYCLE[(start + i) % len(NP_CYCLE)] for i in range(len(lengths))], lengths)
    if kind == "mixed":
        return _mixed_timeline(n_frames, rng)
    raise ValueError(f"unknown dataset kind {kind!r} (allowed: {', '.join(DATASET_KINDS)})")


def synth_distances(
    segments: Sequence[ActivitySegment], n_frames: int, config: RenderConfig, rng: np.random.Generator
) -> np.ndarray:
    """Distance along the row per frame: picking takes small steps, walking/transport move ~1 m/s, the rest
    stand; movement turns round before leaving the visible range."""
    fps = config.fps
    low, high = config.min_distance_m + 0.5, config.max_distance_m - 1.0
    d = float(rng.uniform(low + 1.0, min(high, 11.0)))
    pick_dir = float(rng.choice([-1.0, 1.0]))
    speed = np.zeros(n_frames)
    for seg in segments:
        end = min(seg.end, n_frames)
        n = end - seg.start
        if seg.activity is Activity.PICKING:
            t = float(rng.uniform(0.0, 6.0))
            while t < n / fps:
                f0 = seg.start + int(t * fps)
                dur = max(2, int(0.8 * fps))
                profile = np.sin(np.linspace(0, np.pi, dur)) ** 2
                profile *= rng.uniform(0.2, 0.45) / (profile.sum() / fps)
                speed[f0 : min(end, f0 + dur)] += pick_dir * profile[: min(end, f0 + dur) - f0]
                t += float(rng.uniform(4.0, 10.0))
        elif seg.activity in (Activity.WALKING, Activity.TRANSPORT):
            toward_camera = seg.activity is Activity.TRANSPORT or rng.random() < 0.5
            v = float(rng.uniform(0.9, 1.4) if seg.activity is Activity.WALKING else rng.uniform(0.7, 1.0))
            speed[seg.start : end] = -v if toward_camera else v
    out = np.empty(n_frames)
    for f in range(n_frames):
        step = speed[f] / fps
        if not low <= d + step <= high:
            speed[f:] *= np.where(np.sign(speed[f:]) == np.sign(step), -1.0, 1.0)
            step = -step
        d += step
        out[f] = d
    return out
