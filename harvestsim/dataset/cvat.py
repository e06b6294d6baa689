"""Import of CVAT "CVAT for video 1.1" XML exports (box tracks with an activity attribute) into the format.

Mapping (documented in README "Labelled videos"):
- each ``<track>`` with ``<box>`` children becomes one picker; ``track_id`` = the track's ``id``;
- boxes between two listed frames are linearly interpolated (CVAT's own rule for interpolation tracks);
  a box with ``outside="1"`` hides the track until its next listed box; after the last visible box the
  track persists to the end of the task, as in CVAT; boxes are clipped to the frame;
- the activity is the ``<attribute name="activity">`` value of the most recent listed box (attributes are
  step-wise in CVAT, never interpolated), normalised (case, spaces/hyphens -> ``_``) and mapped through
  ``CVAT_ACTIVITY_ALIASES`` and any user mapping onto :class:`harvestsim.activity.Activity`; when a box has
  no such attribute the track's label is tried; frames with no activity, or hidden, are left uncovered.
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from harvestsim.activity import ACTIVITY_CODES, Activity, frames_to_segments
from harvestsim.errors import DatasetError

from .schema import SCHEMA_VERSION, PickerLabels, VideoLabels
from .video_io import probe_video
from .writer import write_labels

# Annotation values people commonly use, mapped to sub-activities. The paper's two classes are accepted
# too: "P" -> picking and "NP" / "not picking" -> idle (the NP sub-activity is then unknown; override with
# a user mapping such as {"np": "transport"} when a whole export means something else).
CVAT_ACTIVITY_ALIASES: dict[str, Activity] = {
    "p": Activity.PICKING,
    "pick": Activity.PICKING,
    "harvesting": Activity.PICKING,
    "np": Activity.IDLE,
    "not_picking": Activity.IDLE,
    "notpicking": Activity.IDLE,
    "waiting": Activity.IDLE,
    "standing": Activity.IDLE,
    "unload": Activity.UNLOADING,
    "load": Activity.LOADING,
    "transportation": Activity.TRANSPORT,
    "carrying": Activity.TRANSPORT,
    "walk": Activity.WALKING,
}


@dataclass(frozen=True)
class CvatImport:
    """What an XML file holds, already converted to per-picker labels."""

    width: int
    height: int
    n_frames: int
    pickers: tuple[PickerLabels, ...]
    task_name: str


def _normalise(value: str) -> str:
    return "_".join(value.strip().lower().replace("-", " ").split())


def _activity_lookup(user_map: Mapping[str, str] | None, where: str):
    table: dict[str, Activity] = {a.value: a for a in Activity}
    table.update(CVAT_ACTIVITY_ALIASES)
    for key, name in (user_map or {}).items():
        try:
            table[_normalise(key)] = Activity.parse(name)
        except ValueError as exc:
            raise DatasetError(f"{where}: activity mapping {key!r}: {exc}") from None

    def lookup(value: str) -> Activity:
        key = _normalise(value)
        if key not in table:
            allowed = ", ".join(sorted(table))
            raise DatasetError(f"{where}: unknown activity value {value!r} (known: {allowed}; or pass a mapping)")
        return table[key]

    return lookup


def _int(elem: ET.Element, name: str, where: str) -> int:
    text = elem.findtext(name)
    try:
        return int(text) if text is not None else -1
    except ValueError:
        raise DatasetError(f"{where}: <{name}> must be an integer, got {text!r}") from None


def _task_meta(root: ET.Element, where: str) -> tuple[int, int, int, str]:
    meta = root.find("meta")
    task = None if meta is None else meta.find("task")
    if task is None and meta is not None:
        task = meta.find("job")
    if task is None:
        raise DatasetError(f"{where}: no <meta><task> (or <job>) element: not a CVAT for video export")
    size = _int(task, "size", where)
    if size <= 0:
        start, stop = _int(task, "start_frame", where), _int(task, "stop_frame", where)
        size = stop - start + 1 if stop >= start >= 0 else -1
    orig = task.find("original_size")
    if orig is None and meta is not None:
        orig = meta.find("original_size")
    if size <= 0 or orig is None:
        raise DatasetError(f"{where}: task meta lacks <size> or <original_size>")
    width, height = _int(orig, "width", where), _int(orig, "height", where)
    if width <= 0 or height <= 0:
        raise DatasetError(f"{where}: <original_size> must give positive width and height")
    return size, width, height, task.findtext("name") or ""


def _float_attr(box: ET.Element, name: str, where: str) -> float:
    try:
        value = float(box.attrib[name])
    except (KeyError, ValueError):
        raise DatasetError(f"{where}: <box> needs a numeric {name}= attribute") from None
    if not math.isfinite(value):
        raise DatasetError(f"{where}: <box> {name}={box.attrib[name]!r} is not a finite number")
    return value


def _track_labels(track, n_frames, width, height, activity_of, attribute, where) -> PickerLabels:
    keys = []
    for box in track.findall("box"):
        frame = int(_float_attr(box, "frame", where))
        if not 0 <= frame < n_frames:
            raise DatasetError(f"{where}: box at frame {frame} is outside the task's {n_frames} frames")
        coords = np.array([_float_attr(box, k, where) for k in ("xtl", "ytl", "xbr", "ybr")], dtype=np.float64)
        outside = box.attrib.get("outside", "0") == "1"
        value = next((a.text or "" for a in box.findall("attribute") if a.attrib.get("name") == attribute), None)
        if value is None and track.attrib.get("label"):
            try:
                value = activity_of(track.attrib["label"]).value
            except DatasetError:
                value = None
        activity = activity_of(value) if value is not None and value.strip() else None
        keys.append((frame, coords, outside, activity))
    if not keys:
        raise DatasetError(f"{where}: track has no <box> elements (only box tracks are imported)")
    keys.sort(key=lambda k: k[0])
    if len({k[0] for k in keys}) != len(keys):
        raise DatasetError(f"{where}: track lists the same frame twice")
    boxes = np.full((n_frames, 4), np.nan, dtype=np.float64)
    codes = np.full(n_frames, -1, dtype=np.int64)
    for i, (frame, coords, outside, activity) in enumerate(keys):
        if outside:
            continue
        nxt = keys[i + 1] if i + 1 < len(keys) else None
        end = nxt[0] if nxt is not None else n_frames
        span = np.arange(frame, end)
        if nxt is not None and not nxt[2]:  # next listed box visible: interpolate towards it
            t = ((span - frame) / (nxt[0] - frame))[:, None]
            boxes[span] = (1 - t) * coords + t * nxt[1]
        else:
            boxes[span] = coords
        if activity is not None:
            codes[span] = ACTIVITY_CODES[activity]
    visible = ~np.isnan(boxes[:, 0])
    boxes[visible, 0::2] = np.clip(boxes[visible, 0::2], 0, width)
    boxes[visible, 1::2] = np.clip(boxes[visible, 1::2], 0, height)
    flipped = visible & ((boxes[:, 0] > boxes[:, 2]) | (boxes[:, 1] > boxes[:, 3]))
    if flipped.any():
        raise DatasetError(f"{where}: box at frame {int(np.flatnonzero(flipped)[0])} has xtl > xbr or ytl > ybr")
    try:
        track_id = int(track.attrib.get("id", ""))
    except ValueError:
        raise DatasetError(f"{where}: <track> needs an integer id=") from None
    return PickerLabels(track_id, tuple(frames_to_segments(codes)), boxes.astype(np.float32))


def parse_cvat_xml(
    xml_path: str | Path,
    *,
    activity_attribute: str = "activity",
    activity_map: Mapping[str, str] | None = None,
    track_labels: tuple[str, ...] | None = None,
) -> CvatImport:
    """Read a "CVAT for video 1.1" XML file into per-picker labels (``track_labels`` filters by label)."""
    xml_path = Path(xml_path)
    where = str(xml_path)
    if not xml_path.is_file():
        raise DatasetError(f"{where}: CVAT XML file is missing")
    try:
        root = ET.parse(xml_path).getroot()
    except ET.ParseError as exc:
        raise DatasetError(f"{where}: not well-formed XML ({exc})") from None
    if root.tag != "annotations":
        raise DatasetError(f"{where}: root element is <{root.tag}>, expected <annotations>")
    if root.find("image") is not None:
        raise DatasetError(f"{where}: this is a 'CVAT for images' export; export as 'CVAT for video 1.1'")
    n_frames, width, height, name = _task_meta(root, where)
    activity_of = _activity_lookup(activity_map, where)
    pickers = []
    for track in root.findall("track"):
        if track_labels is not None and track.attrib.get("label") not in track_labels:
            continue
        here = f"{where}: track {track.attrib.get('id', '?')}"
        pickers.append(_track_labels(track, n_frames, width, height, activity_of, activity_attribute, here))
    if not pickers:
        raise DatasetError(f"{where}: no box tracks to import")
    return CvatImport(width, height, n_frames, tuple(pickers), name)


def import_cvat(
    xml_path: str | Path,
    video_path: str | Path,
    out_dir: str | Path,
    *,
    fps: float | None = None,
    activity_attribute: str = "activity",
    activity_map: Mapping[str, str] | None = None,
    track_labels: tuple[str, ...] | None = None,
) -> Path:
    """Convert a CVAT export plus its video into a labelled-video directory (video copied, no masks)."""
    parsed = parse_cvat_xml(
        xml_path, activity_attribute=activity_attribute, activity_map=activity_map, track_labels=track_labels
    )
    video_path = Path(video_path)
    width, height, count = probe_video(video_path)
    if (width, height) != (parsed.width, parsed.height):
        raise DatasetError(
            f"{video_path}: frames are {width}x{height}, the CVAT task says {parsed.width}x{parsed.height}"
        )
    if count != parsed.n_frames:
        raise DatasetError(f"{video_path}: video has {count} frames, the CVAT task has {parsed.n_frames}")
    if fps is None:
        cap = cv2.VideoCapture(str(video_path))
        fps = float(cap.get(cv2.CAP_PROP_FPS)) or 10.0
        cap.release()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    video_file = "video" + video_path.suffix.lower()
    target = out_dir / video_file
    if target.resolve() != video_path.resolve():
        tmp = out_dir / f".video-import{video_path.suffix.lower()}"
        shutil.copyfile(video_path, tmp)
        tmp.replace(target)
    labels = VideoLabels(
        schema_version=SCHEMA_VERSION,
        fps=float(fps),
        width=width,
        height=height,
        n_frames=count,
        pickers=parsed.pickers,
        source="cvat",
        video_file=video_file,
        masks_file=None,
        meta={"cvat_xml": Path(xml_path).name, "cvat_task": parsed.task_name, "original_video": video_path.name},
    )
    write_labels(out_dir, labels)
    return out_dir
