"""Issue 13: bad input gives one clear line and exit 2, before any long work — never a traceback, a silent wrong
result or lost work. One table row per class of mistake, run in-process through ``harvestsim.cli.main``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from harvestsim.cli import main

EVAL = ["evaluate", "--agent", "bfl", "--obs", "oracle", "--episodes", "1", "--shift-minutes", "1", "--no-progress"]
SWEEP_P = ["sweep-perception", "--seeds", "1", "--shift-minutes", "1", "--sensitivity", "0.9", "--specificity", "0.9",
           "--no-progress"]
SWEEP_R = ["sweep-robots", "--robots", "1", "--agents", "bfl", "--seeds", "1", "--shift-minutes", "1", "--no-progress"]
BENCH = ["benchmark", "--agent", "bfl", "--only", "--sources", "oracle", "--seeds", "1", "--shift-minutes", "1",
         "--no-ladder", "--no-progress"]
GEN = ["generate", "--preset", "paper", "--videos-per-dataset", "1", "--frames", "10", "10", "--width", "64",
       "--height", "48", "--no-progress"]
TRAIN = ["train", "--algo", "ppo", "--obs", "oracle", "--timesteps", "8", "--n-steps", "8", "--batch-size", "8",
         "--shift-minutes", "1", "--no-progress"]


@pytest.fixture(scope="module")
def places(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A plain file, a folder that cannot be created (it would sit under that file), a tiny labelled video."""
    from tests.perception.conftest import write_toy_video

    base = tmp_path_factory.mktemp("bad")
    afile = base / "a_file.txt"
    afile.write_text("not a folder\n")
    video = write_toy_video(base / "data" / "toy", n_frames=4)
    (base / "a_dir").mkdir()
    import numpy as np

    from perception.calibration import fit_calibration

    body = fit_calibration(np.random.default_rng(0).normal(size=(40, 4)), "normalised").to_dict()
    body["attributes"][0]["p_below"] = "yes"
    (base / "bad_cal.json").write_text(json.dumps(body))
    return {"badcal": base / "bad_cal.json",
            "file": afile, "unwritable": afile / "sub", "dir": base / "a_dir", "video": video, "data": video.parent,
            "base": base}


# (id, argv with {placeholders}) — every command that writes --out, with an existing file, an unwritable folder or
# a folder where a file is wanted; then bad numbers; then names that are not plain.
CASES = [
    ("evaluate-out-file", [*EVAL, "--out", "{file}"]),
    ("evaluate-out-unwritable", [*EVAL, "--out", "{unwritable}"]),
    ("perceive-out-file", ["perceive", "{video}", "--detector", "oracle", "--out", "{file}", "--no-progress"]),
    ("generate-out-file", [*GEN, "--out", "{file}"]),
    ("benchmark-out-file", [*BENCH, "--out", "{file}"]),
    ("sweep-perception-out-file", [*SWEEP_P, "--out", "{file}"]),
    ("sweep-robots-out-file", [*SWEEP_R, "--out", "{file}"]),
    ("calibrate-out-dir", ["calibrate", "{data}", "--detector", "oracle", "--out", "{dir}", "--no-progress"]),
    ("calibrate-out-unwritable", ["calibrate", "{data}", "--detector", "oracle", "--out", "{unwritable}/c.json"]),
    ("library-build-cache-unwritable", ["library", "build", "--videos", "{data}", "--library", "x",
                                        "--cache-dir", "{unwritable}", "--no-progress"]),
    ("train-out-file", [*TRAIN, "--out", "{file}"]),
    ("activity-train-out-dir", ["activity", "train", "--out", "{dir}", "--sessions", "1", "--no-progress"]),
    ("evaluate-seed-negative", [*EVAL, "--seed", "-5"]),
    ("benchmark-seed-negative", [*BENCH, "--seed", "-1"]),
    ("sweep-perception-seed-negative", [*SWEEP_P, "--seed", "-1"]),
    ("sweep-robots-seed-negative", [*SWEEP_R, "--seed", "-1"]),
    ("generate-seed-negative", [*GEN, "--out", "{dir}", "--seed", "-5"]),
    ("calibrate-seed-negative", ["calibrate", "{data}", "--out", "{dir}/c.json", "--seed", "-1"]),
    ("train-seed-negative", [*TRAIN, "--out", "{dir}", "--seed", "-1"]),
    ("evaluate-episodes-zero", [*EVAL, "--episodes", "0"]),
    ("evaluate-shift-nan", [*EVAL, "--shift-minutes", "nan"]),
    ("evaluate-decision-inf", [*EVAL, "--decision-interval", "inf"]),
    ("evaluate-sensitivity-2", [*EVAL, "--obs", "confusion", "--sensitivity", "2"]),
    ("generate-frames-too-few", [*GEN, "--out", "{dir}", "--frames", "2", "2"]),
    ("generate-fps-text", [*GEN, "--out", "{dir}", "--fps", "ten"]),
    ("library-name-traversal", ["library", "build", "--videos", "{data}", "--library", "../../evil", "--no-progress"]),
    ("library-name-empty", ["library", "build", "--videos", "{data}", "--library", "", "--no-progress"]),
    ("library-name-slash", ["library", "build", "--videos", "{data}", "--library", "a/b", "--no-progress"]),
    ("evaluate-library-traversal", [*EVAL[:4], "replay", "--library", "../x", "--episodes", "1"]),
    ("benchmark-name-traversal", [*BENCH, "--name", "../up"]),
    ("benchmark-camera-spacing-too-close", [*BENCH, "--sources", "replay", "--camera-spacing", "1"]),
    ("benchmark-camera-spacing-without-replay", [*BENCH, "--sources", "oracle", "--camera-spacing", "10"]),
    ("train-camera-spacing-without-replay", [*TRAIN, "--out", "{dir}", "--obs", "oracle", "--camera-spacing", "10"]),
    ("sweep-robots-camera-spacing-zero", [*SWEEP_R, "--obs", "replay", "--camera-spacing", "0"]),
    ("perceive-calibration-p-below-yes", ["perceive", "{video}", "--classifier", "paper", "--calibration",
                                          "{badcal}", "--out", "{dir}"]),
    ("library-build-calibration-p-below-yes", ["library", "build", "--videos", "{data}", "--library", "x",
                                               "--calibration", "{badcal}", "--classifier", "paper"]),
    ("perceive-weights-background", ["perceive", "{video}", "--weights", "synthetic", "--out", "{dir}"]),
]


@pytest.mark.parametrize("argv", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], places: dict[str, Path], capsys) -> None:
    args = [a.format(**{k: str(v) for k, v in places.items()}) for a in argv]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert not (places["base"] / "evil.json").exists() and not (places["base"] / "up").exists()


def test_generate_refuses_a_non_empty_folder_and_overwrite_clears_only_its_own(tmp_path: Path, capsys) -> None:
    out = tmp_path / "ds"
    assert main([*GEN, "--out", str(out), "--seed", "1"]) == 0
    before = sorted(p.name for p in (out / "mixed").iterdir())
    (out / "notes.txt").write_text("mine\n")
    capsys.readouterr()
    assert main([*GEN, "--out", str(out)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    (out / "mixed" / "old_clip").mkdir()
    (out / "mixed" / "old_clip" / "labels.json").write_text("{}")
    assert main([*GEN, "--out", str(out), "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine\n"  # not generate's: kept
    assert sorted(p.name for p in (out / "mixed").iterdir()) == before  # the stale clip is gone
    listed = {row["video"] for row in json.loads((out / "summary.json").read_text())}
    on_disk = {p.name for p in out.glob("*/*") if (p / "labels.json").exists()}
    assert on_disk == listed


def test_default_output_folders_are_plain_names() -> None:
    from harvestsim.errors import UserInputError
    from harvestsim.names import agent_slug, check_plain_name, slug

    assert agent_slug("bfl") == "bfl"
    assert agent_slug("ppo:/some/dir/model.zip") == "ppo-dir"
    assert agent_slug("ppo:model.zip") == "ppo-model"
    assert "/" not in agent_slug("dqn:../../a b/../model.zip")
    assert slug("../../") == "run"
    for bad in ("", "../../evil", "a/b", ".hidden", "..", "a\\b", "-x", 3):
        with pytest.raises(UserInputError):
            check_plain_name(bad, "--library")
    assert check_plain_name("tiny_v2.1", "--library") == "tiny_v2.1"


def test_library_names_are_checked_where_they_become_paths(tmp_path: Path) -> None:
    from harvestsim.errors import UserInputError
    from perception.library import calibration_path, manifest_path

    for bad in ("../../evil", "", "a/b"):
        for path_of in (manifest_path, calibration_path):
            with pytest.raises(UserInputError, match="plain name"):
                path_of(tmp_path, bad)
    assert manifest_path(tmp_path, "tiny").name == "tiny.json"


def test_strict_json_writer_turns_nan_into_null(tmp_path: Path) -> None:
    import numpy as np

    from harvestsim.atomic import atomic_write_json
    from harvestsim.dataset.writer import write_json_atomic

    obj = {"tpr": math.nan, "inf": [math.inf, -math.inf], "np": np.float32("nan"), "arr": np.array([1.0, np.nan]),
           "n": np.int64(3), "t": (1, 2)}
    for writer in (atomic_write_json, write_json_atomic):
        text = writer(tmp_path / "x.json", obj).read_text()
        assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict {c}")) == {
            "tpr": None, "inf": [None, None], "np": None, "arr": [1.0, None], "n": 3, "t": [1, 2]}


def test_calibrating_on_one_video_says_why_the_rule_is_midpoint(tmp_path: Path, capsys) -> None:
    from tests.perception.conftest import write_toy_video

    write_toy_video(tmp_path / "one" / "toy", n_frames=16)
    assert main(["calibrate", str(tmp_path / "one"), "--detector", "oracle", "--out", str(tmp_path / "c.json"),
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "nan%" not in out and "not measurable" in out and "-> midpoint" in out
