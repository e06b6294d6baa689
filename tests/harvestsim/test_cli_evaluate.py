"""`harvestsim evaluate` end to end: table, CSV/JSON outputs, one-line errors with exit code 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from harvestsim.cli import main


def test_evaluate_writes_table_csv_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    rc = main(["evaluate", "--agent", "bfl:lexicographical", "--scenario", "paper", "--obs", "confusion",
               "--sensitivity", "0.8", "--episodes", "2", "--shift-minutes", "10", "--no-progress", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "latency mean s" in printed and "bfl:lexicographical" in printed and "±" in printed
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert [int(r["seed"]) for r in rows] == [0, 1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary[0]["obs_kwargs"] == {"sensitivity": 0.8}
    assert summary[0]["metrics"]["picker_efficiency"]["n"] == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agent", "genius"], "unknown agent 'genius'"),
        (["--scenario", "mars"], "unknown scenario preset 'mars'"),
        (["--obs", "oracle", "--specificity", "0.5"], "applies only to --obs confusion"),
        (["--obs", "confusion", "--sensitivity", "1.2"], "--sensitivity: must be in [0, 1]"),
        (["--obs", "vision"], "unknown observation source 'vision'"),
        (["--episodes", "0"], "--episodes: must be >= 1"),
        (["--episodes", "many"], "--episodes: expected an integer"),
        (["--shift-minutes", "-1"], "--shift-minutes: must be > 0"),
        (["--obs", "oracle", "--camera-spacing", "10"], "--camera-spacing applies only to a source that replays"),
        (["--obs", "replay", "--camera-spacing", "1"], "replay camera_spacing_m = 1.0 must be"),
        (["--obs", "replay", "--camera-spacing", "near"], "--camera-spacing: expected a number"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args: list[str], message: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "harvestsim", "evaluate", *args, "--no-progress"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert message in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_camera_spacing_reaches_the_replay_source(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--camera-spacing`` is a replay setting: saved with the run, and it changes which library frames are shown
    (closer cameras see more pickers in the near band, so the shipped library's episode differs). On an empty cache
    the shipped streams serve: nothing is built."""
    cache = tmp_path / "cache"
    base = ["evaluate", "--agent", "bfl", "--obs", "replay", "--episodes", "1", "--shift-minutes", "10",
            "--no-progress", "--cache-dir", str(cache)]
    runs = {}
    for spacing in ("visible", "5", "headland"):
        out = tmp_path / spacing
        assert main([*base, "--camera-spacing", spacing, "--out", str(out)]) == 0
        runs[spacing] = json.loads((out / "summary.json").read_text())[0]
    assert "streams shipped with the package (no build needed)" in capsys.readouterr().out
    assert not (cache / "library").exists() and not (cache / "videos").exists()
    assert "camera_spacing_m" not in runs["visible"]["obs_kwargs"]
    assert runs["5"]["obs_kwargs"]["camera_spacing_m"] == 5.0
    assert runs["headland"]["obs_kwargs"]["camera_spacing_m"] is None
    shown = {k: r["metrics"]["replay_band_fallbacks"]["mean"] for k, r in runs.items()}
    assert shown["headland"] > shown["visible"]  # beyond 25 m the far band runs out of library frames


def test_help_everywhere() -> None:
    for args in (["--help"], ["evaluate", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "harvestsim", *args], capture_output=True, text=True)
        assert proc.returncode == 0 and "usage:" in proc.stdout
