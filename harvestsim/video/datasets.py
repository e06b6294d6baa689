"""Dataset generators: the paper's layout (picking / unloading / mixed clips) and long library sessions
driven by the world model's activity timelines; both write a summary table (CSV + JSON)."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm import tqdm

from harvestsim.activity import Activity, ActivityClass, ActivitySegment, class_of_codes, segments_to_frames
from harvestsim.atomic import atomic_write_text
from harvestsim.dataset.writer import write_json_atomic
from harvestsim.errors import ConfigError

from .clip import write_labelled_video
from .config import RenderConfig
from .timelines import DATASET_KINDS, paper_timeline

SUMMARY_FIELDS = ("dataset", "video", "frames", "pickers", "p_frames", "np_frames", "switches", "sub_activities")


class PickerTimelineLike(Protocol):
    """What the world model hands over per picker (``harvestsim.world.PickerTimeline``)."""

    segments: tuple[ActivitySegment, ...]
    distance_m: np.ndarray


@dataclass(frozen=True)
class VideoSummary:
    """One row of a generated dataset's summary table."""

    dataset: str
    video: str
    frames: int
    pickers: int
    p_frames: int  # picker-frames labelled picking
    np_frames: int  # picker-frames labelled not picking
    switches: int  # P <-> NP changes summed over pickers
    sub_activities: str


def _summarise(dataset: str, video: str, timelines: Sequence[Sequence[ActivitySegment]], n: int) -> VideoSummary:
    p = q = switches = 0
    names: set[str] = set()
    for segs in timelines:
        classes = class_of_codes(segments_to_frames(segs, n))
        p += int((classes == ActivityClass.PICKING).sum())
        q += int((classes == ActivityClass.NOT_PICKING).sum())
        covered = classes[classes >= 0]
        switches += int((np.diff(covered) != 0).sum())
        names.update(s.activity.value for s in segs)
    ordered = [a.value for a in Activity if a.value in names]
    return VideoSummary(dataset, video, n, len(timelines), p, q, switches, "+".join(ordered))


def write_summary(out_dir: Path, rows: Sequence[VideoSummary]) -> tuple[Path, Path]:
    """summary.csv and summary.json beside the datasets (atomic)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_FIELDS)
    writer.writeheader()
    for row in rows:
        writer.writerow(asdict(row))
    csv_path = atomic_write_text(out_dir / "summary.csv", buf.getvalue())
    json_path = write_json_atomic(out_dir / "summary.json", [asdict(r) for r in rows])
    return csv_path, json_path


def format_summary(rows: Sequence[VideoSummary]) -> str:
    """A readable per-dataset table (videos, frames, P / NP picker-frames, switches)."""
    lines = [f"{'dataset':<10} {'videos':>6} {'frames':>7} {'P':>7} {'NP':>7} {'P share':>8} {'switches':>8}"]
    for name in dict.fromkeys(r.dataset for r in rows):
        sel = [r for r in rows if r.dataset == name]
        p, q = sum(r.p_frames for r in sel), sum(r.np_frames for r in sel)
        share = p / (p + q) if p + q else float("nan")
        lines.append(
            f"{name:<10} {len(sel):>6} {sum(r.frames for r in sel):>7} {p:>7} {q:>7} {share:>8.2f} "
            f"{sum(r.switches for r in sel):>8}"
        )
    return "\n".join(lines)


def generate_paper_dataset(
    out_dir: str | Path,
    seed: int = 0,
    *,
    config: RenderConfig | None = None,
    videos_per_dataset: int | None = None,
    frame_range: tuple[int, int] = (40, 60),
    n_pickers: int = 2,
    datasets: Sequence[str] = DATASET_KINDS,
    video_file: str = "video.mp4",
    progress: bool = True,
) -> list[VideoSummary]:
    """Write ``out_dir/{picking,unloading,mixed}/<video>/`` as in the paper: 6-7 clips of 40-60 frames
    with 2 pickers each (``videos_per_dataset`` fixes the count, e.g. 1 for CI)."""
    config = config or RenderConfig()
    low, high = frame_range
    if not 2 <= low <= high:
        raise ConfigError(f"frame_range: {frame_range} must satisfy 2 <= low <= high")
    if videos_per_dataset is not None and videos_per_dataset < 1:
        raise ConfigError(f"videos_per_dataset: {videos_per_dataset} must be >= 1")
    if not 1 <= n_pickers <= 6:
        raise ConfigError(f"n_pickers: {n_pickers} must be in [1, 6]")
    unknown = [d for d in datasets if d not in DATASET_KINDS]
    if unknown:
        raise ConfigError(f"datasets: {unknown} not in {', '.join(DATASET_KINDS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plan = []
    for d_index, kind in enumerate(datasets):
        rng = np.random.default_rng([int(seed), 0x9A9E, DATASET_KINDS.index(kind)])
        count = videos_per_dataset or int(rng.integers(6, 8))
        for v in range(count):
            n = int(rng.integers(low, high + 1))
            timelines = [paper_timeline(kind, n, rng) for _ in range(n_pickers)]
            clip_seed = int(rng.integers(2**31))
            plan.append((kind, f"{kind}_{v + 1:02d}", n, timelines, clip_seed))
        del d_index
    rows = []
    for kind, name, n, timelines, clip_seed in tqdm(plan, desc="paper dataset", unit="video", disable=not progress):
        write_labelled_video(
            out_dir / kind / name, timelines, config, clip_seed, n_frames=n,
            meta={"preset": "paper", "dataset": kind, "clip_seed": clip_seed}, video_file=video_file,
        )
        rows.append(_summarise(kind, name, timelines, n))
    write_summary(out_dir, rows)
    return rows


def _world_timelines(scenario: str, duration_s: float, seed: int, fps: float) -> list[PickerTimelineLike]:
    try:
        from harvestsim.world import simulate_activity_timelines  # type: ignore[attr-defined]
    except ImportError as exc:
        raise ConfigError(
            f"library preset: the world model (harvestsim.world.simulate_activity_timelines) is unavailable ({exc})"
        ) from None
    return list(simulate_activity_timelines(scenario, duration_s=duration_s, seed=seed, fps=fps))


def generate_library_dataset(
    out_dir: str | Path,
    minutes: float,
    seed: int = 0,
    *,
    scenario: str = "paper",
    config: RenderConfig | None = None,
    pickers_per_video: int = 2,
    timelines: Sequence[PickerTimelineLike] | None = None,
    video_file: str = "video.mp4",
    progress: bool = True,
) -> list[VideoSummary]:
    """Long continuous mixed sessions: the world model's pickers, ``pickers_per_video`` per camera/video.

    ``timelines`` may be passed directly (e.g. from a saved world run); otherwise the world model is run.
    """
    config = config or RenderConfig()
    if not 0 < minutes <= 600:
        raise ConfigError(f"minutes: {minutes} must be in (0, 600]")
    if pickers_per_video < 1:
        raise ConfigError(f"pickers_per_video: {pickers_per_video} must be >= 1")
    n_frames = max(2, round(minutes * 60 * config.fps))
    if timelines is None:
        timelines = _world_timelines(scenario, minutes * 60.0, int(seed), config.fps)
    if not timelines:
        raise ConfigError(f"library preset: scenario {scenario!r} produced no pickers")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    count = len(timelines)
    groups = [list(range(i, min(i + pickers_per_video, count))) for i in range(0, count, pickers_per_video)]
    for g, members in enumerate(groups):
        segs, dists = [], []
        for k in members:
            tl = timelines[k]
            d = np.asarray(tl.distance_m, dtype=np.float64)
            n = min(n_frames, len(d))
            segs.append([ActivitySegment(s.start, min(s.end, n), s.activity) for s in tl.segments if s.start < n])
            dists.append(d[:n])
        n = min(len(d) for d in dists)
        dists = [d[:n] for d in dists]
        segs = [[ActivitySegment(s.start, min(s.end, n), s.activity) for s in ss if s.start < n] for ss in segs]
        name = f"session_{g:02d}"
        write_labelled_video(
            out_dir / name, segs, config, int(seed) * 1000 + g, n_frames=n, distances=dists, track_ids=members,
            meta={"preset": "library", "scenario": scenario, "world_seed": int(seed), "picker_indices": members},
            video_file=video_file, progress=progress,
        )
        rows.append(_summarise("library", name, segs, n))
    write_summary(out_dir, rows)
    return rows
