"""Clip-library cache: hit / miss, corruption rebuild, interrupted-build resume, content keys, info."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harvestsim.errors import UserInputError
from perception.detectors import DetectorSpec
from perception.library import (
    build_library,
    cache_root,
    entry_key,
    library_info,
    load_entry,
    load_library,
)
from perception.pipeline import PipelineConfig


def test_second_build_is_all_hits_and_entries_match(tiny_library, tmp_path: Path) -> None:
    root, name, videos, calibration = tiny_library
    report = build_library(videos, calibration, detector="oracle", name=name, root=root, progress=False)
    assert (report.hits, report.built) == (2, 0)
    entries = load_library(name, root)
    assert [e.key for e in entries] == [e.key for e in report.entries]
    e = entries[0]
    assert e.fl.shape == e.gt_class.shape == (80, 2) and e.attributes.shape == (80, 2, 4)
    assert set(np.unique(e.fl)).issubset({-1, 0, 1})
    assert (e.fl[~e.detected] == -1).all()


def test_corrupt_entry_is_detected_and_rebuilt(tiny_library, tmp_path: Path) -> None:
    _, _, videos, calibration = tiny_library
    root = tmp_path / "cache"
    first = build_library(videos[:1], calibration, detector="oracle", name="one", root=root, progress=False)
    path = root / "library" / "entries" / f"{first.entries[0].key}.npz"
    path.write_bytes(path.read_bytes()[:100])  # a partial write
    assert load_entry(root, first.entries[0].key) is None and not path.exists()
    with pytest.raises(UserInputError, match="missing or corrupt"):
        load_library("one", root)
    again = build_library(videos[:1], calibration, detector="oracle", name="one", root=root, progress=False)
    assert (again.hits, again.built) == (0, 1)
    assert np.array_equal(again.entries[0].fl, first.entries[0].fl)


def test_interrupted_build_resumes_where_it_stopped(tiny_library, tmp_path: Path) -> None:
    from perception.library import _perceive_entry

    _, _, videos, calibration = tiny_library
    root = tmp_path / "cache"
    calls: list[Path] = []

    def flaky(video, key, config, cal):
        calls.append(video)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return _perceive_entry(video, key, config, cal)

    with pytest.raises(KeyboardInterrupt):
        build_library(videos, calibration, detector="oracle", name="r", root=root, progress=False, perceive=flaky)
    resumed = build_library(videos, calibration, detector="oracle", name="r", root=root, progress=False)
    assert (resumed.hits, resumed.built) == (1, 1)
    assert not list((root / "library" / "entries").glob("*.tmp"))


def test_key_changes_with_config_and_content(tiny_library, tmp_path: Path) -> None:
    _, _, videos, calibration = tiny_library
    a = entry_key(videos[0], PipelineConfig(detector="oracle"), calibration)
    assert a == entry_key(videos[0], PipelineConfig(detector="oracle"), calibration)
    assert a != entry_key(videos[0], PipelineConfig(detector="background"), calibration)
    assert a != entry_key(videos[1], PipelineConfig(detector="oracle"), calibration)
    assert a != entry_key(videos[0], PipelineConfig(detector="oracle"), calibration.with_rule("antimode"))


def test_key_hashes_the_weights_file_content(tiny_library, tmp_path: Path) -> None:
    _, _, videos, calibration = tiny_library
    weights = tmp_path / "ckpt.pt"
    weights.write_bytes(b"first training run")
    config = PipelineConfig(detector=DetectorSpec.of("maskrcnn", weights=str(weights)))
    first = entry_key(videos[0], config, calibration)
    weights.write_bytes(b"retrained into the same path")
    assert first != entry_key(videos[0], config, calibration)


def test_info_and_cache_location(tiny_library, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    root, name, *_ = tiny_library
    rows = {r["library"]: r for r in library_info(root)}
    assert rows[name]["videos"] == 2 and rows[name]["frames"] == 160 and 0 <= rows[name]["fl_accuracy"] <= 1
    per_video = rows[name]["per_video"]  # one row per video; pooled over them, the library's own numbers
    assert len(per_video) == 2 and len({v["video"] for v in per_video}) == 2
    assert sum(v["picker_frames"] for v in per_video) == rows[name]["picker_frames"]
    for key in ("detected", "decided"):
        pooled = sum(v[key] * v["picker_frames"] for v in per_video) / rows[name]["picker_frames"]
        assert pooled == pytest.approx(rows[name][key])
    assert 0 < rows[name]["decided"] <= rows[name]["detected"] <= 1  # a decided frame is a detected one
    monkeypatch.setenv("HARVESTSIM_CACHE_DIR", str(tmp_path / "x"))
    assert cache_root() == tmp_path / "x"
    monkeypatch.delenv("HARVESTSIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "harvestsim"
    assert cache_root(tmp_path / "flag") == tmp_path / "flag"


def test_parallel_build_gives_the_same_entries(tiny_library, tmp_path: Path) -> None:
    root0, name, videos, calibration = tiny_library
    serial = load_library(name, root0)
    report = build_library(videos, calibration, detector="oracle", name="p", root=tmp_path / "c", progress=False,
                           jobs=2)
    assert report.built == 2
    for a, b in zip(serial, report.entries, strict=True):
        assert a.key == b.key and np.array_equal(a.fl, b.fl) and np.array_equal(a.attributes, b.attributes,
                                                                                  equal_nan=True)


def test_cli_builds_a_maskrcnn_library_with_the_bundled_weights(tiny_library, tmp_path: Path) -> None:
    from harvestsim.cli import main

    root, _, videos, calibration = tiny_library
    cal = calibration.save(tmp_path / "calibration.json")
    args = ["library", "build", "--videos", str(videos[0].parent), "--calibration", str(cal), "--library", "mr",
            "--cache-dir", str(tmp_path / "cache"), "--detector", "maskrcnn", "--weights", "synthetic",
            "--jobs", "1", "--no-progress"]
    assert main(args) == 0
    entries = load_library("mr", tmp_path / "cache")
    assert len(entries) == 2 and all(e.fl.shape == (80, 2) for e in entries)
    oracle_keys = {e.key for e in load_library("tiny", root)}
    assert oracle_keys.isdisjoint(e.key for e in entries)  # detector + weights file are in the key
