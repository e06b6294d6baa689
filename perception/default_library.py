"""The embedded default clip library: synthetic world-driven sessions, calibrated on the paper-preset data.

Everything lands in the cache directory and is reused: the paper-preset calibration clips, the calibration JSON,
the long synthetic sessions and their perceived streams. An interrupted build resumes where it stopped.

``export_default_streams`` writes the built library's per-frame streams into the package
(``perception/data/default_streams.npz`` + ``.json``, see ``perception.shipped``) together with the recipe
they came from (``default_recipe``); ``shipped_differences`` tells whether that file is stale for today's code.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from harvestsim.atomic import atomic_write_json
from harvestsim.dataset import load_video
from harvestsim.errors import DatasetError, UserInputError
from harvestsim.parallel import Execution, default_jobs, run_jobs
from harvestsim.world import ScenarioConfig

from .calibration import Calibration, load_calibration
from .detectors import DetectorSpec
from .library import (
    DEFAULT_LIBRARY,
    LIBRARY_FORMAT,
    BuildReport,
    build_library,
    cache_root,
    library_calibration,
    library_source,
    shipped_arrays,
)
from .pipeline import PipelineConfig
from .shipped import SHIPPED_STREAMS, json_sha256, jsonable, read_meta, write_streams


@dataclass(frozen=True)
class DefaultLibrarySpec:
    """What the default library is made of (part of its cache paths, so a change builds a new one); ``detector``
    is a spec (weights included) or a detector name for its defaults. Twelve sessions: perception quality varies
    a lot from session to session (idle called NP 57-90 %, detection 57-98 % over these twelve), and three sessions
    sat at the easy end of that spread."""

    detector: DetectorSpec = field(default_factory=DetectorSpec)
    sessions: int = 12
    minutes: float = 5.0
    seed: int = 0
    calibration_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "detector", DetectorSpec.coerce(self.detector))

    @property
    def tag(self) -> str:
        return f"v2-{self.detector.tag}-s{self.sessions}-m{self.minutes:g}-seed{self.seed}"


def _video_ok(directory: Path) -> bool:
    try:
        load_video(directory)
    except (DatasetError, OSError):
        return False
    return True


def _config_hash(obj: Any) -> str:
    """Short hash of configs in cache paths, so a changed render/pipeline config never reuses stale files."""
    return json_sha256(jsonable(obj))[:8]


def _render_hash() -> str:
    from harvestsim.video import RenderConfig
    from harvestsim.video.fingerprint import renderer_fingerprint

    return _config_hash({**asdict(RenderConfig()), "code": renderer_fingerprint()})


def cached_calibration(path: Path) -> Calibration | None:
    """The cached calibration at ``path``, or None when it is missing; a corrupt one is removed (and so rebuilt,
    like a corrupt library entry), with one line on stderr saying so."""
    if not path.exists():
        return None
    try:
        return load_calibration(path)
    except (UserInputError, OSError, ValueError) as exc:
        print(f"harvestsim: rebuilding the corrupt cached calibration {path} ({exc})", file=sys.stderr)
        path.unlink(missing_ok=True)
        return None


def default_calibration(spec: DefaultLibrarySpec, root: Path, progress: bool) -> Calibration:
    """Calibrate on the paper preset's picking + unloading sets (cached as JSON, keyed by the whole recipe)."""
    name = f"paper-{spec.detector.tag}-seed{spec.calibration_seed}-{_config_hash(default_recipe(spec))}.json"
    path = root / "library" / "calibrations" / name
    cached = cached_calibration(path)
    if cached is not None:
        return cached
    from harvestsim.video.datasets import generate_paper_dataset

    from .evaluation import calibrate, perceive_directory

    data = root / "videos" / f"paper-seed{spec.calibration_seed}-{_render_hash()}"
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


def session_videos(spec: DefaultLibrarySpec, root: Path, progress: bool, jobs: int = 1,
                   execution: Execution | None = None) -> list[Path]:
    """Generate (or reuse) the synthetic sessions: two pickers filmed from their row head, one video each."""
    videos, todo = [], []
    videos_hash = _config_hash({"render": _render_hash(), "scenario": asdict(condensed_scenario())})
    for k in range(spec.sessions):
        seed = spec.seed + k
        out = root / "videos" / f"sessions-{spec.tag}-{videos_hash}" / f"seed_{seed}"
        if not _video_ok(out / "session_00"):
            todo.append((out, spec.minutes, seed))
        videos.append(out / "session_00")
    run_jobs(_render_session, todo, desc="library sessions", progress=progress, unit="video",
             backend=execution or Execution(jobs=max(1, jobs)))
    return videos


def ensure_default_library(
    spec: DefaultLibrarySpec | None = None,
    root: str | Path | None = None,
    progress: bool = True,
    name: str = "default",
    jobs: int | None = None,
    execution: Execution | None = None,
) -> BuildReport:
    """Build (or reuse) the default library and its calibration; fast when everything is cached.

    ``jobs`` worker processes render and perceive the sessions (default: the available cores, at most 4);
    every video is seeded on its own, so the library is the same whatever ``jobs`` (or ``execution``: a backend
    such as Ray, which then replaces ``jobs``) is.
    """
    spec = spec or DefaultLibrarySpec()
    jobs = default_jobs() if jobs is None else jobs
    base = cache_root(root)
    calibration = default_calibration(spec, base, progress)
    videos = session_videos(spec, base, progress, jobs=jobs, execution=execution)
    return build_library(
        videos, calibration, detector=spec.detector, name=name, root=base, progress=progress, jobs=jobs,
        execution=execution,
    )


def default_recipe(spec: DefaultLibrarySpec | None = None) -> dict[str, Any]:
    """Everything the default library's streams depend on that the code fixes without building: the spec and its
    tag, the pipeline config, the FL classifier (the shipped model's content hash), the render config of the
    clips and a hash of the renderer's code, the filmed scenario and the library format."""
    from harvestsim.video import RenderConfig
    from harvestsim.video.fingerprint import renderer_fingerprint

    from .activity.default import classifier_fingerprint

    spec = spec or DefaultLibrarySpec()
    try:
        classifier = classifier_fingerprint("temporal")  # build_library's default FL classifier
    except (UserInputError, OSError) as exc:
        classifier = f"unavailable: {exc}"
    return jsonable({
        "library_format": LIBRARY_FORMAT,
        "classifier": classifier,
        "spec": asdict(spec),
        "tag": spec.tag,
        "pipeline": asdict(PipelineConfig(detector=spec.detector)),
        "render": asdict(RenderConfig()),
        "renderer_code": renderer_fingerprint(),
        "scenario": asdict(condensed_scenario()),
    })


@dataclass(frozen=True)
class ExportReport:
    """What ``export_default_streams`` wrote."""

    streams: Path
    meta: Path
    videos: int
    picker_frames: int
    content_sha256: str


def export_default_streams(
    out: str | Path | None = None,
    spec: DefaultLibrarySpec | None = None,
    root: str | Path | None = None,
    progress: bool = True,
    jobs: int | None = None,
    fresh: bool = False,
) -> ExportReport:
    """Build (or reuse) the default library in the cache and write its streams + recipe to ``out`` (default: the
    package's shipped file). Quick when the cache already holds the library; ``fresh`` builds everything in a
    new temporary cache instead (minutes), for code changes that no config hash in the cache paths catches."""
    if fresh:
        with tempfile.TemporaryDirectory(prefix="harvestsim-export-") as tmp:
            return export_default_streams(out, spec, tmp, progress, jobs)
    spec = spec or DefaultLibrarySpec()
    base = cache_root(root)
    report = ensure_default_library(spec, base, progress=progress, name=DEFAULT_LIBRARY, jobs=jobs)
    calibration = library_calibration(DEFAULT_LIBRARY, base)
    config = PipelineConfig(detector=spec.detector, attribute_form=calibration.form)
    videos_dir = base / "videos"
    videos = []
    for e in report.entries:
        video = Path(e.video)
        name = video.relative_to(videos_dir).as_posix() if video.is_relative_to(videos_dir) else video.name
        info = {"key": e.key, "video": name, "fps": e.fps, "detector": e.detector, "frames": e.n_frames,
                "pickers": e.n_pickers}
        videos.append((info, shipped_arrays(e)))
    cal = calibration.to_dict()
    recipe = default_recipe(spec)
    meta = {"library": DEFAULT_LIBRARY, "made_by": "harvestsim library export-default", "recipe": recipe,
            "recipe_sha256": json_sha256(recipe), "pipeline": asdict(config), "calibration": cal,
            "calibration_sha256": json_sha256(cal)}
    streams, meta_file = write_streams(Path(out) if out is not None else SHIPPED_STREAMS, videos, meta)
    written = read_meta(streams)
    return ExportReport(streams, meta_file, len(videos), sum(e.n_frames * e.n_pickers for e in report.entries),
                        written["content_sha256"])


def shipped_differences(path: str | Path = SHIPPED_STREAMS, spec: DefaultLibrarySpec | None = None) -> list[str]:
    """Why a shipped streams file does not match today's code (empty: it matches); checks its recipe, pipeline
    config and calibration record, all without building anything."""
    meta = read_meta(path)
    want = default_recipe(spec)
    have = meta.get("recipe", {})
    problems = _differences(have, want, "recipe")
    if meta.get("recipe_sha256") != json_sha256(have):
        problems.append("recipe_sha256 does not match the recorded recipe")
    cal = meta.get("calibration", {})
    if meta.get("calibration_sha256") != json_sha256(cal):
        problems.append("calibration_sha256 does not match the recorded calibration")
    try:
        with tempfile.TemporaryDirectory() as tmp:  # today's reader must accept it and write it back unchanged
            loaded = load_calibration(atomic_write_json(Path(tmp) / "calibration.json", cal))
    except UserInputError as exc:
        return [*problems, f"calibration: today's reader rejects it ({exc})"]
    if jsonable(loaded.to_dict()) != cal:
        problems.append("calibration: today's reader does not round-trip it")
    spec = spec or DefaultLibrarySpec()
    expected = jsonable(asdict(PipelineConfig(detector=spec.detector, attribute_form=loaded.form)))
    return problems + _differences(meta.get("pipeline"), expected, "pipeline")


_ABSENT = "<absent>"


def _differences(have: Any, want: Any, where: str) -> list[str]:
    """One line per differing leaf of two JSON values: ``where.key.sub: shipped X, code Y``."""
    if isinstance(have, dict) and isinstance(want, dict):
        return [line for key in sorted(set(have) | set(want))
                for line in _differences(have.get(key, _ABSENT), want.get(key, _ABSENT), f"{where}.{key}")]
    return [] if have == want else [f"{where}: shipped {have!r}, code {want!r}"]


def shipped_serves(spec: DefaultLibrarySpec | None = None, root: str | Path | None = None) -> bool:
    """True when replay of ``default`` will read the shipped streams and they match ``spec`` and today's code
    (then nothing needs building); False when a built default exists in the cache or the shipped file is stale."""
    if library_source(DEFAULT_LIBRARY, root) != "shipped":
        return False
    try:
        return not shipped_differences(SHIPPED_STREAMS, spec)
    except UserInputError:
        return False
