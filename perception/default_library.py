"""The embedded default clip library: synthetic world-driven sessions, calibrated on the paper-preset data.

Everything lands in the cache directory and is reused: the paper-preset calibration clips, the calibration JSON,
the long synthetic sessions and their perceived streams. An interrupted build resumes where it stopped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from harvestsim.dataset import load_video
from harvestsim.errors import DatasetError

from .calibration import Calibration, load_calibration
from .library import BuildReport, build_library, cache_root
from .pipeline import PipelineConfig


@dataclass(frozen=True)
class DefaultLibrarySpec:
    """What the default library is made of (part of its cache paths, so a change builds a new one)."""

    detector: str = "background"
    sessions: int = 2
    minutes: float = 6.0
    seed: int = 0
    calibration_seed: int = 0

    @property
    def tag(self) -> str:
        return f"v1-{self.detector}-s{self.sessions}-m{self.minutes:g}-seed{self.seed}"


def _video_ok(directory: Path) -> bool:
    try:
        load_video(directory)
    except (DatasetError, OSError):
        return False
    return True


def default_calibration(spec: DefaultLibrarySpec, root: Path, progress: bool) -> Calibration:
    """Calibrate on the paper preset's picking + unloading sets (cached as JSON)."""
    path = root / "library" / "calibrations" / f"paper-{spec.detector}-seed{spec.calibration_seed}.json"
    if path.exists():
        return load_calibration(path)
    from harvestsim.video.datasets import generate_paper_dataset

    from .evaluation import calibrate, perceive_directory

    data = root / "videos" / f"paper-seed{spec.calibration_seed}"
    if not all((data / s).is_dir() for s in ("picking", "unloading")) or not (data / "summary.json").exists():
        generate_paper_dataset(
            data, seed=spec.calibration_seed, datasets=("picking", "unloading", "mixed"), progress=progress
        )
    config = PipelineConfig(detector=spec.detector)
    results = [r for s in ("picking", "unloading") for r in perceive_directory(data / s, config, progress=progress)]
    cal = calibrate(results, config.attribute_form)
    cal.save(path)
    return cal


def session_videos(spec: DefaultLibrarySpec, root: Path, progress: bool) -> list[Path]:
    """Generate (or reuse) the synthetic sessions: the paper scenario's two pickers, one camera per session."""
    from harvestsim.video.datasets import generate_library_dataset

    videos = []
    for k in range(spec.sessions):
        out = root / "videos" / f"sessions-{spec.tag}" / f"seed_{spec.seed + k}"
        video = out / "session_00"
        if not _video_ok(video):
            generate_library_dataset(out, minutes=spec.minutes, seed=spec.seed + k, progress=progress)
        videos.append(video)
    return videos


def ensure_default_library(
    spec: DefaultLibrarySpec | None = None, root: str | Path | None = None, progress: bool = True, name: str = "default"
) -> BuildReport:
    """Build (or reuse) the default library and its calibration; fast when everything is cached."""
    spec = spec or DefaultLibrarySpec()
    base = cache_root(root)
    calibration = default_calibration(spec, base, progress)
    videos = session_videos(spec, base, progress)
    return build_library(videos, calibration, detector=spec.detector, name=name, root=base, progress=progress)
