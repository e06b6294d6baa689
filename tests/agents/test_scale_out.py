"""Issue 15: the same results on every execution backend (serial, process pool, Ray), fault tolerance on Ray,
the journal and library cache on Ray, data through the object store, `harvestsim tune` and `train --config`.

One small local Ray (2 CPUs) serves the whole module; tasks are tiny.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from agents.benchmark import BenchmarkSpec, perception_rates, run_benchmark, write_outputs
from agents.sweep import SweepSpec, assemble, cell_specs, run_sweep, sweep_cell, write_sweep
from harvestsim.cli import main
from harvestsim.errors import UserInputError
from harvestsim.parallel import Execution, Shared, run_jobs

SWEEP = SweepSpec(agent="bfl", scenario="paper", sensitivities=(0.6, 0.9), specificities=(0.7, 1.0), seeds=2,
                  episode_s=300.0)


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield Execution(backend="ray", jobs=2)
    if started:
        ray.shutdown()


def _csv(spec: SweepSpec, execution: Execution, out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    return write_sweep(run_sweep(spec, progress=False, execution=execution), out, None)["csv"].read_text()


def test_sweep_csv_identical_serial_pool_and_ray(ray_local, tmp_path: Path) -> None:
    serial = _csv(SWEEP, Execution(), tmp_path / "serial")
    assert serial.count("\n") == 5 and "nan" not in serial.lower()
    assert _csv(SWEEP, Execution(jobs=2), tmp_path / "pool") == serial
    assert _csv(SWEEP, ray_local, tmp_path / "ray") == serial


def _die_once(marker: str, *job):
    """A sweep cell whose first attempt kills its own worker process (as a crashed or pre-empted node would)."""
    path = Path(marker)
    if not path.exists():
        path.write_text(str(os.getpid()))
        os._exit(1)
    return sweep_cell(*job)


def test_killed_ray_worker_is_retried_with_identical_results(ray_local, tmp_path: Path) -> None:
    import ray.cloudpickle

    import tests.agents.test_scale_out as this

    ray.cloudpickle.register_pickle_by_value(this)  # the workers need not import the test module
    cells = cell_specs(SWEEP)
    seeds = tuple(SWEEP.seed + k for k in range(SWEEP.seeds))
    marker = tmp_path / "died"
    values = run_jobs(_die_once, [(str(marker), ev, seeds) for _, _, ev in cells], progress=False,
                      backend=ray_local)
    assert marker.exists() and int(marker.read_text()) != os.getpid()  # a worker (not this process) died
    out = tmp_path / "ray"
    out.mkdir()
    assert write_sweep(assemble(SWEEP, cells, values), out, None)["csv"].read_text() == _csv(
        SWEEP, Execution(), tmp_path / "serial")


def test_a_failing_job_raises_its_own_error_on_ray(ray_local) -> None:
    with pytest.raises(UserInputError, match="bad cell"):
        run_jobs(_raise, [("bad cell",)], progress=False, backend=ray_local)


def _raise(message: str) -> None:
    raise UserInputError(message)


def _read_only(array: np.ndarray) -> tuple[bool, float]:
    return bool(array.flags.writeable), float(array.sum())


def test_shared_values_reach_ray_tasks_through_the_object_store(ray_local) -> None:
    import ray.cloudpickle

    import tests.agents.test_scale_out as this

    ray.cloudpickle.register_pickle_by_value(this)
    data = Shared(np.arange(200_000, dtype=np.float64))
    out = run_jobs(_read_only, [(data,)] * 3, progress=False, backend=ray_local)
    # a numpy array read from Ray's shared-memory object store is a read-only view, not a private copy
    assert out == [(False, float(data.value.sum()))] * 3
    assert run_jobs(_read_only, [(data,)], progress=False) == [(True, float(data.value.sum()))]


def test_benchmark_on_ray_matches_serial_and_resumes_from_its_journal(ray_local, tiny_library, tmp_path: Path
                                                                      ) -> None:
    root, name, *_ = tiny_library
    rates = perception_rates(name, str(root))
    spec = BenchmarkSpec(name="t", scenario="paper", agents=("bfl:nearest", "random"), seeds=2, episode_s=300.0,
                         library=name, cache_dir=str(root), ladder=())
    serial_out, ray_out = tmp_path / "serial", tmp_path / "ray"
    serial = write_outputs(spec, run_benchmark(spec, serial_out, rates, progress=False), rates, serial_out)
    rows = run_benchmark(spec, ray_out, rates, progress=False, execution=ray_local)
    assert write_outputs(spec, rows, rates, ray_out)["csv"].read_text() == serial["csv"].read_text()
    # a driver killed mid-run: the journal holds 5 finished episodes and a line cut short
    journal = ray_out / "episodes.jsonl"
    lines = journal.read_text().splitlines()
    assert len(lines) == 12  # 2 agents x 3 sources x 2 seeds
    journal.write_text("\n".join(lines[:5]) + "\n" + lines[5][:40])
    again = run_benchmark(spec, ray_out, rates, progress=False, execution=ray_local)
    assert len([x for x in journal.read_text().splitlines() if x.startswith("{")]) == 13  # 7 re-run, 1 stub
    assert write_outputs(spec, again, rates, ray_out)["csv"].read_text() == serial["csv"].read_text()


def test_library_build_on_ray_fills_the_same_cache(ray_local, tiny_library, tmp_path: Path) -> None:
    from perception.library import build_library, load_library

    _, _, videos, calibration = tiny_library
    report = build_library(videos, calibration, detector="oracle", name="tiny", root=tmp_path, progress=False,
                           execution=ray_local)
    assert report.built == len(videos) and report.hits == 0
    again = build_library(videos, calibration, detector="oracle", name="tiny", root=tmp_path, progress=False,
                          execution=ray_local)
    assert again.built == 0 and again.hits == len(videos)  # the cache written by the Ray workers is reused
    serial = load_library("tiny", tiny_library[0])
    for a, b in zip(load_library("tiny", tmp_path), serial, strict=True):
        assert a.key == b.key and np.array_equal(a.fl, b.fl) and np.array_equal(a.gt_class, b.gt_class)


def test_backend_input_errors_are_one_line_exit_2(tmp_path: Path, capsys) -> None:
    with pytest.raises(UserInputError, match="unknown execution backend 'dask'"):
        Execution(backend="dask")
    common = ["evaluate", "--obs", "oracle", "--episodes", "1", "--out", str(tmp_path / "e"), "--no-progress"]
    for extra, text in (
        (["--backend", "dask"], "unknown execution backend 'dask' (allowed: process, ray)"),
        (["--ray-address", "auto"], "--ray-address applies to --backend ray"),
        (["--backend", "ray", "--ray-address", "127.0.0.1:1"], "no Ray head answers there"),
        (["--backend", "ray", "--ray-address", "not an address"], "expected auto or HOST:PORT"),
    ):
        assert main([*common, *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert text in err and len(err.splitlines()) == 1, err


def test_train_config_file_rejects_unknown_fields(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"learning_rate": 1e-3, "learning_rat": 1e-3}))
    assert main(["train", "--config", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "unknown field 'learning_rat'" in err and str(bad) in err


def test_tune_saves_a_best_config_that_train_reads(ray_local, tmp_path: Path) -> None:
    from agents.learned.config import TrainConfig
    from agents.learned.tune import BEST_FILE, TuneSpec, tune_ppo
    from harvestsim.cli.train_extras import config_from_file

    base = TrainConfig(algo="ppo", scenario="paper", obs="oracle", timesteps=64, episode_s=300.0, eval_every=32,
                       eval_episodes=1, n_steps=32, batch_size=32, n_epochs=1)
    space = (("learning_rate", ("loguniform", 1e-4, 1e-3)), ("n_steps", ("choice", 16, 32)),
             ("gamma", ("choice", 0.98, 0.99)), ("ent_coef", ("choice", 0.0, 0.01)), ("net_size", ("choice", 8, 16)))
    summary = tune_ppo(base, tmp_path, TuneSpec(trials=2, space=space), progress=False)
    assert len(summary["trials"]) == 2 and not summary["errors"]
    assert any((tmp_path / "tune").rglob("checkpoint_*"))  # Tune kept the trials' checkpoints
    best = summary["best"]
    cfg = config_from_file(tmp_path / BEST_FILE, TrainConfig())  # what `train --config best.json` builds
    assert cfg == replace(cfg, learning_rate=best["learning_rate"], n_steps=best["n_steps"], gamma=best["gamma"],
                          ent_coef=best["ent_coef"], net_arch=(best["net_size"],) * 2)
    assert (cfg.algo, cfg.scenario, cfg.obs, cfg.timesteps) == ("ppo", "paper", "oracle", 64)


def test_train_seeds_writes_one_run_per_seed_and_reuses_finished_ones(tmp_path: Path, capsys) -> None:
    out = tmp_path / "runs"
    command = ["train", "--algo", "ppo", "--obs", "oracle", "--scenario", "paper", "--timesteps", "32", "--n-steps",
               "32", "--batch-size", "32", "--eval-every", "32", "--eval-episodes", "1", "--shift-minutes", "5",
               "--seeds", "2", "--seed", "3", "--out", str(out), "--no-progress"]
    assert main(command) == 0
    summary = json.loads((out / "seeds.json").read_text())
    assert [r["seed"] for r in summary["seeds"]] == [3, 4] and all(r["timesteps"] == 32 for r in summary["seeds"])
    assert all((out / f"seed-{s}" / "model.zip").is_file() for s in (3, 4))
    assert json.loads((out / "seed-4" / "config.json").read_text())["seed"] == 4
    capsys.readouterr()
    assert main(command) == 0  # rerun: both seeds are complete, nothing trains again
    assert capsys.readouterr().out.count("(already trained)") == 2
