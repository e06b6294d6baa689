"""CVAT "CVAT for video 1.1" import: interpolation, outside frames, activity mapping, errors and the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.cli import main
from harvestsim.dataset import import_cvat, load_video, parse_cvat_xml
from harvestsim.dataset.video_io import VideoFileWriter
from harvestsim.errors import DatasetError

W, H, N = 160, 120, 12

XML = """<?xml version="1.0" encoding="utf-8"?>
<annotations>
  <version>1.1</version>
  <meta>
    <task>
      <id>7</id><name>row 3 pickers</name><size>12</size><mode>interpolation</mode>
      <start_frame>0</start_frame><stop_frame>11</stop_frame>
      <original_size><width>160</width><height>120</height></original_size>
    </task>
  </meta>
  <track id="4" label="person" source="manual">
    <box frame="0" outside="0" occluded="0" keyframe="1" xtl="10.00" ytl="20.00" xbr="40.00" ybr="100.00" z_order="0">
      <attribute name="activity">Picking</attribute>
    </box>
    <box frame="6" outside="0" occluded="1" keyframe="1" xtl="22.00" ytl="26.00" xbr="52.00" ybr="106.00" z_order="0">
      <attribute name="activity">NP</attribute>
    </box>
    <box frame="9" outside="1" occluded="0" keyframe="1" xtl="22.00" ytl="26.00" xbr="52.00" ybr="106.00" z_order="0">
      <attribute name="activity">NP</attribute>
    </box>
  </track>
  <track id="9" label="person" source="manual">
    <box frame="2" outside="0" occluded="0" keyframe="1" xtl="100.5" ytl="30" xbr="150" ybr="125.0" z_order="0">
      <attribute name="activity">transportation</attribute>
    </box>
    <box frame="8" outside="0" occluded="0" keyframe="1" xtl="90" ytl="30" xbr="140" ybr="110" z_order="0">
      <attribute name="activity">Unloading</attribute>
    </box>
  </track>
  <track id="11" label="robot" source="manual">
    <box frame="0" outside="0" occluded="0" keyframe="1" xtl="0" ytl="0" xbr="5" ybr="5" z_order="0"></box>
  </track>
</annotations>
"""


@pytest.fixture()
def video(tmp_path: Path) -> Path:
    writer = VideoFileWriter(tmp_path / "row3.mp4", 10.0, W, H)
    for i in range(N):
        writer.write(np.full((H, W, 3), 10 * i, np.uint8))
    return writer.close()


def _xml(tmp_path: Path, text: str = XML) -> Path:
    path = tmp_path / "annotations.xml"
    path.write_text(text)
    return path


def test_import_round_trip(tmp_path: Path, video: Path) -> None:
    out = import_cvat(_xml(tmp_path), video, tmp_path / "imported", track_labels=("person",))
    loaded = load_video(out)
    lab = loaded.labels
    assert (lab.source, lab.n_frames, lab.width, lab.height, lab.fps) == ("cvat", N, W, H, 10.0)
    assert not loaded.has_masks and len(list(loaded.frames())) == N
    first, second = lab.pickers
    assert first.track_id == 4 and second.track_id == 9
    assert first.segments == (ActivitySegment(0, 6, Activity.PICKING), ActivitySegment(6, 9, Activity.IDLE))
    np.testing.assert_allclose(first.boxes[3], [16, 23, 46, 103])  # halfway between keyframes 0 and 6
    np.testing.assert_allclose(first.boxes[7], [22, 26, 52, 106])  # held after the last visible key
    assert np.isnan(first.boxes[9:]).all()  # outside from frame 9
    assert second.segments == (ActivitySegment(2, 8, Activity.TRANSPORT), ActivitySegment(8, N, Activity.UNLOADING))
    assert np.isnan(second.boxes[:2]).all()
    np.testing.assert_allclose(second.boxes[2], [100.5, 30, 150, 120])  # clipped to the frame
    np.testing.assert_allclose(second.boxes[N - 1], [90, 30, 140, 110])  # persists to the end, as in CVAT
    assert first.class_labels(N).tolist() == [1] * 6 + [0] * 3 + [-1] * 3


def test_user_mapping_overrides_aliases(tmp_path: Path) -> None:
    parsed = parse_cvat_xml(_xml(tmp_path), activity_map={"np": "walking"}, track_labels=("person",))
    assert parsed.pickers[0].segments[1].activity is Activity.WALKING
    assert len(parse_cvat_xml(_xml(tmp_path)).pickers) == 3  # no label filter: the robot track too


def test_unknown_activity_value_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="unknown activity value 'dancing'"):
        parse_cvat_xml(_xml(tmp_path, XML.replace("transportation", "dancing")))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<annotations><image id='0'/><meta><task/></meta></annotations>", "CVAT for images"),
        ("<annotations", "not well-formed XML"),
        ("<annotations><meta></meta></annotations>", "no <meta><task>"),
        (XML.replace('frame="8"', 'frame="30"'), "outside the task's 12 frames"),
        (XML.replace('xtl="90"', 'xtl="190"'), "xtl > xbr"),
    ],
    ids=["images-export", "broken-xml", "no-task", "frame-range", "flipped-box"],
)
def test_bad_xml(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(DatasetError, match=message):
        parse_cvat_xml(_xml(tmp_path, text))


def test_video_must_match_the_task(tmp_path: Path) -> None:
    writer = VideoFileWriter(tmp_path / "short.mp4", 10.0, W, H)
    for _ in range(N - 4):
        writer.write(np.zeros((H, W, 3), np.uint8))
    short = writer.close()
    with pytest.raises(DatasetError, match="video has 8 frames, the CVAT task has 12"):
        import_cvat(_xml(tmp_path), short, tmp_path / "out")


def test_cli_import(tmp_path: Path, video: Path, capsys) -> None:
    out = tmp_path / "cli"
    code = main(["import-cvat", str(_xml(tmp_path)), str(video), "--out", str(out), "--label", "person",
                 "--map", "np=loading", "--fps", "5"])
    assert code == 0 and "imported 2 tracks" in capsys.readouterr().out
    lab = load_video(out).labels
    assert lab.fps == 5.0 and lab.pickers[0].segments[1].activity is Activity.LOADING
    assert main(["import-cvat", str(tmp_path / "missing.xml"), str(video), "--out", str(out)]) == 2
