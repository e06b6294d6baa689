"""The main benchmark and the perception sweep, end to end on the tiny clip library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.benchmark import BenchmarkSpec, paired_rows, perception_rates, run_benchmark, write_outputs
from agents.evaluation import paired_difference
from agents.sweep import SweepSpec, parse_grid, run_sweep, write_sweep
from harvestsim.cli import main
from harvestsim.errors import UserInputError


def test_benchmark_end_to_end_and_resume(tiny_library, tmp_path: Path) -> None:
    root, name, *_ = tiny_library
    rates = perception_rates(name, str(root))
    assert 0 <= rates["sensitivity"] <= 1 and 0 <= rates["persistence"] < 1
    spec = BenchmarkSpec(
        name="t",
        scenario="paper",
        agents=("bfl:nearest", "no-robots"),
        seeds=2,
        episode_s=300.0,
        library=name,
        cache_dir=str(root),
        ladder=(0.8,),
    )
    out = tmp_path / "run"
    rows = run_benchmark(spec, out, rates, progress=False)
    paths = write_outputs(spec, rows, rates, out)
    journal = (out / "episodes.jsonl").read_text().splitlines()
    assert len(journal) == (2 * 3 + 1) * 2  # 2 agents x 3 sources + 1 ladder row, 2 seeds each
    again = run_benchmark(spec, out, rates, progress=False)
    assert (out / "episodes.jsonl").read_text().splitlines() == journal  # resumed: nothing re-run
    assert [e["metrics"] for _, eps in again for e in eps] == [e["metrics"] for _, eps in rows for e in eps]
    report = paths["report"].read_text()
    assert "confusion@replay" in report and "latency_cdf.png" in report
    bfl = next(line for line in report.splitlines() if line.startswith("bfl:nearest") and " oracle " in line)
    header = next(line for line in report.splitlines() if line.startswith("agent"))
    util = bfl[header.index("robot util."):].split()[0]  # the share of the shift the robots were busy
    assert "robot util." in header and 0.0 < float(util) <= 1.0
    for key in ("cdf", "accuracy"):
        assert paths[key].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads(paths["json"].read_text())
    assert {s["obs"] for s in summary} == {"oracle", "replay", "confusion@replay", "confusion 0.8"}
    # the paired table: bfl:nearest against no-robots seed by seed, recomputed here from the journal
    lat = {(c.agent, c.label): [e["metrics"]["latency_mean_s"] for e in eps] for c, eps in rows if not c.ladder}
    paired = {r["obs"]: r for r in paired_rows(rows)}
    assert set(paired) == {"oracle", "replay", "confusion@replay"}  # no-robots is the reference, not a row
    for obs, r in paired.items():
        diffs = [a - b for a, b in zip(lat[("bfl:nearest", obs)], lat[("no-robots", obs)], strict=True)]
        assert r["agent"] == "bfl:nearest" and r["seeds"] == 2
        assert r["vs_no_robots_s"] == pytest.approx(sum(diffs) / 2)
        assert r["faster"] == sum(d < 0 for d in diffs)
    ratio = sum(lat[("bfl:nearest", "replay")]) / sum(lat[("bfl:nearest", "oracle")])
    assert paired["replay"]["over_oracle_obs"] == pytest.approx(ratio)
    assert "Against `no-robots`" in report and paths["paired"].read_text().startswith("agent,obs,latency_s")


def test_paired_difference_drops_nan_pairs_and_counts_wins() -> None:
    d = paired_difference(np.array([1.0, 2.0, 3.0, np.nan, 9.0]), np.array([2.0, 2.0, 5.0, 1.0, 4.0]))
    assert d["n"] == 4 and d["mean"] == pytest.approx((-1 + 0 - 2 + 5) / 4) and d["lower"] == 2
    assert 0 < d["wilcoxon_p"] <= 1
    same = paired_difference(np.ones(3), np.ones(3))
    assert same["mean"] == 0 and same["wilcoxon_p"] == 1.0 and same["lower"] == 0


def test_sweep_writes_grid_and_heatmap(tmp_path: Path) -> None:
    spec = SweepSpec(
        agent="bfl", scenario="paper", sensitivities=(0.6, 1.0), specificities=(0.6, 1.0), seeds=1, episode_s=600.0
    )
    result = run_sweep(spec, progress=False)
    assert result.latency.shape == (2, 2)
    # perfect perception dispatches no more falsely than poor specificity does
    assert result.false_dispatches[1, 1] <= result.false_dispatches[1, 0]
    paths = write_sweep(result, tmp_path, {"sensitivity": 0.8, "specificity": 0.7})
    assert paths["png"].read_bytes()[:4] == b"\x89PNG" and len(paths["csv"].read_text().splitlines()) == 5


def test_grid_parsing() -> None:
    assert parse_grid("0.5:1.0:0.25", "sensitivity") == (0.5, 0.75, 1.0)
    assert parse_grid("0.7,0.9", "specificity") == (0.7, 0.9)
    with pytest.raises(UserInputError, match="--sensitivity"):
        parse_grid("a:b", "sensitivity")
    with pytest.raises(UserInputError, match=r"\[0, 1\]"):
        parse_grid("0.5:1.5:0.5", "specificity")


def test_benchmark_cli_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["benchmark", "--sources", "vision", "--no-progress"]) == 2
    assert "allowed oracle, replay, confusion" in capsys.readouterr().err
    assert main(["benchmark", "--only", "--no-progress"]) == 2
    assert main(["sweep-perception", "--sensitivity", "2:3:1", "--no-progress"]) == 2
