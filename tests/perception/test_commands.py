"""The perceive / calibrate / reproduce-paper commands on tiny real files (no mocks)."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from harvestsim.cli import main
from perception.calibration import load_calibration
from perception.paper import reproduce_paper
from perception.pipeline import PipelineConfig


@pytest.fixture
def toy_dataset(tmp_path: Path, make_toy_video) -> Path:
    root = tmp_path / "ds"
    for i in range(2):
        make_toy_video(root / f"v{i}", n_frames=14, seed=i)
    return root


def test_calibrate_then_perceive(toy_dataset: Path, tmp_path: Path, capsys) -> None:
    cal_path = tmp_path / "cal.json"
    assert main(["calibrate", str(toy_dataset), "--out", str(cal_path), "--detector", "oracle", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "Table I" in printed and "Table II" in printed
    assert load_calibration(cal_path).form == "normalised"
    out = tmp_path / "out"
    rc = main(["perceive", str(toy_dataset / "v0"), "--calibration", str(cal_path), "--out", str(out),
               "--detector", "oracle", "--no-progress"])
    assert rc == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["positive_class"] == "picking" and metrics["fl"]["n"] > 0
    lines = (out / "features.csv").read_text().splitlines()
    assert lines[0].startswith("frame,track_id,picker") and len(lines) == 1 + 2 * 14
    cap = cv2.VideoCapture(str(out / "annotated.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 14
    cap.release()


def test_perceive_mismatched_calibration_is_one_line_error(toy_dataset: Path, tmp_path: Path, capsys) -> None:
    cal_path = tmp_path / "cal.json"
    main(["calibrate", str(toy_dataset), "--out", str(cal_path), "--detector", "oracle", "--no-progress"])
    capsys.readouterr()
    rc = main(["perceive", str(toy_dataset / "v0"), "--calibration", str(cal_path), "--attributes", "paper",
               "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "calibrated for attributes 'normalised'" in err and "Traceback" not in err
    assert main(["perceive", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert main(["perceive", str(toy_dataset / "v0"), "--detector", "maskrcnn", "--out", str(tmp_path / "o")]) == 2
    assert "needs --weights" in capsys.readouterr().err


def test_reproduce_paper_report_on_tiny_dataset(tmp_path: Path, make_toy_video) -> None:
    data = tmp_path / "paper"
    for kind in ("picking", "unloading", "mixed"):
        for i in range(2):
            make_toy_video(data / kind / f"{kind}{i}", n_frames=12, seed=10 * i + len(kind))
    res = reproduce_paper(tmp_path / "out", data, PipelineConfig(detector="oracle"), progress=False)
    text = res.report.read_text()
    for needle in ("Table I", "Table II", "Table III", "84.18 / 89.06 / 75.00", "fig5_kde.png", "Picking (P)"):
        assert needle in text
    for fig in res.figures:
        assert fig.stat().st_size > 1000
    assert set(res.scores) >= {"proposed", "i", "ii", "iii", "logreg", "gboost", "gru", "activity"}
    assert np.isfinite(res.scores["proposed"].fl.accuracy)
    # the shipped activity model scores the same mixed frames the threshold rows score
    assert res.scores["activity"].fl.n + res.scores["activity"].fl.n_missing == 2 * 12 * 2
    assert "Shipped activity model" in text
    # the shipped clip model scores the same frames; the report says which clip sets it was fitted on
    clips = res.scores["activity-clips"].fl
    assert clips.n + clips.n_missing == 2 * 12 * 2 and np.isfinite(clips.accuracy)
    assert "fitted on paper-preset clips of other seeds" in text and "given with `--data`" in text


def test_vote_table_agrees_with_the_rule_it_explains(tmp_path: Path, make_toy_video) -> None:
    from perception.evaluation import calibrate, perceive_directory
    from perception.mcm import ThresholdClassifier
    from perception.report import table_votes

    for kind in ("calib", "test"):
        for i in range(2):
            make_toy_video(tmp_path / kind / f"v{i}", n_frames=14, seed=3 * i + len(kind))
    cfg = PipelineConfig(detector="oracle")
    calib = perceive_directory(tmp_path / "calib", cfg, progress=False)
    test = perceive_directory(tmp_path / "test", cfg, progress=False)
    rule = ThresholdClassifier(calibrate(calib, cfg.attribute_form), "proposed")
    table = table_votes(rule, test)
    # the "called P" column is the rule's own output: on picking frames it is the TPR, elsewhere 1 - TNR
    fl = [r.with_labels(np.where(r.detected, rule.predict(r.attributes.reshape(-1, 4)).reshape(r.detected.shape),
                                 -1)) for r in test]
    codes = np.concatenate([r.gt_activity[r.detected] for r in fl])
    labels = np.concatenate([r.fl[r.detected] for r in fl])
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in table.splitlines()[2:]}
    for name, code in (("picking", 0), ("walking", 5)):
        sel = (codes == code) & (labels >= 0)
        if sel.any():
            assert int(rows[name][0]) == int(sel.sum())
            assert float(rows[name][1]) == pytest.approx(100 * np.mean(labels[sel] == 1), abs=0.01)
            votes = [float(v) for v in rows[name][2:]]
            assert len(votes) == 4 and all(0 <= v <= 100 for v in votes)
    assert "picking" in rows


def test_clip_model_note_flags_a_set_it_was_fitted_on() -> None:
    from perception.activity.default import load_activity_model, make_classifier
    from perception.paper import clip_model_note

    model = load_activity_model("clips")
    assert make_classifier("clips") is model and model.window.fast_s > 0  # `--classifier clips`, fast means on
    assert model.feature_names == model.window.feature_names()
    fitted = model.metadata["training_data"]["fit_seeds"]
    assert 0 not in fitted and "never fitted on" in clip_model_note(model, 0)
    assert "no test" in clip_model_note(model, fitted[0])
