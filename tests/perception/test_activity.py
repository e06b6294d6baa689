"""The temporal activity classifier: causal windows, normalised features, fit/predict/save/load, P/NP from the
sub-activity distribution, the training command and the library entry's new arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harvestsim.activity import ACTIVITY_CODES, Activity, ActivitySegment
from harvestsim.errors import UserInputError
from perception.activity.frame_features import FRAME_FEATURE_INDEX, FRAME_FEATURE_NAMES
from perception.activity.model import PICKING_CODE, ActivityClassifier, quantise
from perception.activity.windows import WINDOW_FEATURE_NAMES, TrackWindows, WindowConfig, window_features


def _stream(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    rows = rng.normal(size=(n, len(FRAME_FEATURE_NAMES))).astype(np.float32)
    rows[:, FRAME_FEATURE_INDEX["has_flow"]] = 1.0
    times = np.sort(rng.choice(np.arange(2 * n), size=n, replace=False))  # gaps: missed frames
    return times, rows


def test_window_features_are_causal_and_streaming_equals_batch() -> None:
    times, rows = _stream(80)
    before = window_features(times, rows, fps=10.0)
    changed = rows.copy()
    changed[50:] += 5.0  # rewrite the future
    after = window_features(times, changed, fps=10.0)
    np.testing.assert_array_equal(before[:50], after[:50])
    assert not np.allclose(before[50:], after[50:], equal_nan=True)
    live = TrackWindows(10.0)
    streamed = np.stack([live.push(7, int(t), r) for t, r in zip(times, rows, strict=True)])
    np.testing.assert_array_equal(streamed, before)
    assert before.shape == (80, len(WINDOW_FEATURE_NAMES))


def test_windows_are_set_in_seconds() -> None:
    assert WindowConfig(1.5, 6.0).frames(10.0) == (15, 60)
    assert WindowConfig(1.5, 6.0).frames(25.0) == (38, 150)  # same time span at another frame rate


def _toy_data(n: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = rng.choice([ACTIVITY_CODES[a] for a in (Activity.PICKING, Activity.IDLE, Activity.WALKING)], size=n,
                   p=[0.7, 0.1, 0.2])
    x = rng.normal(size=(n, len(WINDOW_FEATURE_NAMES)))
    x[:, 0] += 2.0 * (y == PICKING_CODE) - 1.5 * (y == ACTIVITY_CODES[Activity.WALKING])
    x[:, WINDOW_FEATURE_NAMES.index("seen_long")] = 1.0
    return x, y


def test_fit_predict_save_load_round_trip_and_determinism(tmp_path: Path) -> None:
    x, y = _toy_data()
    a = ActivityClassifier(seed=3, max_iter=20, max_bins=15, min_samples_leaf=20, learning_rate=0.2).fit(x, y)
    b = ActivityClassifier(seed=3, max_iter=20, max_bins=15, min_samples_leaf=20, learning_rate=0.2).fit(x, y)
    np.testing.assert_array_equal(a.predict_proba(x), b.predict_proba(x))
    x_nan = x.copy()
    x_nan[::7, 0] = np.nan  # the compiled trees take scikit-learn's decisions, missing values included
    reference = a.estimator.predict_proba(quantise(x_nan, a.edges))
    np.testing.assert_allclose(a.predict_proba(x_nan)[:, a.classes_], reference, atol=1e-12)
    np.testing.assert_array_equal(quantise(x_nan[:3], a.edges), quantise(np.repeat(x_nan[:3], 30, axis=0),
                                                                           a.edges)[::30])  # both quantise paths
    path = a.save(tmp_path / "m.joblib")
    assert path.with_suffix(".json").is_file()
    back = ActivityClassifier.load(path)
    np.testing.assert_array_equal(back.predict_proba(x), a.predict_proba(x))
    np.testing.assert_array_equal(back.predict(x), a.predict(x))
    assert back.metadata["rows_per_subactivity"]["idle"] == int((y == ACTIVITY_CODES[Activity.IDLE]).sum())
    assert (a.predict(x) == (y == PICKING_CODE)).mean() > 0.8


def test_predict_derives_p_np_from_the_subactivity_distribution() -> None:
    x, y = _toy_data()
    model = ActivityClassifier(seed=0, max_iter=20, max_bins=15, min_samples_leaf=20, learning_rate=0.2,
                               threshold=0.6).fit(x, y)
    proba = model.predict_proba(x)
    assert proba.shape == (len(x), 6)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(model.predict(x), (proba[:, PICKING_CODE] > 0.6).astype(np.int8))
    assert set(np.unique(model.predict_subactivity(x))) <= {int(c) for c in np.unique(y)}
    no_flow = x[:3].copy()
    no_flow[:, WINDOW_FEATURE_NAMES.index("seen_long")] = 0.0  # nothing to classify: missing, never a guess
    assert (model.predict(no_flow) == -1).all() and np.isnan(model.predict_proba(no_flow)).all()


def test_weightings_give_every_subactivity_or_the_p_and_np_halves_the_same_total() -> None:
    from harvestsim.errors import ConfigError
    from perception.activity.weighting import balanced_weights

    _, y = _toy_data()
    idle, walking = ACTIVITY_CODES[Activity.IDLE], ACTIVITY_CODES[Activity.WALKING]
    for weighting, shares in (("subactivity", (1 / 3, 1 / 3, 1 / 3)), ("pnp", (1 / 2, 1 / 4, 1 / 4))):
        w = balanced_weights(y, weighting)
        assert w.mean() == pytest.approx(1.0)
        got = [w[y == c].sum() / w.sum() for c in (PICKING_CODE, idle, walking)]
        assert got == pytest.approx(shares), weighting
    with pytest.raises(ConfigError, match="weighting 'equal'"):
        balanced_weights(y, "equal")


def test_subactivity_weighting_calls_more_rare_idle_np_and_is_saved_with_the_model(tmp_path: Path) -> None:
    import json

    x, y = _toy_data(3000)
    idle = y == ACTIVITY_CODES[Activity.IDLE]
    x[idle, 0] += 1.2  # idle looks half like picking
    kw = {"seed": 0, "max_iter": 30, "max_bins": 15, "min_samples_leaf": 20, "learning_rate": 0.2}
    sub = ActivityClassifier(weighting="subactivity", **kw).fit(x, y)
    pnp = ActivityClassifier(weighting="pnp", **kw).fit(x, y)
    # idle sits between picking and walking: weighed like picking, more of it is called NP
    assert (sub.predict(x[idle]) == 0).mean() > (pnp.predict(x[idle]) == 0).mean() + 0.05
    path = sub.save(tmp_path / "m.joblib")
    assert ActivityClassifier.load(path).weighting == "subactivity"
    meta = json.loads(path.with_suffix(".json").read_text())
    del meta["weighting"]  # a model saved before the option existed was fitted with P and NP halves
    path.with_suffix(".json").write_text(json.dumps(meta))
    assert ActivityClassifier.load(path).weighting == "pnp"


def _toy_sessions(count: int = 4) -> list:
    from perception.activity.training import SessionRows

    out = []
    for k in range(count):
        x, y = _toy_data(900, seed=k)
        x[y == ACTIVITY_CODES[Activity.IDLE], 0] += 1.2  # idle half like picking: the threshold matters
        n = len(y)
        out.append(SessionRows(f"s{k}", "polytunnel", 10.0, y.reshape(n, 1).astype(np.int8), np.ones((n, 1), bool),
                               np.full((n, 1), 120.0, np.float32), x.reshape(n, 1, -1).astype(np.float32),
                               np.zeros((n, 1, 4), np.float32)))
    return out


def test_pick_idle_threshold_rule_equalises_out_of_fold_picking_and_idle_errors() -> None:
    from harvestsim.errors import ConfigError
    from perception.activity.training import THRESHOLD_GRID, TrainingSpec, choose_threshold, fit_on

    sessions = _toy_sessions()
    kw = {"max_iter": 20, "max_bins": 15, "min_samples_leaf": 20, "learning_rate": 0.2}
    th, score = choose_threshold(sessions, rule="cv-pick-idle", **kw)
    assert th in THRESHOLD_GRID and 0.5 < score <= 1.0
    model = fit_on(sessions, threshold="cv-pick-idle", **kw)
    assert model.threshold == th and "idle accuracies equal" in model.metadata["threshold_rule"]
    x = np.concatenate([s.windows[:, 0] for s in sessions])
    y = np.concatenate([s.gt_activity[:, 0] for s in sessions])
    p = model.predict_proba(x)[:, PICKING_CODE]

    def gap(t: float) -> float:
        return abs(np.mean(p[y == PICKING_CODE] > t) - np.mean(p[y == ACTIVITY_CODES[Activity.IDLE]] <= t))

    assert gap(th) < max(gap(0.3), gap(0.95))  # not an end of the grid by accident
    alone = fit_on(sessions[:1], threshold="cv-pick-idle", **kw)  # no folds to choose on: 0.5, and it says so
    assert alone.threshold == 0.5 and alone.metadata["threshold_rule"].startswith("0.5: cv-pick-idle needs")
    with pytest.raises(ConfigError, match="threshold rule 'best'"):
        choose_threshold(sessions, rule="best", **kw)
    for bad in ("best", 1.5):
        with pytest.raises(ConfigError, match="activity training threshold"):
            TrainingSpec(threshold=bad)


def test_training_spec_carries_the_estimator_size_threshold_rule_and_windows_into_the_fit() -> None:
    from harvestsim.errors import ConfigError
    from perception.activity.training import TrainingSpec, fit_on

    spec = TrainingSpec(max_iter=7, max_leaf_nodes=3, threshold="cv", window=WindowConfig(short_s=1.0, long_s=4.0))
    model = fit_on(_toy_sessions(3), 0, spec.window, max_bins=15, min_samples_leaf=20, **spec.fit_params())
    est = model.estimator
    assert (est.max_iter, est.max_leaf_nodes) == (7, 3) and model.window == spec.window
    assert "out-of-fold" in model.metadata["threshold_rule"]  # chosen on folds, not the 0.5 default
    assert spec.describe()["max_iter"] == 7 and spec.describe()["max_leaf_nodes"] == 3
    shipped = TrainingSpec()
    assert shipped.window.fast_s > 0 and shipped.threshold == "cv"  # the recipe behind the default model
    for bad in ({"max_iter": 0}, {"max_leaf_nodes": 1}):
        with pytest.raises(ConfigError, match="max_iter >= 1 and max_leaf_nodes >= 2"):
            TrainingSpec(**bad)


def test_load_refuses_a_model_for_other_features(tmp_path: Path) -> None:
    import json

    from harvestsim.errors import UserInputError

    x, y = _toy_data(200)
    path = ActivityClassifier(max_iter=5, max_bins=15).fit(x, y).save(tmp_path / "m.joblib")
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["feature_names"] = meta["feature_names"][:-1]
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(UserInputError, match="retrain"):
        ActivityClassifier.load(path)


def test_normalised_features_keep_their_meaning_across_resolution(tmp_path: Path) -> None:
    from harvestsim.dataset import load_video
    from harvestsim.video import RenderConfig, write_labelled_video
    from perception.pipeline import PipelineConfig, run_pipeline

    timelines = [[ActivitySegment(0, 40, Activity.WALKING)], [ActivitySegment(0, 40, Activity.PICKING)]]
    names = ("e_mean_long_mean", "scale_rate_long_mean", "aspect_long_mean", "mass_y_long_mean")
    cols = [WINDOW_FEATURE_NAMES.index(n) for n in names]
    last = {}
    for w, h in ((320, 240), (160, 120)):  # the same scene: MOR heights halve
        cfg = RenderConfig.preset("polytunnel-clean").replace(width=w, height=h)
        d = write_labelled_video(tmp_path / f"v{w}", timelines, cfg, seed=1, n_frames=40)
        res = run_pipeline(load_video(d), PipelineConfig(detector="oracle"), progress=False)
        assert res.mor_height.shape == (40, 2) and np.isfinite(res.mor_height[res.detected]).all()
        assert res.detected[-1].all()
        last[w] = res.window_features[-1][:, cols]  # long windows ending at the last frame, both pickers
    a, b = last[320], last[160]
    assert (np.abs(a - b) <= 0.3 * np.maximum(np.abs(a), np.abs(b)) + 0.03).all(), (names, a, b)


def test_library_entry_carries_the_activity_arrays(tiny_library) -> None:
    from perception.library import library_confusion, load_library

    root, name, _, _ = tiny_library
    e = load_library(name, root)[0]
    assert e.mor_height.shape == e.gt_class.shape and e.mor_height.dtype == np.float32
    assert e.activity_proba.shape == (*e.gt_class.shape, 6) and e.activity_proba.dtype == np.float16
    seen = e.fl >= 0
    assert seen.any() and np.isfinite(e.mor_height[e.detected]).all()
    np.testing.assert_allclose(e.activity_proba[seen].astype(np.float32).sum(axis=1), 1.0, atol=1e-2)
    assert np.isnan(e.mor_height[~e.detected]).all()
    conf = library_confusion(name, root)
    assert conf.per_activity["picking"].scored > 0 and set(conf.per_band) == {"<40", "40-100", ">100"}


def test_detected_shares_count_undecided_frames_apart_and_as_np_without_the_band() -> None:
    from perception.activity.scores import detected_shares

    #            picking: right, undecided, wrong | idle: wrong, undecided, undetected, right, no label
    codes = np.array([0, 0, 0, 1, 1, 1, 1, 1])
    fl = np.array([1, -1, 0, 1, -1, -1, 0, -1])
    detected = np.array([True, True, True, True, True, False, True, True])
    undecided = np.array([False, True, False, False, True, True, False, False])  # a distribution, no label
    shares = detected_shares(codes, fl, detected, undecided)
    assert set(shares) == {"picking", "idle"}
    pick, idle = shares["picking"], shares["idle"]
    assert pick.detected == 3 and (pick.right, pick.undecided, pick.wrong, pick.unlabelled) == (1 / 3, 1 / 3, 1 / 3, 0)
    assert pick.right_without_band == pick.right  # an undecided frame would be NP: still not picking
    assert idle.detected == 4 and (idle.right, idle.undecided, idle.wrong, idle.unlabelled) == (0.25, 0.25, 0.25, 0.25)
    assert idle.right_without_band == 0.5


def test_cli_train_writes_a_model_that_loads(tmp_path: Path) -> None:
    from harvestsim.cli import main

    out = tmp_path / "model.joblib"
    rc = main(["activity", "train", "--out", str(out), "--sessions", "1", "--test-sessions", "1", "--minutes",
               "0.5", "--size", "160x120", "--looks", "polytunnel", "--seed", "3", "--data", str(tmp_path / "d"),
               "--library-sessions", "0", "--jobs", "1", "--no-progress"])
    assert rc == 0
    model = ActivityClassifier.load(out)
    assert model.metadata["training_data"]["fit"] and model.metadata["training_rows"] > 0


def test_posture_features_do_not_depend_on_the_mask_size() -> None:
    from perception.activity.frame_features import POSTURE_FEATURES, posture_features

    out = {}
    for h, w in ((400, 160), (40, 16)):  # the big mask is subsampled, the small one is not
        mask = np.zeros((h + 20, w + 20), bool)
        mask[10 : 10 + h, 10 : 10 + w] = True
        out[h] = dict(zip(POSTURE_FEATURES, posture_features(mask, np.array([10, 10, 10 + w, 10 + h])), strict=True))
    for name in ("fill", "aspect", "eta02", "eta20", "mass_y"):
        assert abs(out[400][name] - out[40][name]) <= 0.03 * abs(out[40][name]) + 1e-3, name
    assert abs(out[400]["fill"] - 1.0) < 0.02 and abs(out[400]["eta02"] - 400 / (12 * 160)) < 0.01


def test_fixed_lag_labels_wait_for_later_frames_of_the_same_track_only() -> None:
    from perception.activity.lag import centred_lag_s, lagged_columns
    from perception.activity.windows import WindowConfig

    fl = np.array([[1, 0], [1, 0], [0, 1], [0, -1], [1, 1], [1, 1]], np.int8)
    tracks = np.array([[3, 7], [3, 7], [3, 7], [3, -1], [5, 7], [5, 7]], np.int32)
    out = lagged_columns(fl, tracks, 2)
    # picker 0: track 3 ends at frame 3, so frames 2-3 keep track 3's last label; track 5 looks ahead only in itself
    np.testing.assert_array_equal(out[:, 0], [0, 0, 0, 0, 1, 1])
    # picker 1: frame 3 has no label and stays missing; frame 1 skips it and takes frame 2's (the same track's)
    np.testing.assert_array_equal(out[:, 1], [1, 1, 1, -1, 1, 1])
    np.testing.assert_array_equal(lagged_columns(fl, tracks, 0), fl)
    assert centred_lag_s(WindowConfig(short_s=1.5)) == 0.75


def test_manual_sessions_are_extra_never_shared_and_film_pickers_carrying_trays() -> None:
    from harvestsim.errors import ConfigError
    from harvestsim.world import simulate_activity_timelines
    from perception.activity.training import TrainingSpec, session_scenario

    spec = TrainingSpec(sessions=4, test_sessions=2, manual_sessions=2, manual_test_sessions=1)
    fit, held_out = spec.split()
    assert [s.manual for s in fit] == [False] * 4 + [True] * 2 and [s.manual for s in held_out] == [False] * 2 + [True]
    seeds = [s.seed for s in fit + held_out]
    assert len(set(seeds)) == len(seeds)  # no world seed is fitted and held out, or filmed twice
    assert all(s.name.count("-manual") == s.manual for s in fit + held_out)

    def transport_frames(session) -> int:
        timelines = simulate_activity_timelines(session_scenario(session), 240.0, session.seed, fps=2.0)
        return sum(g.length for t in timelines for g in t.segments if g.activity is Activity.TRANSPORT)

    with pytest.raises(ConfigError, match="session counts"):
        TrainingSpec(sessions=501)  # its seeds would run into the manual sessions'
    assert session_scenario(fit[-1]).robots.n_robots == 0
    assert transport_frames(fit[-1]) > 0 and transport_frames(fit[0]) == 0  # the robots serve every tray


def test_library_sessions_are_extra_fit_sessions_filmed_like_the_default_library() -> None:
    from harvestsim.errors import ConfigError
    from harvestsim.video import RenderConfig
    from perception.activity.training import TrainingSpec

    spec = TrainingSpec(sessions=4, test_sessions=2, library_sessions=4, sizes=((160, 120),), looks=("orchard",),
                        starts=(4.0, 12.0))
    fit, held_out = spec.split()
    extra = fit[4:]
    camera = RenderConfig()
    assert len(fit) == 8 and all(s.look == "orchard" and s.width == 160 for s in fit[:4])
    assert all((s.look, s.width, s.height, s.fps) == (camera.look, camera.width, camera.height, camera.fps)
               for s in extra)
    assert [s.seed for s in extra] == [104, 105, 106, 107] and [s.start_within_m for s in extra] == [4, 12, 4, 12]
    seeds = [s.seed for s in fit + held_out]
    assert len(set(seeds)) == len(seeds)
    assert spec.describe()["library_sessions"] == 4 and len(spec.describe()["fit"]) == 8
    with pytest.raises(ConfigError, match="library_sessions"):
        TrainingSpec(sessions=300, library_sessions=201)  # seeds would run into the manual sessions'


def test_fast_means_are_causal_streamed_like_batch_and_measure_the_last_fraction_of_a_second() -> None:
    cfg = WindowConfig(fast_s=0.5)
    names = cfg.feature_names()
    assert names[: len(WINDOW_FEATURE_NAMES)] == WINDOW_FEATURE_NAMES and len(names) > len(WINDOW_FEATURE_NAMES)
    assert WindowConfig().feature_names() == WINDOW_FEATURE_NAMES  # off by default: the shipped model's features
    times, rows = _stream(80, seed=1)
    before = window_features(times, rows, fps=10.0, config=cfg)
    changed = rows.copy()
    changed[50:] += 5.0
    np.testing.assert_array_equal(before[:50], window_features(times, changed, fps=10.0, config=cfg)[:50])
    live = TrackWindows(10.0, cfg)
    np.testing.assert_array_equal(np.stack([live.push(1, int(t), r) for t, r in zip(times, rows, strict=True)]),
                                  before)
    # at frame t: the mean of e_mean over frames t-4..t, and its change from the mean over t-14..t-5
    k, t = 60, int(times[60])
    col = FRAME_FEATURE_INDEX["e_mean"]
    recent, prior = rows[(times > t - 5) & (times <= t), col], rows[(times > t - 15) & (times <= t - 5), col]
    fast = before[k, names.index("e_mean_fast")]
    assert fast == pytest.approx(recent.mean(), rel=1e-5)
    assert before[k, names.index("e_mean_fast_change")] == pytest.approx(recent.mean() - prior.mean(), rel=1e-4)


def test_fast_window_bounds_are_checked() -> None:
    from harvestsim.errors import ConfigError

    assert WindowConfig(fast_s=0.5).fast_frames(10.0) == 5 and WindowConfig().fast_frames(10.0) == 0
    for bad in (0.05, 2.5, float("nan")):  # 3 fast windows must fit the 6 s long window
        with pytest.raises(ConfigError, match="fast_s"):
            WindowConfig(fast_s=bad)


def test_a_fast_window_model_saves_and_loads_with_its_features(tmp_path: Path) -> None:
    cfg = WindowConfig(fast_s=0.5)
    x, y = _toy_data()
    x = np.hstack([x, np.random.default_rng(0).normal(size=(x.shape[0], len(cfg.feature_names()) - x.shape[1]))])
    model = ActivityClassifier(window=cfg, max_iter=10, min_samples_leaf=20).fit(x, y)
    back = ActivityClassifier.load(model.save(tmp_path / "fast.joblib"))
    assert back.window == cfg and back.feature_names == cfg.feature_names()
    np.testing.assert_array_equal(back.predict_proba(x), model.predict_proba(x))
    with pytest.raises(UserInputError, match="window features"):
        back.predict(x[:, : len(WINDOW_FEATURE_NAMES)])  # rows without the fast means are refused


def test_clip_model_fits_on_its_seeds_scores_the_next_ones_mixed_clips_and_reuses_the_draws(tmp_path: Path) -> None:
    from perception.activity.clips import ClipTrainingSpec, clip_set_dir, train_clip_model

    spec = ClipTrainingSpec(first_seed=7, seeds=1, test_seeds=1, datasets=("mixed", "picking"), videos_per_dataset=1,
                            frame_range=(20, 20), detector="oracle", min_samples_leaf=5, max_iter=5)
    assert spec.fit_seeds == (7,) and spec.held_out_seeds == (8,)
    report = train_clip_model(spec, tmp_path, jobs=1, progress=False)
    assert {n.split("/")[1] for n in report.fit_sessions} == {"picking", "mixed"}
    assert report.test_sessions and all(n.startswith("seed8/mixed/") for n in report.test_sessions)
    model = report.model
    assert model.feature_names == spec.window.feature_names() and model.metadata["training_rows"] > 0
    assert model.metadata["training_data"]["fit_seeds"] == [7]
    assert 0.0 <= report.test_score.accuracy <= 1.0
    assert not clip_set_dir(tmp_path, 8, "picking", spec).exists()  # held-out seeds: mixed only
    stamp = (clip_set_dir(tmp_path, 7, "mixed", spec) / "summary.json").stat().st_mtime_ns
    again = train_clip_model(spec, tmp_path, jobs=1, progress=False)
    assert (clip_set_dir(tmp_path, 7, "mixed", spec) / "summary.json").stat().st_mtime_ns == stamp  # drawn once
    x = np.random.default_rng(0).normal(size=(5, len(model.feature_names)))
    np.testing.assert_array_equal(again.model.predict_proba(x), model.predict_proba(x))  # same seed, same model


def test_cli_train_clips_refuses_bad_values_in_one_line(tmp_path: Path, capsys) -> None:
    from harvestsim.cli import main

    rc = main(["activity", "train-clips", "--out", str(tmp_path / "m.joblib"), "--fast-s", "3",
               "--data", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "fast_s" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "d").exists()
    for command in ("train", "train-clips"):
        rc = main(["activity", command, "--out", str(tmp_path / "m.joblib"), "--weighting", "equal",
                   "--data", str(tmp_path / "d")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "weighting 'equal'" in err and len(err.splitlines()) == 1
        assert not (tmp_path / "d").exists()
    rc = main(["activity", "train", "--out", str(tmp_path / "m.joblib"), "--threshold", "best",
               "--data", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "threshold 'best'" in err and len(err.splitlines()) == 1
    for value in ("2", "x"):
        rc = main(["activity", "train", "--out", str(tmp_path / "m.joblib"), "--np-threshold", value,
                   "--data", str(tmp_path / "d")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "--np-threshold" in err and len(err.splitlines()) == 1
    for value in ("4", "1,x", "1,-1"):
        rc = main(["activity", "train", "--out", str(tmp_path / "m.joblib"), "--conditions", value,
                   "--data", str(tmp_path / "d")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "conditions" in err and len(err.splitlines()) == 1 and not (tmp_path / "d").exists()


def test_an_undecided_band_leaves_unsure_frames_missing_and_is_saved_with_the_model(tmp_path: Path) -> None:
    from harvestsim.bfl import bfl_labels
    from harvestsim.errors import ConfigError

    x, y = _toy_data()
    kw = {"seed": 0, "max_iter": 20, "max_bins": 15, "min_samples_leaf": 20, "learning_rate": 0.2}
    plain = ActivityClassifier(threshold=0.6, **kw).fit(x, y)
    banded = ActivityClassifier(threshold=0.6, np_threshold=0.3, **kw).fit(x, y)
    p = banded.predict_proba(x)[:, PICKING_CODE]
    fl, fl_plain = banded.predict(x), plain.predict(x)
    unsure = (p > 0.3) & (p <= 0.6)
    assert unsure.any() and (~unsure).any()
    assert (fl[unsure] == -1).all() and (fl[~unsure] == fl_plain[~unsure]).all()  # only the band changes
    # the BFL keeps its decision through undecided frames: P stays P, where the plain labels would turn NP
    stream = np.array([[1, 1, 1, -1, -1, -1, 0]], np.int8)
    assert bfl_labels(stream)[0, 5] == 1 and bfl_labels(stream)[0, 6] == 1
    back = ActivityClassifier.load(banded.save(tmp_path / "b.joblib"))
    assert back.np_threshold == 0.3
    np.testing.assert_array_equal(back.predict(x), fl)
    assert ActivityClassifier.load(plain.save(tmp_path / "p.joblib")).np_threshold is None
    for bad in (0.7, 0.0, "0.3"):  # above the threshold, not positive, not a number
        with pytest.raises(ConfigError, match="np_threshold"):
            ActivityClassifier(threshold=0.6, np_threshold=bad)


def test_a_fitted_model_says_how_its_band_was_chosen_and_what_it_scores_without_it() -> None:
    from perception.activity.training import SHIPPED_NP_THRESHOLD, confusion_of, fit_and_score

    kw = {"max_bins": 15, "min_samples_leaf": 20, "max_iter": 10}
    fit, held_out = _toy_sessions(2), _toy_sessions(3)[2:]
    for band, rule in ((SHIPPED_NP_THRESHOLD, "benchmarks.undecided"), (0.2, "given")):
        model = fit_and_score(fit, held_out, 0, WindowConfig(), {}, threshold=0.6, np_threshold=band, **kw).model
        assert rule in model.metadata["np_threshold_rule"]
        without = model.metadata["held_out_score_without_band"]
        plain = fit_and_score(fit, held_out, 0, WindowConfig(), {}, threshold=0.6, **kw).model
        assert without == confusion_of(held_out, plain).as_dict()  # the same trees, no undecided frames
        assert without["scored_share"] > model.metadata["held_out_score"]["scored_share"]
    assert "np_threshold_rule" not in plain.metadata


def test_fit_on_clips_the_band_to_the_chosen_threshold_and_the_spec_records_it() -> None:
    from harvestsim.errors import ConfigError
    from perception.activity.training import TrainingSpec, fit_on

    kw = {"max_bins": 15, "min_samples_leaf": 20, "max_iter": 10}
    low = fit_on(_toy_sessions(2), 0, WindowConfig(), threshold=0.2, np_threshold=0.3, **kw)
    assert low.threshold == 0.2 and low.np_threshold == 0.2  # a band above the threshold: none at all
    spec = TrainingSpec(np_threshold=0.25, sessions=2, test_sessions=1)
    assert spec.fit_params()["np_threshold"] == 0.25 and spec.describe()["np_threshold"] == 0.25
    again = TrainingSpec.from_record(spec.describe())
    assert again == spec
    with pytest.raises(ConfigError, match="np_threshold"):
        TrainingSpec(np_threshold=1.5)
    with pytest.raises(UserInputError, match="other sessions"):
        TrainingSpec.from_record({**spec.describe(), "held_out": ["someone-else"]})
    with pytest.raises(UserInputError, match="incomplete"):
        TrainingSpec.from_record({"sessions": 2})


def test_sessions_under_other_light_and_camera_conditions_are_their_own_renders() -> None:
    from harvestsim.errors import ConfigError
    from harvestsim.video import RenderConfig
    from harvestsim.video.config import CHALLENGES
    from perception.activity.training import CONDITION_CHALLENGES, TrainingSpec

    spec = TrainingSpec(sessions=2, test_sessions=1, conditions=2.0)
    fit, held_out = spec.split()
    default_fit, default_held_out = TrainingSpec(sessions=2, test_sessions=1).split()
    assert all(s.conditions == 2.0 for s in [*fit, *held_out])
    assert {s.name for s in fit}.isdisjoint(s.name for s in default_fit)  # another cache folder, rendered anew
    assert [s.name for s in default_fit] == [s.name.replace("-c2-", "-") for s in fit]  # defaults keep their names
    base, harsh = default_held_out[0].render_config(), held_out[0].render_config()
    assert default_held_out[0].render_config() == RenderConfig(look=base.look, width=base.width,
                                                               height=base.height, fps=base.fps)
    for name in CHALLENGES:  # light and camera challenges doubled, the scene's own (occlusion, foliage) kept
        want = 2 * getattr(base, name) if name in CONDITION_CHALLENGES else getattr(base, name)
        assert getattr(harsh, name) == pytest.approx(min(3.0, want)), name
    assert TrainingSpec.from_record(spec.describe()) == spec
    older = {k: v for k, v in spec.describe().items() if k not in ("conditions", "fit", "held_out")}
    assert TrainingSpec.from_record(older).conditions == (1.0,)  # records from before the field
    assert TrainingSpec.from_record({**older, "conditions": 2.0}).conditions == (2.0,)  # records of one strength
    with pytest.raises(ConfigError, match="conditions"):
        TrainingSpec(conditions=-1.0)
    with pytest.raises(ConfigError, match="conditions"):
        TrainingSpec(conditions=())


def test_sessions_cycle_through_several_conditions_and_keep_the_default_ones_names() -> None:
    from perception.activity.training import TrainingSpec

    kw = {"sessions": 4, "test_sessions": 4, "library_sessions": 6, "looks": ("polytunnel", "orchard")}
    mixed, default = TrainingSpec(**kw, conditions=(1.0, 2.0)), TrainingSpec(**kw)
    (fit, held_out), (default_fit, default_held_out) = mixed.split(), default.split()
    library, default_library = fit[4:], default_fit[4:]
    assert [s.conditions for s in fit[:4]] == [1.0] * 4  # the slowest digit: 4 sessions do not reach the second
    assert [s.conditions for s in library] == [1.0, 2.0] * 3
    assert {(s.look, s.conditions) for s in held_out} == {(lk, c) for lk in kw["looks"] for c in (1.0, 2.0)}
    for ours, theirs in zip([*fit, *held_out], [*default_fit, *default_held_out], strict=True):
        assert (ours.name == theirs.name) == (ours.conditions == 1.0)  # default-strength renders are reused
        assert (ours.seed, ours.look, ours.start_within_m) == (theirs.seed, theirs.look, theirs.start_within_m)
    assert {s.start_within_m for s in library if s.conditions == 2.0} == set(mixed.starts)
    assert TrainingSpec.from_record(mixed.describe()) == mixed
    assert default_library[1].render_config() != library[1].render_config()


def test_the_shipped_model_has_its_undecided_band_and_says_how_it_was_chosen() -> None:
    from perception.activity.default import load_activity_model

    model = load_activity_model()
    assert model.np_threshold is not None and 0 < model.np_threshold < model.threshold
    assert model.metadata["training_data"]["np_threshold"] == model.np_threshold
    assert "benchmarks.undecided" in model.metadata["np_threshold_rule"]
