"""Issue 13, property tests: any generated input to a parser (labels.json, CVAT XML, CLI numbers) gives a valid
result or the project's own error type (harvestsim.errors.*), never another exception; plus the smaller cases."""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harvestsim.cli import options
from harvestsim.dataset.cvat import parse_cvat_xml
from harvestsim.dataset.schema import labels_from_json
from harvestsim.errors import DatasetError, UserInputError
from tests.harvestsim.test_dataset_cvat import XML

FAST = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
_json = st.recursive(st.none() | st.booleans() | st.integers(-3, 200) | st.floats(allow_nan=True) | st.text(max_size=5),
                     lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
                     max_leaves=10)

GOOD_LABELS = {
    "schema": "harvestsim-labelled-video", "schema_version": 1, "fps": 10.0, "width": 160, "height": 120,
    "n_frames": 3, "source": "real", "video": "video.mp4", "masks": None,
    "pickers": [{"track_id": 0, "segments": [{"start": 0, "end": 3, "activity": "picking"}],
                 "boxes": [[1, 2, 30, 40], None, [2, 2, 31, 41]]}],
}


def test_the_reference_labels_parse() -> None:
    from harvestsim.dataset.schema import SCHEMA_NAME, SCHEMA_VERSION

    body = {**GOOD_LABELS, "schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION}
    assert labels_from_json(body).pickers[0].visible().tolist() == [True, False, True]


@FAST
@given(path=st.sampled_from([("fps",), ("width",), ("n_frames",), ("pickers",), ("pickers", 0, "boxes"),
                             ("pickers", 0, "boxes", 1), ("pickers", 0, "segments", 0, "end"),
                             ("pickers", 0, "segments", 0, "activity"), ("pickers", 0, "track_id"), ("masks",)]),
       value=_json)
def test_labels_json_field_values_parse_or_raise_dataset_error(path: tuple, value: object) -> None:
    from harvestsim.dataset.schema import SCHEMA_NAME, SCHEMA_VERSION

    body = copy.deepcopy({**GOOD_LABELS, "schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION})
    node = body
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    try:
        labels = labels_from_json(body)
    except UserInputError:
        return
    assert labels.n_frames >= 1 and all(p.boxes.shape == (labels.n_frames, 4) for p in labels.pickers)


@FAST
@given(body=_json)
def test_any_labels_json_document_parses_or_raises_dataset_error(body: object) -> None:
    with contextlib.suppress(UserInputError):
        labels_from_json(body)


def test_labels_without_boxes_are_refused() -> None:
    from harvestsim.dataset.schema import SCHEMA_NAME, SCHEMA_VERSION

    body = copy.deepcopy({**GOOD_LABELS, "schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION})
    del body["pickers"][0]["boxes"]
    with pytest.raises(DatasetError, match="boxes"):
        labels_from_json(body)


_attr_value = st.text(alphabet="0123456789.-eEnaif x", max_size=6)


@FAST
@given(data=st.data())
def test_cvat_xml_with_mutated_attributes_parses_or_raises_dataset_error(tmp_path: Path, data) -> None:
    text = XML
    for name in data.draw(st.lists(st.sampled_from(["xtl", "ybr", "frame", "outside", "keyframe"]), max_size=3)):
        old = f'{name}="'
        i = text.find(old)
        j = text.index('"', i + len(old))
        text = text[: i + len(old)] + data.draw(_attr_value) + text[j:]
    for tag in data.draw(st.lists(st.sampled_from(["size", "width", "stop_frame", "start_frame"]), max_size=2)):
        i = text.index(f"<{tag}>") + len(tag) + 2
        j = text.index(f"</{tag}>")
        text = text[:i] + data.draw(_attr_value) + text[j:]
    if data.draw(st.booleans()):
        cut = data.draw(st.integers(0, len(text)))
        text = text[:cut]
    path = tmp_path / "a.xml"
    path.write_text(text)
    with contextlib.suppress(UserInputError):
        parse_cvat_xml(path)


@pytest.mark.parametrize(("name", "value"), [("frame", "nan"), ("frame", "inf"), ("xtl", "nan"), ("ybr", "-inf")])
def test_cvat_box_attributes_must_be_finite(tmp_path: Path, name: str, value: str) -> None:
    """Found by the property test above: frame="nan" used to raise a bare ValueError from int()."""
    old = f'{name}="'
    i = XML.index(old)
    j = XML.index('"', i + len(old))
    path = tmp_path / "a.xml"
    path.write_text(XML[: i + len(old)] + value + XML[j:])
    with pytest.raises(DatasetError, match=f"{name}=.*not a finite number"):
        parse_cvat_xml(path)


@FAST
@given(text=st.text(max_size=8) | st.floats(allow_nan=True).map(repr) | st.integers(-10**20, 10**20).map(str))
def test_cli_number_types_return_a_valid_number_or_an_argparse_error(text: str) -> None:
    checks = {options.non_negative_int: lambda v: isinstance(v, int) and v >= 0,
              options.positive_int: lambda v: isinstance(v, int) and v >= 1,
              options.positive_float: lambda v: math.isfinite(v) and v > 0,
              options.non_negative_float: lambda v: math.isfinite(v) and v >= 0,
              options.probability: lambda v: 0 <= v <= 1,
              options.finite_float: math.isfinite}
    for parse, valid in checks.items():
        try:
            value = parse(text)
        except argparse.ArgumentTypeError:
            continue
        assert valid(value), (parse.__name__, text, value)


def test_a_grayscale_background_plate_is_refused(tmp_path: Path) -> None:
    from harvestsim.dataset import load_video
    from tests.perception.conftest import write_toy_video

    video = write_toy_video(tmp_path / "toy", n_frames=4)
    colour = cv2.imread(str(video / "background.png"))
    cv2.imwrite(str(video / "background.png"), cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY))
    with pytest.raises(DatasetError, match="grayscale"):
        load_video(video).background()
    cv2.imwrite(str(video / "background.png"), cv2.cvtColor(colour, cv2.COLOR_BGR2BGRA))  # alpha: dropped
    assert np.array_equal(load_video(video).background(), colour)


def test_a_broken_video_is_one_line_without_ffmpeg_chatter(tmp_path: Path) -> None:
    from tests.perception.conftest import write_toy_video

    video = write_toy_video(tmp_path / "toy", n_frames=4)
    mp4 = next(video.glob("video.*"))
    mp4.write_bytes(mp4.read_bytes()[: mp4.stat().st_size // 3])  # truncated: FFmpeg complains about it
    proc = subprocess.run([sys.executable, "-m", "harvestsim", "perceive", str(video), "--detector", "oracle",
                           "--out", str(tmp_path / "out"), "--no-progress"], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(mp4.name) in lines[0], proc.stderr


def test_strict_json_for_everything_perceive_writes(tmp_path: Path) -> None:
    """An all-NP clip has no positives: its TPR is NaN, which metrics.json must write as null (strict JSON)."""
    from harvestsim.cli import main
    from tests.perception.conftest import write_toy_video

    video = write_toy_video(tmp_path / "toy", n_frames=6)
    labels = json.loads((video / "labels.json").read_text())
    for p in labels["pickers"]:
        p["segments"] = [{"start": 0, "end": 6, "activity": "walking"}]
    (video / "labels.json").write_text(json.dumps(labels))
    from perception.calibration import fit_calibration

    cal = fit_calibration(np.random.default_rng(0).normal(size=(40, 4)), "normalised").save(tmp_path / "cal.json")
    assert main(["perceive", str(video), "--detector", "oracle", "--classifier", "paper", "--calibration", str(cal),
                 "--out", str(tmp_path / "out"), "--no-video", "--no-progress"]) == 0

    def refuse(constant: str) -> None:
        pytest.fail(f"{constant} is not strict JSON")

    written = sorted((tmp_path / "out").glob("*.json"))
    assert "metrics.json" in [p.name for p in written]
    for path in written:
        json.loads(path.read_text(), parse_constant=refuse)
