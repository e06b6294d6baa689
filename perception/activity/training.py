"""Training data like the deployment and the fit of the temporal classifier.

Sessions are rendered like the clip library (the world model's condensed paper scenario: every sub-activity in its
real proportion, two pickers filmed from the row head), with pickers starting near, mid-way and far along the row so
MOR heights span ~40-400 px, in each look. They are split by session seed and look: the last ``test_sessions``
sessions (one per look at least) are never fitted on. Each session is perceived with the chosen ODM (background by
default) and no classifier; the pipeline records every track's causal window rows, which are the classifier's
training inputs with the matched picker's ground-truth sub-activity as target.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from harvestsim.activity import ACTIVITY_CODES, Activity
from harvestsim.errors import ConfigError, DatasetError, UserInputError
from harvestsim.parallel import run_jobs
from harvestsim.video.config import CHALLENGES
from harvestsim.video.fingerprint import renderer_fingerprint

from .model import SUBACTIVITIES, ActivityClassifier, band_within
from .scores import FlConfusion, fl_confusion
from .weighting import check_weighting
from .windows import WindowConfig

_LOOKS = ("polytunnel", "orchard")
# RenderConfig's challenges of the scene's content, which SessionSpec.conditions leaves as they are; the others are
# light, camera and weather. Kept here, not in harvestsim.video, whose code hash keys every rendered video.
SCENE_CHALLENGES = ("occlusion", "foliage")
CONDITION_CHALLENGES = tuple(name for name in CHALLENGES if name not in SCENE_CHALLENGES)


THRESHOLD_GRID = np.round(np.arange(0.30, 0.951, 0.025), 3)


THRESHOLD_RULES = {  # fit_on(threshold=...) names -> what choose_threshold maximises on out-of-fold predictions
    "cv": "max balanced accuracy of out-of-fold P(picking), 3 folds by session",
    "cv-pick-idle": "out-of-fold picking and idle accuracies equal (3 folds by session): the two states dispatch "
                    "must tell apart weigh the same",
}


@dataclass(frozen=True)
class SessionSpec:
    """One rendered, world-driven session (two pickers)."""

    seed: int
    look: str = "polytunnel"
    minutes: float = 2.0
    width: int = 640
    height: int = 480
    fps: float = 10.0
    start_within_m: float = 4.0  # pickers start within this distance of the camera's row head
    manual: bool = False  # no robots: pickers carry their full trays to the station themselves
    conditions: float = 1.0  # light, camera and weather challenges (CONDITION_CHALLENGES) times this; 1 = default

    @property
    def name(self) -> str:
        """Folder name; carries a hash of the renderer and world code, so a changed renderer renders again."""
        return (f"{self.look}-{self.width}x{self.height}-{self.fps:g}fps-m{self.minutes:g}-"
                f"start{self.start_within_m:g}-seed{self.seed}{'-manual' if self.manual else ''}"
                f"{'' if self.conditions == 1.0 else f'-c{self.conditions:g}'}-r{renderer_fingerprint()}")

    def render_config(self):
        """How the session is drawn: its look, size and frame rate, the condition challenges scaled (at most 3)."""
        from harvestsim.video import RenderConfig

        config = RenderConfig(look=self.look, width=self.width, height=self.height, fps=self.fps)
        if self.conditions == 1.0:
            return config
        return config.scaled_challenges(self.conditions).replace(**{n: getattr(config, n) for n in SCENE_CHALLENGES})


TEST_SEED_OFFSET = 1000  # held-out sessions use world seeds seed + 1000 + k: never the fitted ones
MANUAL_SEED_OFFSET = 500  # sessions without robots: seeds seed + 500 + k (held out: seed + 1500 + k)
SHIPPED_FAST_S = 0.5  # the shipped recipe's switch-detecting fast means (WindowConfig.fast_s), in s
SHIPPED_NP_THRESHOLD = 0.1  # the shipped undecided band's lower end (TrainingSpec.np_threshold); how it was chosen:
SHIPPED_NP_THRESHOLD_RULE = (
    "chosen by bfl:nearest dispatch latency on replay of the 6 held-out sessions, validation seeds (python -m "
    "benchmarks.undecided), for the trees fitted on mixed light and camera conditions (2026-12-18 12:20; 0.3 "
    f"before, for the model of 07:40); a frame with P(picking) in ({SHIPPED_NP_THRESHOLD:g}, threshold] is undecided")


@dataclass(frozen=True)
class TrainingSpec:
    """Which sessions to render: ``sessions`` to fit on (world seeds ``seed + k``) and ``test_sessions`` held out
    (seeds ``seed + 1000 + k``). Session k's look, start distance (near / mid / far pickers), size and frame rate
    count through every combination like the digits of a number (look fastest, then start, size, frame rate), so
    the first len(looks) * len(starts) sessions cover every look-start pair, the next block the next size. Held-out
    sessions cycle each choice on its own period (look k % L, start k % S, size (k + k // S) % Z, rate k % R), so
    a few of them already mix sizes, starts and looks. ``library_sessions`` more fit sessions (world seeds
    ``seed + sessions + k``, starts cycling) are filmed as the default library is (``RenderConfig()``: polytunnel,
    640x480, 10 fps), so the deployment's own look and size weigh most. ``conditions`` (light, camera and weather
    strengths, SessionSpec) is the slowest digit of the fit sessions, cycles on its own in the library sessions
    (k % C) and in the held-out ones ((k + k // L) % C), so a second strength reaches the library sessions first.
    ``manual_sessions`` / ``manual_test_sessions`` more of each (seeds + 500, same cycling) are filmed without
    robots: the crew carries its full trays to the station itself, so the model sees transport, which the
    robot-served sessions never show."""

    sessions: int = 12
    minutes: float = 4.0
    seed: int = 100
    looks: tuple[str, ...] = _LOOKS
    test_sessions: int = 4
    sizes: tuple[tuple[int, int], ...] = ((640, 480),)
    fps_values: tuple[float, ...] = (10.0,)
    starts: tuple[float, ...] = (4.0, 12.0, 20.0)
    detector: str = "background"
    window: WindowConfig = field(default_factory=lambda: WindowConfig(fast_s=SHIPPED_FAST_S))
    manual_sessions: int = 0
    manual_test_sessions: int = 0
    library_sessions: int = 0  # extra fit sessions filmed like the default library (seeds seed + sessions + k)
    weighting: str = "pnp"  # how the fit weighs the sub-activities (perception.activity.weighting); shipped: pnp
    threshold: float | str = "cv"  # P(picking) threshold, or the rule choosing it (THRESHOLD_RULES); shipped: cv
    max_iter: int = 200  # boosting rounds of the estimator (ActivityClassifier); shipped: 200
    max_leaf_nodes: int = 16  # leaves per tree; shipped: 16
    # NP only when P(picking) <= it, undecided between it and the threshold (None: no undecided band); shipped: 0.1
    np_threshold: float | None = None
    # light, camera and weather challenge strengths the sessions cycle through (SessionSpec.conditions); a number
    # means that one strength. Shipped: (1, 2): half the library-like and held-out sessions under doubled challenges
    conditions: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        check_weighting(self.weighting, "activity training")
        # one strength as a number, several as any sequence (a record's list): kept as a tuple of floats
        object.__setattr__(self, "conditions", tuple(float(c) for c in np.atleast_1d(self.conditions)))
        if (isinstance(self.threshold, str) and self.threshold not in THRESHOLD_RULES) or \
                (not isinstance(self.threshold, str) and not 0 < self.threshold < 1):
            raise ConfigError(f"activity training threshold {self.threshold!r}: a number in (0, 1) or one of "
                              f"{', '.join(THRESHOLD_RULES)}")
        if self.np_threshold is not None and not 0 < self.np_threshold < 1:
            raise ConfigError(f"activity training np_threshold {self.np_threshold!r}: none or a number in (0, 1)")
        if self.max_iter < 1 or self.max_leaf_nodes < 2:
            raise ConfigError(f"activity training needs max_iter >= 1 and max_leaf_nodes >= 2 "
                              f"(got {self.max_iter}, {self.max_leaf_nodes})")
        if not self.looks or any(lk not in _LOOKS for lk in self.looks):
            raise ConfigError(f"activity training looks {self.looks!r}: each must be one of {', '.join(_LOOKS)}")
        if self.sessions < 1 or self.test_sessions < 0:
            raise ConfigError(f"activity training needs sessions >= 1 and test_sessions >= 0 "
                              f"(got {self.sessions}, {self.test_sessions})")
        if not self.conditions or any(not 0 <= c <= 3 for c in self.conditions):
            raise ConfigError(f"activity training conditions must each be in [0, 3] (0: none, 1: default), got "
                              f"{', '.join(f'{c:g}' for c in self.conditions) or 'none'}")
        if not 0 < self.minutes <= 60:
            raise ConfigError(f"activity training minutes must be in (0, 60], got {self.minutes}")
        if not self.starts or any(s <= 0 for s in self.starts):
            raise ConfigError(f"activity training starts must be positive distances in m, got {self.starts}")
        if not self.sizes or any(len(s) != 2 or min(s) < 32 for s in self.sizes):
            raise ConfigError(f"activity training sizes must be (width, height) pairs >= 32 px, got {self.sizes}")
        if not self.fps_values or any(not 1 <= f <= 120 for f in self.fps_values):
            raise ConfigError(f"activity training fps_values must be in [1, 120], got {self.fps_values}")
        counts = (self.sessions, self.test_sessions, self.manual_sessions, self.manual_test_sessions,
                  self.library_sessions)
        seed_blocks = (self.sessions + self.library_sessions, self.test_sessions, self.manual_sessions,
                       self.manual_test_sessions)  # the world seeds each block of splits uses
        if min(counts) < 0 or max(seed_blocks) > MANUAL_SEED_OFFSET:  # beyond it, two blocks would share world seeds
            raise ConfigError(f"activity training session counts must be in [0, {MANUAL_SEED_OFFSET}], sessions + "
                              f"library_sessions too (sessions, test_sessions, manual_sessions, "
                              f"manual_test_sessions, library_sessions = {counts})")

    def _specs(self, count: int, seed: int, held_out: bool = False, manual: bool = False) -> list[SessionSpec]:
        out = []
        n_look, n_start, n_size, n_fps = len(self.looks), len(self.starts), len(self.sizes), len(self.fps_values)
        n_cond = len(self.conditions)
        for k in range(count):
            if held_out:
                look, start, size, fps = k % n_look, k % n_start, (k + k // n_start) % n_size, k % n_fps
                cond = (k + k // n_look) % n_cond
            else:
                look, start = k % n_look, (k // n_look) % n_start
                size, fps = (k // (n_look * n_start)) % n_size, (k // (n_look * n_start * n_size)) % n_fps
                cond = (k // (n_look * n_start * n_size * n_fps)) % n_cond
            w, h = self.sizes[size]
            out.append(SessionSpec(seed + k, self.looks[look], self.minutes, int(w), int(h),
                                   float(self.fps_values[fps]), float(self.starts[start]), manual,
                                   float(self.conditions[cond])))
        return out

    def _library_specs(self) -> list[SessionSpec]:
        from harvestsim.video import RenderConfig

        look = RenderConfig()
        return [SessionSpec(self.seed + self.sessions + k, look.look, self.minutes, look.width, look.height,
                            float(look.fps), float(self.starts[k % len(self.starts)]),
                            conditions=float(self.conditions[k % len(self.conditions)]))
                for k in range(self.library_sessions)]

    def split(self) -> tuple[list[SessionSpec], list[SessionSpec]]:
        """(fit, held-out) sessions; they never share a world seed."""
        return ([*self._specs(self.sessions, self.seed), *self._library_specs(),
                 *self._specs(self.manual_sessions, self.seed + MANUAL_SEED_OFFSET, manual=True)],
                [*self._specs(self.test_sessions, self.seed + TEST_SEED_OFFSET, held_out=True),
                 *self._specs(self.manual_test_sessions, self.seed + TEST_SEED_OFFSET + MANUAL_SEED_OFFSET,
                              held_out=True, manual=True)])

    def fit_params(self) -> dict:
        """What ``fit_on`` takes from the recipe besides the rows and ``window``: weighting, threshold, estimator
        size."""
        return {"weighting": self.weighting, "threshold": self.threshold, "np_threshold": self.np_threshold,
                "max_iter": self.max_iter, "max_leaf_nodes": self.max_leaf_nodes}

    @classmethod
    def from_record(cls, record: dict) -> TrainingSpec:
        """The spec a model's ``training_data`` record (``describe``) was made from, e.g. to rebuild the shipped
        model's held-out sessions; a :class:`UserInputError` when the record does not give back its own sessions."""
        try:
            spec = cls(sessions=record["sessions"], test_sessions=record["test_sessions"], minutes=record["minutes"],
                       seed=record["seed"], looks=tuple(record["looks"]),
                       sizes=tuple(tuple(int(v) for v in s.split("x")) for s in record["sizes"]),
                       fps_values=tuple(record["fps"]), starts=tuple(record["starts_m"]), detector=record["detector"],
                       window=WindowConfig(**record["window"]), manual_sessions=record["manual_sessions"],
                       manual_test_sessions=record["manual_test_sessions"],
                       library_sessions=record["library_sessions"], weighting=record["weighting"],
                       threshold=record["threshold"], np_threshold=record.get("np_threshold"),
                       max_iter=record["max_iter"], max_leaf_nodes=record["max_leaf_nodes"],
                       conditions=record.get("conditions", 1.0))
        except (KeyError, TypeError, ValueError, ConfigError) as exc:
            raise UserInputError(f"activity model training record is incomplete or invalid ({exc})") from None
        described = spec.describe()
        if any(described[k] != record.get(k, described[k]) for k in ("fit", "held_out")):
            raise UserInputError("activity model training record names other sessions than its recipe gives today")
        return spec

    def describe(self) -> dict:
        fit, test = self.split()
        return {"sessions": self.sessions, "test_sessions": self.test_sessions, "minutes": self.minutes,
                "seed": self.seed, "looks": list(self.looks), "sizes": [f"{w}x{h}" for w, h in self.sizes],
                "fps": list(self.fps_values), "starts_m": list(self.starts), "detector": self.detector,
                "window": self.window.to_dict(), "scenario": "paper-condensed (perception.default_library)",
                "manual_sessions": self.manual_sessions, "manual_test_sessions": self.manual_test_sessions,
                "library_sessions": self.library_sessions, "weighting": self.weighting, "threshold": self.threshold,
                "np_threshold": self.np_threshold, "conditions": list(self.conditions),
                "max_iter": self.max_iter, "max_leaf_nodes": self.max_leaf_nodes,
                "fit": [s.name for s in fit],
                "held_out": [s.name for s in test]}


def session_scenario(spec: SessionSpec):
    """The world a session films: the default library's condensed scenario; for a manual session without robots,
    the crew carrying every full tray to the station at once."""
    from ..default_library import condensed_scenario

    scenario = condensed_scenario()
    if spec.manual:
        scenario = scenario.replace(robots=scenario.robots.replace(n_robots=0),
                                    pickers=scenario.pickers.replace(manual_wait_s=0.0))
    return scenario


def render_session(spec: SessionSpec, root: str | Path) -> Path:
    """Render (or reuse) one session under ``root``; returns its labelled-video directory."""
    from harvestsim.dataset import load_video
    from harvestsim.video.datasets import generate_library_dataset
    from harvestsim.world import simulate_activity_timelines

    out = Path(root) / spec.name
    video_dir = out / "session_00"
    try:
        load_video(video_dir)
        return video_dir
    except (DatasetError, OSError):
        pass
    timelines = simulate_activity_timelines(session_scenario(spec), spec.minutes * 60.0, spec.seed, fps=spec.fps,
                                            start_within_m=spec.start_within_m)
    generate_library_dataset(out, minutes=spec.minutes, seed=spec.seed, timelines=timelines,
                             config=spec.render_config(), progress=False)
    return video_dir


@dataclass(frozen=True)
class SessionRows:
    """One perceived session, per frame and labelled picker: window rows and what scoring needs."""

    name: str
    look: str
    fps: float
    gt_activity: np.ndarray  # (n, p) int8
    detected: np.ndarray  # (n, p) bool
    mor_height: np.ndarray  # (n, p) float32
    windows: np.ndarray  # (n, p, W) float32
    descriptors: np.ndarray  # (n, p, D) float32 (for the paper classifier on the same frames)
    frame_features: np.ndarray | None = None  # (n, p, F) float32

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, y) of the detected picker-frames."""
        return self.windows[self.detected], self.gt_activity[self.detected]

    def fl(self, model: ActivityClassifier) -> np.ndarray:
        """FL (n, p) from ``model`` on the recorded window rows (what the pipeline computes live)."""
        out = np.full(self.detected.shape, -1, np.int8)
        out[self.detected] = model.predict(self.windows[self.detected])
        return out


class WindowsOnly:
    """A window "classifier" that answers nothing: run_pipeline records windows of these lengths, FL stays -1."""

    inputs = "windows"

    def __init__(self, window: WindowConfig) -> None:
        self.window = window

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        return np.full((len(x), len(SUBACTIVITIES)), np.nan)

    def labels_from_proba(self, proba: np.ndarray) -> np.ndarray:
        return np.full(len(proba), -1, np.int8)


def perceive_session(video_dir: str | Path, look: str, detector: str = "background",
                     window: WindowConfig | None = None) -> SessionRows:
    """Run the pipeline (no classifier) and keep the window rows of the labelled pickers."""
    from harvestsim.dataset import load_video

    from ..pipeline import PipelineConfig, run_pipeline

    video = load_video(video_dir)
    res = run_pipeline(video, PipelineConfig(detector=detector), None if window is None else WindowsOnly(window),
                       progress=False)
    name = Path(video_dir).parent.name
    return SessionRows(name, look, res.fps, res.gt_activity, res.detected, res.mor_height, res.window_features,
                       res.descriptors, res.frame_features)


def _render_and_perceive(spec: SessionSpec, root: Path, detector: str, window: WindowConfig) -> SessionRows:
    return perceive_session(render_session(spec, root), spec.look, detector, window)


def build_sessions(specs: Sequence[SessionSpec], root: str | Path, detector: str = "background",
                   window: WindowConfig | None = None, jobs: int = 1, progress: bool = True) -> list[SessionRows]:
    """Render and perceive every session (over ``jobs`` processes; each depends only on its spec)."""
    window = window or WindowConfig()
    return run_jobs(_render_and_perceive, [(s, Path(root), detector, window) for s in specs], jobs=jobs,
                    desc="activity sessions", progress=progress, unit="session")


def stack_rows(sessions: Sequence[SessionRows]) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = zip(*(s.rows() for s in sessions), strict=True)
    return np.concatenate(xs), np.concatenate(ys)


def confusion_of(sessions: Sequence[SessionRows], model: ActivityClassifier) -> FlConfusion:
    """FL confusion of ``model`` over ``sessions`` (per sub-activity and MOR-height band)."""
    fl = np.concatenate([s.fl(model).ravel() for s in sessions])
    gt = np.concatenate([s.gt_activity.ravel() for s in sessions])
    h = np.concatenate([s.mor_height.ravel() for s in sessions])
    return fl_confusion(gt, fl, h)


@dataclass(frozen=True)
class TrainReport:
    model: ActivityClassifier
    fit_score: FlConfusion
    test_score: FlConfusion
    fit_sessions: tuple[str, ...]
    test_sessions: tuple[str, ...]


def choose_threshold(sessions: Sequence[SessionRows], seed: int = 0, window: WindowConfig | None = None,
                     folds: int = 3, rule: str = "cv", **params) -> tuple[float, float]:
    """The P(picking) threshold chosen on out-of-fold predictions, folds by session (each session's frames are
    predicted by a model that never saw that session): ``cv`` the best balanced accuracy, ``cv-pick-idle`` the
    grid point where picking's and idle's accuracies are closest (equal errors on the pair dispatch depends on);
    (threshold, out-of-fold balanced accuracy there). Fewer than two sessions (or, for ``cv-pick-idle``, no picking or
    no idle frame): 0.5 and NaN."""
    if rule not in THRESHOLD_RULES:
        raise ConfigError(f"activity threshold rule {rule!r}: a number in (0, 1) or one of "
                          f"{', '.join(THRESHOLD_RULES)}")
    k = min(folds, len(sessions))
    if k < 2:
        return 0.5, float("nan")
    groups = [list(sessions[i::k]) for i in range(k)]
    probs, truth = [], []
    for i in range(k):
        rest = [s for j in range(k) if j != i for s in groups[j]]
        model = ActivityClassifier(window=window, seed=seed, **params).fit(*stack_rows(rest))
        for s in groups[i]:
            x, y = s.rows()
            probs.append(model.predict_proba(x)[:, 0])
            truth.append(y)
    p, y = np.concatenate(probs), np.concatenate(truth)
    ok = np.isfinite(p) & (y >= 0)
    p, y = p[ok], y[ok]
    scores = np.array([fl_confusion(y, (p > th).astype(np.int8)).balanced_accuracy for th in THRESHOLD_GRID])
    if rule == "cv":
        best = int(np.nanargmax(scores))
    else:
        picking, idle = p[y == ACTIVITY_CODES[Activity.PICKING]], p[y == ACTIVITY_CODES[Activity.IDLE]]
        if not picking.size or not idle.size:  # nothing to equalise: the weights' own decision point
            return 0.5, float("nan")
        gap = [abs(np.mean(picking > th) - np.mean(idle <= th)) for th in THRESHOLD_GRID]
        best = int(np.argmin(gap))
    return float(THRESHOLD_GRID[best]), float(scores[best])


def fit_on(sessions: Sequence[SessionRows], seed: int = 0, window: WindowConfig | None = None,
           metadata: dict | None = None, threshold: float | str = 0.5, np_threshold: float | None = None,
           **params) -> ActivityClassifier:
    """Fit on every session's rows. ``threshold``: P when P(picking) > it; 0.5 by default, where the sample
    weights (``weighting``) put the decision. ``"cv"`` / ``"cv-pick-idle"`` pick it by session-grouped
    cross-validation instead (``choose_threshold``); measured on the shipped recipe with ``pnp`` weighting, ``cv``
    chose 0.8, which was worse on held-out sessions (balanced accuracy 0.868 against 0.904 at 0.5): models fitted
    on two thirds of the sessions are less sure of picking than the final one. ``params``:
    settings of ``ActivityClassifier`` (e.g. ``min_samples_leaf``, ``weighting``). ``np_threshold``: NP only at or
    below it (undecided up to the threshold; clipped to the threshold when the rule chose a lower one)."""
    info = dict(metadata or {})
    if isinstance(threshold, str):
        rule = threshold
        threshold, cv_score = choose_threshold(sessions, seed, window, rule=rule, **params)
        info["threshold_rule"] = THRESHOLD_RULES[rule] if cv_score == cv_score else \
            f"0.5: {rule} needs two or more fit sessions (and, for cv-pick-idle, picking and idle frames)"
        info["threshold_cv_balanced_accuracy"] = cv_score
    x, y = stack_rows(sessions)
    model = ActivityClassifier(window=window, seed=seed, threshold=float(threshold),
                               np_threshold=band_within(np_threshold, threshold), **params)
    return model.fit(x, y, metadata=info)


def train_activity_model(spec: TrainingSpec, data_dir: str | Path, seed: int = 0, jobs: int = 1,
                         progress: bool = True) -> TrainReport:
    """Render + perceive the spec's sessions under ``data_dir``, fit on the fit split, score both splits."""
    fit_specs, test_specs = spec.split()
    sessions = build_sessions([*fit_specs, *test_specs], data_dir, spec.detector, spec.window, jobs, progress)
    return fit_and_score(sessions[: len(fit_specs)], sessions[len(fit_specs) :], seed, spec.window,
                         {"training_data": spec.describe()}, **spec.fit_params())


def fit_and_score(fit_rows: Sequence[SessionRows], test_rows: Sequence[SessionRows], seed: int,
                  window: WindowConfig, metadata: dict, **params) -> TrainReport:
    """Fit on ``fit_rows`` (``fit_on``), score both splits, record the held-out score in the model's metadata."""
    model = fit_on(fit_rows, seed, window, metadata, **params)
    fit_score = confusion_of(fit_rows, model)
    test_score = confusion_of(test_rows, model) if test_rows else fl_confusion(np.zeros(0), np.zeros(0))
    model.metadata["held_out_score"] = test_score.as_dict()
    if model.np_threshold is not None:  # what the undecided band does: the same held-out frames without it
        model.metadata["np_threshold_rule"] = SHIPPED_NP_THRESHOLD_RULE \
            if model.np_threshold == SHIPPED_NP_THRESHOLD else "given (np_threshold)"
        if test_rows:
            without = copy.copy(model)
            without.np_threshold = None
            model.metadata["held_out_score_without_band"] = confusion_of(test_rows, without).as_dict()
    model.metadata["fit_balanced_accuracy"] = fit_score.balanced_accuracy
    return TrainReport(model, fit_score, test_score, tuple(s.name for s in fit_rows),
                       tuple(s.name for s in test_rows))


def with_size(spec: TrainingSpec, width: int, height: int, fps: float | None = None) -> TrainingSpec:
    """The same sessions at one other resolution (and frame rate)."""
    return replace(spec, sizes=((width, height),), fps_values=spec.fps_values if fps is None else (fps,))
