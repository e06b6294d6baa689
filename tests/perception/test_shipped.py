"""The default streams shipped in the package: current for today's code, small, checked, and the fallback of replay."""

from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import harvestsim
from harvestsim.cli import main
from harvestsim.errors import UserInputError
from perception.default_library import DefaultLibrarySpec, default_recipe, shipped_differences, shipped_serves
from perception.library import (
    build_library,
    library_info,
    library_source,
    load_library,
    load_library_streams,
    shipped_arrays,
    shipped_entries,
)
from perception.shipped import SHIPPED_STREAMS, meta_path, read_meta, read_streams, write_streams


def test_shipped_file_matches_what_the_code_would_build_today() -> None:
    """A change to the default spec, pipeline, render or scenario config (or the calibration format) makes this fail:
    regenerate with `harvestsim library export-default`."""
    assert shipped_differences() == []
    meta = read_meta()
    assert meta["recipe"]["tag"] == DefaultLibrarySpec().tag
    assert meta["recipe"] == default_recipe()
    assert meta["calibration"]["attribute_form"] == meta["pipeline"]["attribute_form"]


def test_shipped_file_is_small_and_holds_only_small_per_frame_arrays() -> None:
    size = SHIPPED_STREAMS.stat().st_size + meta_path(SHIPPED_STREAMS).stat().st_size
    assert size < 80_000 * DefaultLibrarySpec().sessions  # a 5-min session of two pickers is about 57 kB
    meta, videos = read_streams()
    assert len(videos) == len(meta["videos"]) == DefaultLibrarySpec().sessions
    for info, arrays in zip(meta["videos"], videos, strict=True):
        assert {"gt_class", "gt_activity", "fl", "detected"} <= set(arrays) and "attributes" not in arrays
        for a in arrays.values():
            assert a.shape[:2] == (info["frames"], info["pickers"])
            assert a.dtype in (np.int8, np.bool_, np.float16)
    entry = shipped_entries()[0]
    assert entry.fl.dtype == np.int8 and entry.gt_class.shape == (meta["videos"][0]["frames"], 2)
    assert np.isnan(entry.attributes).all()  # the float32 attribute rows are not shipped


def test_replay_uses_the_shipped_streams_from_an_empty_cache(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    assert library_source("default", empty) == "shipped" and library_source("other", empty) == "missing"
    assert shipped_serves(root=empty) and not shipped_serves(DefaultLibrarySpec(detector="oracle"), empty)
    streams = load_library_streams("default", empty)
    acc = streams.accuracy()
    assert acc["frames"] == sum(v["frames"] * v["pickers"] for v in read_meta()["videos"])
    assert 0.0 < acc["sensitivity"] < 1.0 and 0.0 < acc["miss_rate"] < 1.0
    with pytest.raises(UserInputError, match="not built"):  # live perception needs the built library's videos
        load_library("default", empty)
    assert not empty.exists()  # reading the shipped file writes nothing


def test_gym_make_reset_works_on_a_fresh_install() -> None:
    cache = Path(os.environ["HARVESTSIM_CACHE_DIR"])  # the session's empty cache (tests/conftest.py)
    env = gym.make(harvestsim.ENV_ID)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert env.unwrapped.source.name == "replay"
    assert not (cache / "library" / "manifests" / "default.json").exists()


def test_a_built_default_library_wins_over_the_shipped_one(tiny_library, tmp_path: Path) -> None:
    _, _, videos, calibration = tiny_library
    root = tmp_path / "cache"
    report = build_library(videos, calibration, detector="oracle", name="default", root=root, progress=False)
    assert library_source("default", root) == "cache" and not shipped_serves(root=root)
    streams = load_library_streams("default", root)
    assert streams.accuracy()["frames"] == sum(e.n_frames * e.n_pickers for e in report.entries)
    rows = {r["library"]: r for r in library_info(root)}
    assert rows["default"]["source"] == "cache" and rows["default"]["videos"] == 2


def test_streams_file_round_trip_and_corruption(tiny_library, tmp_path: Path) -> None:
    root, name, _, _ = tiny_library
    entries = load_library(name, root)
    videos = [({"key": e.key, "video": "v", "fps": e.fps, "detector": e.detector, "frames": e.n_frames,
                "pickers": e.n_pickers}, shipped_arrays(e)) for e in entries]
    path, meta = write_streams(tmp_path / "s.npz", videos, {"recipe": {"x": float("inf")}})
    assert json.loads(meta.read_text())["recipe"] == {"x": "inf"}  # strict JSON
    back = shipped_entries(path)
    for a, b in zip(entries, back, strict=True):
        for field in ("gt_class", "gt_activity", "fl", "detected"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert np.isnan(b.attributes).all() and b.attributes.shape == a.attributes.shape
    body = json.loads(meta.read_text())
    body["content_sha256"] = "0" * 64
    meta.write_text(json.dumps(body))
    with pytest.raises(UserInputError, match=r"s\.npz: content hash"):
        read_streams(path)


def test_a_stale_record_is_reported(tmp_path: Path) -> None:
    body = read_meta()
    body["recipe"]["pipeline"]["flow"]["winsize"] += 2
    path = tmp_path / "stale.npz"
    path.write_bytes(SHIPPED_STREAMS.read_bytes())
    meta_path(path).write_text(json.dumps(body))
    problems = shipped_differences(path)
    assert any(p.startswith("recipe.pipeline") for p in problems)
    assert main(["library", "export-default", "--check", "--out", str(path)]) == 1


def test_export_default_cli_checks_and_validates(capsys) -> None:
    assert main(["library", "export-default", "--check"]) == 0
    assert "matches the code" in capsys.readouterr().out
    assert main(["library", "export-default", "--out", "streams.txt"]) == 2
    assert "--out" in capsys.readouterr().err


def test_library_info_prints_one_row_per_shipped_session(tmp_path: Path, capsys) -> None:
    assert main(["library", "info", "--cache-dir", str(tmp_path / "empty")]) == 0
    out = capsys.readouterr().out
    table = out.split("default: per video")[1].splitlines()[2:]
    rows = [line.split() for line in table if line.strip()]
    assert len(rows) == DefaultLibrarySpec().sessions == len({r[0] for r in rows})
    for r in rows:  # picker-frames, then percentages (or "–" where a session has none of that sub-activity)
        assert int(r[1]) > 0 and all(v == "–" or 0.0 <= float(v) <= 100.0 for v in r[2:])
    shares = out.split("% of the detected picker-frames per sub-activity")[1].split("default: per video")[0]
    picking = next(line.split() for line in shares.splitlines() if line.startswith("picking"))
    entries = shipped_entries()
    det = np.concatenate([(e.detected & (e.gt_activity == 0)).ravel() for e in entries])
    called_p = np.concatenate([(e.fl == 1).ravel() for e in entries])
    assert int(picking[1]) == det.sum() and float(picking[2]) == round(100 * called_p[det].mean(), 1)
    assert sum(float(v) for v in picking[2:6]) == pytest.approx(100.0, abs=0.3)  # right, undecided, none, wrong
