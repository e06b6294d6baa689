"""The clip library: perceived label streams of labelled videos, cached by content.

``build_library`` runs the full pipeline once per video and stores, per frame and picker, the ground-truth
activity and class, the perceived attributes, the FL label and whether the picker was detected. Entries are
keyed by a hash of the video file, its labels (and masks), the pipeline configuration and the calibration,
written atomically (temp file + rename), checked on load (a corrupt or partial entry is rebuilt), and an
interrupted build resumes with the videos not cached yet. A named manifest lists a library's entries.

Cache location: ``$HARVESTSIM_CACHE_DIR``, else ``$XDG_CACHE_HOME/harvestsim``, else ``~/.cache/harvestsim``.
The ``default`` library also ships with the package (``perception.shipped``): replay uses a built ``default``
from the cache when there is one, else the shipped streams.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from harvestsim.activity import ACTIVITY_CODES, Activity
from harvestsim.atomic import atomic_open, atomic_write_json
from harvestsim.dataset import BACKGROUND_FILE, LABELS_FILE, MASKS_FILE, load_video
from harvestsim.errors import UserInputError
from harvestsim.names import check_plain_name, is_plain_name
from harvestsim.parallel import Execution, run_jobs

from .activity.default import classifier_fingerprint
from .activity.scores import DetectedShares, FlConfusion, detected_shares, fl_confusion
from .attributes import ATTRIBUTE_ROLES
from .calibration import Calibration, load_calibration
from .detectors import DetectorSpec
from .pipeline import PipelineConfig
from .shipped import SHIPPED_STREAMS, read_streams
from .streams import ReplayStreams

LIBRARY_FORMAT = 2  # 2: entries carry mor_height and activity_proba; FL from the temporal classifier by default
ENTRY_ARRAYS = ("gt_class", "gt_activity", "fl", "detected", "attributes", "mor_height", "activity_proba")
N_SUBACTIVITIES = 6  # activity_proba columns: harvestsim.activity.Activity order
UNSHIPPED_ARRAYS = {"attributes": (len(ATTRIBUTE_ROLES),)}  # float32 rows left out of the shipped file (NaN there)
DEFAULT_LIBRARY = "default"


def cache_root(override: str | Path | None = None) -> Path:
    """The cache directory (flag > ``HARVESTSIM_CACHE_DIR`` > ``XDG_CACHE_HOME/harvestsim`` > ``~/.cache``)."""
    if override is not None:
        return Path(override)
    if os.environ.get("HARVESTSIM_CACHE_DIR"):
        return Path(os.environ["HARVESTSIM_CACHE_DIR"])
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "harvestsim"


@dataclass(frozen=True)
class LibraryEntry:
    """One video's perceived streams, arrays shaped (n_frames, n_pickers[, 4])."""

    key: str
    video: str
    fps: float
    detector: str
    gt_class: np.ndarray  # int8 ActivityClass, -1 unlabelled
    gt_activity: np.ndarray  # int8 activity codes, -1 unlabelled
    fl: np.ndarray  # int8 P=1 / NP=0 / -1 not detected
    detected: np.ndarray  # bool
    attributes: np.ndarray  # float32 (n_frames, n_pickers, 4), NaN without flow
    mor_height: np.ndarray | None = None  # float32 px of the matched MOR box (distance proxy), NaN undetected
    activity_proba: np.ndarray | None = None  # float16 (n_frames, n_pickers, 6) perceived sub-activity, NaN w/o

    def __post_init__(self) -> None:  # entries made without the per-frame activity arrays get NaN ones
        shape = self.gt_class.shape
        if self.mor_height is None:
            object.__setattr__(self, "mor_height", np.full(shape, np.nan, np.float32))
        if self.activity_proba is None or self.activity_proba.shape != (*shape, N_SUBACTIVITIES):
            object.__setattr__(self, "activity_proba", np.full((*shape, N_SUBACTIVITIES), np.nan, np.float16))

    @property
    def n_frames(self) -> int:
        return int(self.gt_class.shape[0])

    @property
    def n_pickers(self) -> int:
        return int(self.gt_class.shape[1])

    def streams(self) -> list[tuple[np.ndarray, ...]]:
        """``(gt_class, fl, gt_activity, mor_height, activity_proba)`` per picker, for replay."""
        return [(self.gt_class[:, j], self.fl[:, j], self.gt_activity[:, j], self.mor_height[:, j],
                 self.activity_proba[:, j]) for j in range(self.n_pickers)]


def _hash_file(h: Any, path: Path) -> None:
    h.update(path.name.encode())
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)


def entry_key(video_dir: Path, config: PipelineConfig, calibration: Calibration,
              classifier: str | Path = "temporal") -> str:
    """Content hash of the video file + labels (+ masks, + empty-scene plate) + pipeline configuration + calibration
    + FL classifier (``paper``, or the temporal model file's content)."""
    video = load_video(video_dir, verify_frames=False)
    h = hashlib.sha256(f"harvestsim-library-{LIBRARY_FORMAT}".encode())
    for path in (video.video_path, video_dir / LABELS_FILE, video_dir / MASKS_FILE, video_dir / BACKGROUND_FILE):
        if path.exists():
            _hash_file(h, path)
    h.update(json.dumps(asdict(config), sort_keys=True, default=str).encode())
    for path in config.detector.content_files():  # weights: a retrained checkpoint at the same path is a new key
        _hash_file(h, path)
    h.update(json.dumps(calibration.to_dict(), sort_keys=True).encode())
    h.update(classifier_fingerprint(classifier).encode())
    return h.hexdigest()[:32]


def _entry_path(root: Path, key: str) -> Path:
    return root / "library" / "entries" / f"{key}.npz"


def save_entry(root: Path, entry: LibraryEntry) -> Path:
    """Write one entry atomically."""
    path = _entry_path(root, entry.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "key": entry.key,
        "video": entry.video,
        "fps": entry.fps,
        "detector": entry.detector,
        "format": LIBRARY_FORMAT,
    }
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(
            fh, meta=np.array(json.dumps(meta)), **{name: getattr(entry, name) for name in ENTRY_ARRAYS}
        )
    return path


def load_entry(root: Path, key: str) -> LibraryEntry | None:
    """The cached entry, or None when it is missing, partial or corrupt (then it is removed for a rebuild)."""
    path = _entry_path(root, key)
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in ENTRY_ARRAYS}
        if meta.get("key") != key or meta.get("format") != LIBRARY_FORMAT:
            raise ValueError("key or format mismatch")
        shape = arrays["gt_class"].shape
        if any(arrays[n].shape[:2] != shape for n in ENTRY_ARRAYS) or len(shape) != 2:
            raise ValueError("array shapes disagree")
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        path.unlink(missing_ok=True)
        return None
    return LibraryEntry(key, meta["video"], float(meta["fps"]), meta["detector"], **arrays)


def _perceive_entry(video_dir: Path, key: str, config: PipelineConfig, calibration: Calibration,
                    classifier: str | Path = "temporal") -> LibraryEntry:
    from .api import perceive_video

    video = load_video(video_dir)
    streams = perceive_video(video, calibration, detector=config.detector, classifier=classifier)
    n = video.labels.n_frames
    gt_activity = np.stack([p.activity_codes(n) for p in video.labels.pickers], axis=1).astype(np.int8)
    return LibraryEntry(
        key,
        str(video_dir),
        float(video.labels.fps),
        config.detector.name,
        streams.gt_class.astype(np.int8),
        gt_activity,
        streams.fl.astype(np.int8),
        streams.detected.astype(bool),
        streams.attributes.astype(np.float32),
        streams.mor_height.astype(np.float32),
        streams.activity_proba.astype(np.float16),
    )


def _perceive_and_save(video_dir: Path, key: str, config: PipelineConfig, calibration: Calibration, root: Path,
                       classifier: str | Path = "temporal") -> str:
    save_entry(root, _perceive_entry(video_dir, key, config, calibration, classifier))
    return key


@dataclass(frozen=True)
class BuildReport:
    """What a build did: entries reused from the cache and entries computed now."""

    name: str
    entries: tuple[LibraryEntry, ...]
    hits: int
    built: int
    manifest: Path


def build_library(
    videos: Sequence[Path],
    calibration: Calibration | str | Path,
    detector: DetectorSpec | str = "background",
    name: str = "default",
    root: str | Path | None = None,
    progress: bool = True,
    perceive: Callable[[Path, str, PipelineConfig, Calibration], LibraryEntry] = _perceive_entry,
    jobs: int = 1,
    classifier: str | Path = "temporal",
    execution: Execution | None = None,
) -> BuildReport:
    """Perceive every video not cached yet with ``detector`` (a spec, or a name for its defaults) over ``jobs``
    processes, and write the named manifest. FL comes from ``classifier``: ``temporal`` (the shipped window
    classifier, default), a model path, or ``paper`` (the calibration's thresholds). ``execution`` (a backend,
    e.g. Ray) replaces ``jobs``; its workers write their entries into the cache themselves."""
    check_plain_name(name, "library name")  # before any video is perceived
    base = cache_root(root)
    cal = calibration if isinstance(calibration, Calibration) else load_calibration(calibration)
    config = PipelineConfig(detector=detector, attribute_form=cal.form)
    if not videos:
        raise UserInputError("no labelled videos to build a library from")
    keys = [entry_key(Path(v), config, cal, classifier) for v in videos]
    cached = {k: load_entry(base, k) for k in keys}
    todo = [(Path(v), k) for v, k in zip(videos, keys, strict=True) if cached[k] is None]
    execution = execution or Execution(jobs=max(1, jobs))
    if execution.parallel and perceive is _perceive_entry:  # worker processes save their entries themselves
        run_jobs(
            _perceive_and_save,
            [(v, k, config, cal, base, classifier) for v, k in todo],
            desc=f"library {name}",
            progress=progress,
            unit="video",
            backend=execution,
        )
        for _, k in todo:
            cached[k] = load_entry(base, k)
    else:
        for video_dir, key in tqdm(todo, desc=f"library {name}", unit="video", disable=not progress):
            entry = (_perceive_entry(video_dir, key, config, cal, classifier) if perceive is _perceive_entry
                     else perceive(video_dir, key, config, cal))
            save_entry(base, entry)
            cached[key] = entry
    entries = [cached[k] for k in keys]
    if any(e is None for e in entries):  # pragma: no cover - a worker's entry vanished between save and load
        raise UserInputError(f"library {name!r}: an entry could not be read back from {base} (on a cluster the "
                             "cache must be on a filesystem every node shares); build again")
    hits, built = len(keys) - len(todo), len(todo)
    manifest = write_manifest(base, name, entries, config, cal, classifier)
    return BuildReport(name, tuple(entries), hits, built, manifest)


def write_manifest(
    root: Path, name: str, entries: Sequence[LibraryEntry], config: PipelineConfig, calibration: Calibration,
    classifier: str | Path = "temporal",
) -> Path:
    path = manifest_path(root, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    body = {
        "name": name,
        "format": LIBRARY_FORMAT,
        "detector": config.detector.to_dict(),  # the whole spec (weights included): `live` rebuilds it
        "attribute_form": config.attribute_form,
        "classifier": str(classifier),  # FL source: temporal (shipped model), a model path, or paper
        "classifier_fingerprint": classifier_fingerprint(classifier),
        "calibration": calibration.to_dict(),
        "entries": [{"key": e.key, "video": e.video, "frames": e.n_frames, "pickers": e.n_pickers} for e in entries],
    }
    atomic_write_json(path, body)
    calibration.save(calibration_path(root, name))
    return path


def manifest_path(root: Path, name: str) -> Path:
    """The named library's manifest; ``name`` must be a plain name (never a path out of the cache)."""
    return root / "library" / "manifests" / f"{check_plain_name(name, 'library name')}.json"


def calibration_path(root: Path, name: str) -> Path:
    """The calibration a named library was built with (``name`` checked like the manifest's)."""
    return root / "library" / "calibrations" / f"{check_plain_name(name, 'library name')}.json"


def library_calibration(name: str = "default", root: str | Path | None = None) -> Calibration:
    """The calibration a library was built with."""
    path = calibration_path(cache_root(root), name)
    if not path.exists():
        raise UserInputError(f"clip library {name!r} has no calibration ({path}): run `harvestsim library build`")
    return load_calibration(path)


def library_detector(name: str = "default", root: str | Path | None = None) -> DetectorSpec:
    """The detector spec a library was built with (a manifest that names only the detector: its defaults)."""
    path = manifest_path(cache_root(root), name)
    try:
        return DetectorSpec.from_dict(json.loads(path.read_text())["detector"])
    except (OSError, ValueError, KeyError) as exc:
        raise UserInputError(f"{path}: unreadable library manifest ({exc}); rebuild it") from None


def load_library(name: str = "default", root: str | Path | None = None) -> list[LibraryEntry]:
    """All entries of the named library; a clear error when it was never built or lost an entry."""
    base = cache_root(root)
    path = manifest_path(base, name)
    if not path.exists():
        raise UserInputError(
            f"clip library {name!r} is not built ({path} missing): run `harvestsim library build` first"
        )
    try:
        manifest = json.loads(path.read_text())
        keys = [e["key"] for e in manifest["entries"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserInputError(f"{path}: unreadable library manifest ({exc}); rebuild it") from None
    entries = []
    for key in keys:
        entry = load_entry(base, key)
        if entry is None:
            raise UserInputError(f"{path}: entry {key} is missing or corrupt; run `harvestsim library build` again")
        entries.append(entry)
    return entries


def library_source(name: str = DEFAULT_LIBRARY, root: str | Path | None = None) -> str:
    """Where ``name`` loads from: ``"cache"`` (built), ``"shipped"`` (the packaged default) or ``"missing"``."""
    if manifest_path(cache_root(root), name).exists():
        return "cache"
    return "shipped" if name == DEFAULT_LIBRARY and SHIPPED_STREAMS.exists() else "missing"


def shipped_arrays(entry: LibraryEntry) -> dict[str, np.ndarray]:
    """The per-frame arrays of ``entry`` that the shipped file keeps (not the float32 attribute rows)."""
    return {name: getattr(entry, name) for name in ENTRY_ARRAYS if name not in UNSHIPPED_ARRAYS}


def shipped_entries(path: str | Path = SHIPPED_STREAMS) -> list[LibraryEntry]:
    """Entries of a shipped streams file; arrays it does not keep (attributes) come back as NaN."""
    meta, videos = read_streams(path)
    entries = []
    for info, arrays in zip(meta["videos"], videos, strict=True):
        shape = arrays["gt_class"].shape
        full = {name: arrays[name] if name in arrays else np.full((*shape, *UNSHIPPED_ARRAYS.get(name, ())), np.nan,
                                                                  np.float32) for name in ENTRY_ARRAYS}
        full = {n: a.astype(meta.get("dtypes", {}).get(n, a.dtype)) for n, a in full.items()}  # as built
        entries.append(LibraryEntry(info["key"], info["video"], float(info["fps"]), info["detector"], **full))
    return entries


def load_library_entries(name: str = DEFAULT_LIBRARY, root: str | Path | None = None) -> list[LibraryEntry]:
    """A built library's entries, or the shipped default's when ``default`` is not built (see ``library_source``)."""
    return shipped_entries() if library_source(name, root) == "shipped" else load_library(name, root)


def load_library_streams(name: str = DEFAULT_LIBRARY, root: str | Path | None = None) -> ReplayStreams:
    """The named library as replay streams: built in the cache, else (for ``default``) the shipped streams."""
    return ReplayStreams.from_streams([s for e in load_library_entries(name, root) for s in e.streams()])


def entries_confusion(entries: Sequence[LibraryEntry]) -> FlConfusion:
    """FL confusion of library entries per ground-truth sub-activity and MOR-height band (``activity.scores``)."""
    if not entries:
        return fl_confusion(np.zeros(0, np.int8), np.zeros(0, np.int8), np.zeros(0, np.float32))
    return fl_confusion(np.concatenate([e.gt_activity.ravel() for e in entries]),
                        np.concatenate([e.fl.ravel() for e in entries]),
                        np.concatenate([e.mor_height.ravel() for e in entries]))


def entries_detected_shares(entries: Sequence[LibraryEntry]) -> dict[str, DetectedShares]:
    """Per sub-activity over the detected picker-frames: called right, undecided, unlabelled, wrong, right
    without the undecided band (``activity.scores.detected_shares``; undecided = a perceived distribution but
    no FL label)."""
    if not entries:
        return {}
    gt, fl, det = (np.concatenate([getattr(e, k).ravel() for e in entries]) for k in ("gt_activity", "fl", "detected"))
    seen = np.concatenate([np.isfinite(e.activity_proba.astype(np.float32)).all(axis=-1).ravel() for e in entries])
    return detected_shares(gt, fl, det, seen)


def library_confusion(name: str = DEFAULT_LIBRARY, root: str | Path | None = None) -> FlConfusion:
    """The named library's FL confusion per sub-activity and MOR-height band (built, else the shipped default)."""
    return entries_confusion(load_library_entries(name, root))


def library_info(root: str | Path | None = None) -> list[dict[str, Any]]:
    """One row per cached library: name, detector, videos, frames, picker-frames, FL accuracy, P share."""
    base = cache_root(root)
    names = [(p.stem, "cache") for p in sorted((base / "library" / "manifests").glob("*.json"))
             if is_plain_name(p.stem)]  # a stray file with another name is no library
    if library_source(DEFAULT_LIBRARY, base) == "shipped":
        names.append((DEFAULT_LIBRARY, "shipped"))
    rows = []
    for name, source in names:
        try:
            entries = shipped_entries() if source == "shipped" else load_library(name, base)
        except UserInputError as exc:
            rows.append({"library": name, "source": source, "status": str(exc)})
            continue
        gt = np.concatenate([e.gt_class.ravel() for e in entries])
        fl = np.concatenate([e.fl.ravel() for e in entries])
        det = np.concatenate([e.detected.ravel() for e in entries])
        labelled = gt >= 0
        seen = labelled & (fl >= 0)
        picking = ACTIVITY_CODES[Activity.PICKING]
        acts = np.concatenate([e.gt_activity.ravel() for e in entries])
        rows.append(
            {
                "library": name,
                "source": source,
                "status": "ok",
                "detector": entries[0].detector if entries else "",
                "videos": len(entries),
                "frames": int(sum(e.n_frames for e in entries)),
                "picker_frames": int(labelled.sum()),
                "p_share": float((acts[labelled] == picking).mean()) if labelled.any() else float("nan"),
                "detected": labelled_share(gt, det),
                "decided": labelled_share(gt, fl >= 0),
                "fl_accuracy": float((fl[seen] == gt[seen]).mean()) if seen.any() else float("nan"),
                "confusion": entries_confusion(entries),  # per sub-activity and MOR-height band
                "detected_shares": entries_detected_shares(entries),  # undecided frames apart
                "per_video": [video_row(e) for e in entries],
            }
        )
    return rows


def video_row(entry: LibraryEntry) -> dict[str, Any]:
    """One video's shares of labelled picker-frames detected and with an FL label, and its FL confusion: sessions
    differ far more than frames within one, so a library's pooled numbers hide which videos are hard."""
    return {"video": "/".join(Path(entry.video).parts[-2:]), "picker_frames": int((entry.gt_class >= 0).sum()),
            "detected": labelled_share(entry.gt_class, entry.detected),
            "decided": labelled_share(entry.gt_class, entry.fl >= 0), "confusion": entries_confusion([entry])}


def labelled_share(gt_class: np.ndarray, flag: np.ndarray) -> float:
    """Share of labelled picker-frames (ground truth known) where ``flag`` holds: the picker was detected, or
    has an FL label (detected, with flow, and not undecided)."""
    labelled = np.asarray(gt_class) >= 0
    return float((labelled & np.asarray(flag, bool)).sum() / max(labelled.sum(), 1))
