"""The embedded default clip library: synthetic world-driven sessions, calibrated on the paper-preset data.

Everything lands in the cache directory and is reused: the paper-preset calibration clips, the calibration JSON,
the long synthetic sessions and their perceived streams. An interrupted build resumes where it stopped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from harvestsim.dataset import load_video
from harvestsim.errors import DatasetError
from harvestsim.parallel import default_jobs, run_jobs
from harvestsim.world import ScenarioConfig

from .calibration import Calibration, load_calibration
from .library import BuildReport, build_library, cache_root
from .pipeline import PipelineConfig


@dataclass(frozen=True)
class DefaultLibrarySpec:
    """What the default library is made of (part of its cache paths, so a change builds a new one)."""

    detector: str = "background"
    sessions: int = 3
    minutes: float = 5.0
    seed: int = 0
    calibration_seed: int = 0

    @property
    def tag(self) -> str:
        return f"v2-{self.detector}-s{self.sessions}-m{self.minutes:g}-seed{self.seed}"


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


def condensed_scenario() -> ScenarioConfig:
    """The paper scenario with events condensed for filming: trays fill in a third of the time and walks and
    breaks come three times as often, so a few minutes of video hold many NP episodes (waiting, exchanges,
    walks). Replay uses only their per-frame perception; the env's own world model decides every duration."""
    base = ScenarioConfig.preset("paper")
    p = base.pickers
    return base.replace(
        name="paper-condensed",
        pickers=p.replace(
            fill_time_scale=1 / 3,
            walk_rate_per_h=3 * p.walk_rate_per_h,
            break_rate_per_h=3 * p.break_rate_per_h,
            break_duration_s=30.0,
        ),
    )


def _render_session(out: Path, minutes: float, seed: int) -> Path:
    """Simulate and film one condensed session (a job for ``run_jobs``: depends only on its arguments)."""
    from harvestsim.video.datasets import generate_library_dataset
    from harvestsim.world import simulate_activity_timelines

    timelines = simulate_activity_timelines(condensed_scenario(), minutes * 60.0, seed)
    generate_library_dataset(out, minutes=minutes, seed=seed, timelines=timelines, progress=False)
    return out / "session_00"


def session_videos(spec: DefaultLibrarySpec, root: Path, progress: bool, jobs: int = 1) -> list[Path]:
    """Generate (or reuse) the synthetic sessions: two pickers filmed from their row head, one video each."""
    videos, todo = [], []
    for k in range(spec.sessions):
        seed = spec.seed + k
        out = root / "videos" / f"sessions-{spec.tag}" / f"seed_{seed}"
        if not _video_ok(out / "session_00"):
            todo.append((out, spec.minutes, seed))
        videos.append(out / "session_00")
    run_jobs(_render_session, todo, jobs=jobs, desc="library sessions", progress=progress, unit="video")
    return videos


def ensure_default_library(
    spec: DefaultLibrarySpec | None = None,
    root: str | Path | None = None,
    progress: bool = True,
    name: str = "default",
    jobs: int | None = None,
) -> BuildReport:
    """Build (or reuse) the default library and its calibration; fast when everything is cached.

    ``jobs`` worker processes render and perceive the sessions (default: the available cores, at most 4);
    every video is seeded on its own, so the library is the same whatever ``jobs`` is.
    """
    spec = spec or DefaultLibrarySpec()
    jobs = default_jobs() if jobs is None else jobs
    base = cache_root(root)
    calibration = default_calibration(spec, base, progress)
    videos = session_videos(spec, base, progress, jobs=jobs)
    return build_library(
        videos, calibration, detector=spec.detector, name=name, root=base, progress=progress, jobs=jobs
    )
