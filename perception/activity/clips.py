"""The temporal classifier fitted on paper-preset clips (mixed by default; 4-6 s each), the domain of
``reproduce-paper``'s mixed set: the session-fitted default has rarely seen a clip open cold or switch activity
twice in five seconds, and there it is right on 73 % of the frames, 26 % in the half second after a switch.

Clips are drawn by ``harvestsim.video.datasets.generate_paper_dataset`` with world seeds far from the ones
``reproduce-paper`` uses (seed 0 by default): fit seeds ``first_seed .. first_seed + seeds - 1``, held-out seeds the
``test_seeds`` after them (their mixed clips are scored). The windows add the fast means (``WindowConfig.fast_s``),
which see a switch about a second before the 1.5 s window has turned over.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from harvestsim.errors import ConfigError
from harvestsim.video.fingerprint import renderer_fingerprint

from .training import SessionRows, TrainReport, fit_and_score, perceive_session
from .weighting import check_weighting
from .windows import WindowConfig

CLIP_DATASETS = ("picking", "unloading", "mixed")


@dataclass(frozen=True)
class ClipTrainingSpec:
    """Which paper-preset clip sets to draw and how to fit: the ``datasets`` sets of the fit seeds (mixed only by
    default: adding picking + unloading scored 89.6 % instead of 92.7 % on the held-out mixed clips), the mixed set
    of the held-out seeds. ``videos_per_dataset`` / ``frame_range`` as in ``generate_paper_dataset``."""

    first_seed: int = 1000
    seeds: int = 32
    test_seeds: int = 4
    datasets: tuple[str, ...] = ("mixed",)
    videos_per_dataset: int | None = None
    frame_range: tuple[int, int] = (40, 60)
    detector: str = "background"
    window: WindowConfig = field(default_factory=lambda: WindowConfig(fast_s=0.5))
    min_samples_leaf: int = 200
    max_iter: int = 150
    weighting: str = "pnp"  # the shipped clip model's: P and NP halves (perception.activity.weighting)

    def __post_init__(self) -> None:
        check_weighting(self.weighting, "clip training")
        if self.first_seed < 0 or self.seeds < 1 or self.test_seeds < 0:
            raise ConfigError(f"clip training needs first_seed >= 0, seeds >= 1, test_seeds >= 0 (got "
                              f"{self.first_seed}, {self.seeds}, {self.test_seeds})")
        if not self.datasets or any(d not in CLIP_DATASETS for d in self.datasets):
            raise ConfigError(f"clip training datasets {self.datasets!r}: each must be one of "
                              f"{', '.join(CLIP_DATASETS)}")

    @property
    def fit_seeds(self) -> tuple[int, ...]:
        return tuple(range(self.first_seed, self.first_seed + self.seeds))

    @property
    def held_out_seeds(self) -> tuple[int, ...]:
        start = self.first_seed + self.seeds
        return tuple(range(start, start + self.test_seeds))

    def describe(self) -> dict:
        return {"kind": "paper-preset clips", "fit_seeds": list(self.fit_seeds),
                "held_out_seeds": list(self.held_out_seeds), "datasets": list(self.datasets),
                "held_out_datasets": ["mixed"], "videos_per_dataset": self.videos_per_dataset,
                "frame_range": list(self.frame_range), "detector": self.detector, "window": self.window.to_dict(),
                "min_samples_leaf": self.min_samples_leaf, "max_iter": self.max_iter, "weighting": self.weighting}


def clip_set_dir(root: str | Path, seed: int, kind: str, spec: ClipTrainingSpec) -> Path:
    """Where seed ``seed``'s ``kind`` clips live (each kind draws from its own stream, so a set drawn alone is the
    set drawn with the others; the renderer's hash in the name: a changed renderer draws them again)."""
    size = "" if spec.videos_per_dataset is None else f"-v{spec.videos_per_dataset}"
    lo, hi = spec.frame_range
    return Path(root) / f"paper-seed{seed}-{kind}{size}-f{lo}-{hi}-r{renderer_fingerprint()}"


def perceive_clip_set(seed: int, datasets: Sequence[str], spec: ClipTrainingSpec, root: Path) -> list[SessionRows]:
    """Draw (or reuse) one seed's clip sets and perceive every clip (``perceive_session``), keeping its window rows."""
    from harvestsim.dataset import find_videos
    from harvestsim.video.datasets import generate_paper_dataset

    rows = []
    for kind in datasets:
        out = clip_set_dir(root, seed, kind, spec)
        if not (out / "summary.json").exists():  # written last: a half-drawn set is drawn again
            generate_paper_dataset(out, seed=seed, videos_per_dataset=spec.videos_per_dataset,
                                   frame_range=spec.frame_range, datasets=(kind,), progress=False)
        for d in find_videos(out / kind):
            clip = perceive_session(d, "polytunnel", spec.detector, spec.window)
            rows.append(replace(clip, name=f"seed{seed}/{kind}/{d.name}"))
    return rows


def train_clip_model(spec: ClipTrainingSpec, data_dir: str | Path, seed: int = 0, jobs: int = 1,
                     progress: bool = True) -> TrainReport:
    """Draw + perceive the spec's clips under ``data_dir``, fit on the fit seeds, score the held-out mixed clips."""
    from harvestsim.parallel import run_jobs

    root = Path(data_dir)
    args = [(s, spec.datasets, spec, root) for s in spec.fit_seeds] + \
           [(s, ("mixed",), spec, root) for s in spec.held_out_seeds]
    per_seed = run_jobs(perceive_clip_set, args, jobs=jobs, desc="paper-preset clip sets", progress=progress,
                        unit="seed")
    return fit_and_score([r for rows in per_seed[: spec.seeds] for r in rows],
                         [r for rows in per_seed[spec.seeds :] for r in rows], seed, spec.window,
                         {"training_data": spec.describe()}, min_samples_leaf=spec.min_samples_leaf,
                         max_iter=spec.max_iter, weighting=spec.weighting)
