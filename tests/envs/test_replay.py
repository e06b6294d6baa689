"""Perception in the loop: replay = live on the same frames, class-faithful mapping, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from envs import LiveSource, ReplaySource, ReplayStreams, TrayDispatchEnv
from harvestsim.activity import ACTIVITY_CODES, Activity
from harvestsim.errors import ConfigError, UserInputError
from harvestsim.world import ScenarioConfig, World

P, NP = ACTIVITY_CODES[Activity.PICKING], ACTIVITY_CODES[Activity.IDLE]


def _random_truth(n: int, ticks: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    blocks = rng.integers(0, 2, size=(n, ticks // 4 + 1)).repeat(4, axis=1)[:, :ticks]
    return np.where(blocks == 1, P, NP).astype(np.int8)


def _world() -> World:
    return World(ScenarioConfig.preset("polytunnel"), np.random.default_rng(0))


def test_mapping_never_shows_a_frame_of_the_wrong_class(tiny_library) -> None:
    root, name, *_ = tiny_library
    source = ReplaySource(library=name, root=str(root))
    source.reset(_world(), np.random.default_rng(1))
    truth = _random_truth(12, 400, seed=2)
    for k in range(0, 400, 5):
        fl = source.observe(truth[:, k : k + 5])
        shown = source.streams.gt_class[source.last_positions]
        expected = np.repeat(truth[:, k : k + 5] == P, 10, axis=1).astype(np.int8)
        assert np.array_equal(shown, expected)
        assert np.array_equal(fl, source.streams.fl[source.last_positions])


def test_replay_plays_contiguous_runs(tiny_library) -> None:
    root, name, *_ = tiny_library
    source = ReplaySource(library=name, root=str(root))
    source.reset(_world(), np.random.default_rng(3))
    truth = np.full((12, 3), P, dtype=np.int8)
    source.observe(truth)
    steps = np.diff(source.last_positions, axis=1)
    # inside one tick sequence the stream advances frame by frame, except where a run is used up and chained
    assert (steps == 1).mean() > 0.9


def test_replay_equals_live_on_the_same_frames(tiny_library) -> None:
    root, name, *_ = tiny_library
    replay = ReplaySource(library=name, root=str(root))
    live = LiveSource(library=name, root=str(root))
    truth = _random_truth(12, 60, seed=4)
    replay.reset(_world(), np.random.default_rng(5))
    live.reset(_world(), np.random.default_rng(5))
    for k in range(0, 60, 5):
        a, b = replay.observe(truth[:, k : k + 5]), live.observe(truth[:, k : k + 5])
        assert np.array_equal(replay.last_positions, live.last_positions)
        assert np.array_equal(a, b)
    assert live.videos_perceived >= 1  # the pipeline really ran during the episode


def test_replay_episodes_are_deterministic_per_seed(tiny_library) -> None:
    root, name, *_ = tiny_library

    def rollout(seed: int) -> list[np.ndarray]:
        env = TrayDispatchEnv(
            "paper", obs_source="replay", obs_kwargs={"library": name, "root": str(root)}, episode_s=300.0
        )
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(60):
            obs, *_ = env.step(np.array([1]))
            out.append(obs)
        return out

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_streams_validation_and_missing_library(tmp_path) -> None:
    with pytest.raises(ConfigError, match="no Picking frames"):
        ReplayStreams.from_streams([(np.zeros(5, np.int8), np.zeros(5, np.int8))])
    with pytest.raises(ConfigError, match="differ in length"):
        ReplayStreams.from_streams([(np.zeros(5, np.int8), np.zeros(4, np.int8))])
    source = ReplaySource(library="nothing", root=str(tmp_path))
    with pytest.raises(UserInputError, match="is not built"):
        source.reset(_world(), np.random.default_rng(0))


def test_error_persistence_recovers_the_confusion_model() -> None:
    from harvestsim.observations import ConfusionSource

    world = World(ScenarioConfig.preset("paper"), np.random.default_rng(0))
    src = ConfusionSource(sensitivity=0.8, specificity=0.8, persistence=0.7)
    src.reset(world, np.random.default_rng(1))
    truth = np.where(np.random.default_rng(2).random((2, 1)) < 2, P, NP).repeat(3000, axis=1).astype(np.int8)
    fl = src.observe(truth)
    streams = ReplayStreams.from_streams(
        [(np.ones(fl.shape[1], np.int8), fl[i]) for i in range(2)] + [(np.zeros(10, np.int8), np.zeros(10, np.int8))]
    )
    assert streams.error_persistence() == pytest.approx(0.7, abs=0.05)


def _codes(*names: str) -> np.ndarray:
    return np.array([ACTIVITY_CODES[Activity(n)] for n in names], dtype=np.int8)


def test_replay_matches_the_sub_activity_not_just_the_class(tiny_library) -> None:
    """A waiting picker is shown waiting frames, a walking one walking frames (both NP)."""
    root, name, *_ = tiny_library
    source = ReplaySource(library=name, root=str(root))
    world = _world()
    source.reset(world, np.random.default_rng(1))
    names = ("idle", "walking", "picking", "unloading", "transport", "loading")
    rng = np.random.default_rng(0)
    for _ in range(40):
        truth = np.repeat(_codes(*rng.choice(names, size=len(world.pickers))), 5).reshape(-1, 5)
        source.observe(truth)
        shown = source.streams.gt_activity[source.last_positions]
        assert np.array_equal(shown, np.repeat(truth, 10, axis=1))
    assert source.episode_stats()["replay_class_fallbacks"] == 0


def test_missing_sub_activity_falls_back_to_its_class_and_is_counted() -> None:
    gt_act = _codes(*(["picking"] * 20 + ["walking"] * 20))
    gt = (gt_act == ACTIVITY_CODES[Activity.PICKING]).astype(np.int8)
    streams = ReplayStreams.from_streams([(gt, gt, gt_act, np.full(40, 120.0))])
    source = ReplaySource(streams, settle_frames=2)
    world = World(ScenarioConfig.preset("paper"), np.random.default_rng(0))
    source.reset(world, np.random.default_rng(0))
    truth = np.repeat(_codes("idle", "picking"), 3).reshape(2, 3)  # the library has no idle frames
    source.observe(truth)
    shown = streams.gt_class[source.last_positions]
    assert (shown[0] == 0).all() and (shown[1] == 1).all()
    assert source.episode_stats()["replay_class_fallbacks"] >= 1


def _banded_streams() -> ReplayStreams:
    """Picking frames filmed near (MOR 150 px) and far (20 px) from the camera, plus a few idle frames."""
    picking = ACTIVITY_CODES[Activity.PICKING]
    gt_act = np.full(60, picking, np.int8)
    return ReplayStreams.from_streams([(np.ones(30, np.int8), np.ones(30, np.int8), gt_act[:30], np.full(30, 150.0)),
                                       (np.ones(30, np.int8), np.zeros(30, np.int8), gt_act[30:], np.full(30, 20.0)),
                                       (np.zeros(5, np.int8), np.zeros(5, np.int8), _codes(*["idle"] * 5),
                                        np.full(5, 60.0))])


def _bands_shown(streams: ReplayStreams, rows_y: tuple[float, float], **kwargs) -> tuple[np.ndarray, ReplaySource]:
    world = World(ScenarioConfig.preset("paper"), np.random.default_rng(0))
    for picker, y in zip(world.pickers, rows_y, strict=False):
        picker.position = picker.position._replace(y=y)
    source = ReplaySource(streams, settle_frames=0, **kwargs)
    source.reset(world, np.random.default_rng(0))
    source.observe(np.full((2, 2), ACTIVITY_CODES[Activity.PICKING], np.int8))
    return streams.band[source.last_positions], source


def test_replay_draws_from_the_pickers_distance_band() -> None:
    """Near-camera frames (MOR > 100 px) for a picker 3 m from her camera, far frames (< 40 px) for one 24 m away."""
    streams = _banded_streams()
    bands, source = _bands_shown(streams, (3.0, 24.0))
    assert (bands[0] == 2).all() and (bands[1] == 0).all()
    assert source.episode_stats()["replay_band_fallbacks"] == 0


def test_replay_measures_distance_from_the_camera_behind_the_picker() -> None:
    """Cameras every 25 m by default: 30 m down the row is 5 m from the second camera (near); with one headland
    camera (``camera_spacing_m=None``) the same picker is far away."""
    streams = _banded_streams()
    bands, source = _bands_shown(streams, (3.0, 30.0))
    assert source.camera_spacing_m == 25.0 and (bands[1] == 2).all()
    bands, source = _bands_shown(streams, (3.0, 30.0), camera_spacing_m=None)
    assert source.camera_distance(30.0) == 30.0 and (bands[1] == 0).all()


@pytest.mark.parametrize("bad", [0.0, 2.0, -5.0, "far", True, float("nan")])
def test_replay_rejects_a_bad_camera_spacing(bad) -> None:
    with pytest.raises(ConfigError, match="camera_spacing_m"):
        ReplaySource(_banded_streams(), camera_spacing_m=bad)


def test_replay_exposes_the_librarys_sub_activity_probabilities(tiny_library) -> None:
    root, name, *_ = tiny_library
    env = TrayDispatchEnv("paper", obs_source="replay", obs_kwargs={"library": name, "root": str(root)},
                          episode_s=120.0, activity_probabilities=True)
    env.reset(seed=0)
    for _ in range(4):
        obs, *_ = env.step(np.array([0]))
    proba = env.layout.decode(obs).activity_proba
    shown = env.source.last_probabilities()
    assert shown is not None and shown.shape[-1] == proba.shape[1]
    sums = proba.sum(axis=1)
    assert np.all(np.isclose(sums, 1.0, atol=1e-3) | np.isclose(sums, 0.0))
