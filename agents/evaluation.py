"""Score agents on tray-collection latency: seeded episodes, per-episode metrics, mean ± 95 % CI."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from tqdm import tqdm

from envs.tray_dispatch import TrayDispatchEnv
from harvestsim.atomic import atomic_write_csv, atomic_write_json, strict_json
from harvestsim.world import ScenarioConfig, resolve_scenario, scenario_label, scenario_to_dict

from .registry import agent_class, make_agent


@dataclass(frozen=True)
class EvaluationSpec:
    """What to evaluate: agent × scenario × observation source × seeds."""

    agent: str = "bfl"
    scenario: str | ScenarioConfig = "polytunnel"  # a preset name or a config (overrides, scenario file)
    obs: str = "confusion"
    obs_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 10
    seed: int = 0
    episode_s: float = 3600.0
    decision_interval_s: float = 5.0


@dataclass(frozen=True)
class EvaluationResult:
    spec: EvaluationSpec
    episodes: list[dict[str, float]]  # one metrics dict per episode, in seed order

    def summary(self) -> dict[str, dict[str, float]]:
        """Per metric: mean, 95 % CI half-width (Student t over episodes), n (episodes with a value)."""
        out: dict[str, dict[str, float]] = {}
        for key in self.episodes[0]:
            values = np.array([e[key] for e in self.episodes], dtype=float)
            out[key] = mean_ci(values)
        return out


def mean_ci(values: np.ndarray, confidence: float = 0.95) -> dict[str, float]:
    """Mean and the half-width of its ``confidence`` interval, ignoring NaNs (no CI for n < 2)."""
    values = values[~np.isnan(values)]
    n = values.size
    if n == 0:
        return {"mean": math.nan, "ci95": math.nan, "n": 0}
    mean = float(values.mean())
    if n < 2:
        return {"mean": mean, "ci95": math.nan, "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * values.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "ci95": half, "n": n}


def paired_difference(a: np.ndarray, b: np.ndarray, confidence: float = 0.95) -> dict[str, float]:
    """``a - b`` paired by seed (pairs with a NaN dropped): mean and CI half-width, the Wilcoxon signed-rank p (1.0
    when no pair differs) and in how many pairs ``a`` is lower."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    keep = ~(np.isnan(a) | np.isnan(b))
    a, b = a[keep], b[keep]
    p = float(stats.wilcoxon(a, b).pvalue) if np.any(a != b) else 1.0
    return {**mean_ci(a - b, confidence), "wilcoxon_p": p, "lower": int((a < b).sum())}


def make_env(spec: EvaluationSpec, **env_kwargs: Any) -> TrayDispatchEnv:
    """The env an agent is scored in (with the agent's own scenario overrides, e.g. NoRobots)."""
    scenario = resolve_scenario(spec.scenario)
    overrides = agent_class(spec.agent).picker_overrides
    if overrides:
        scenario = scenario.replace(pickers=scenario.pickers.replace(**overrides))
    return TrayDispatchEnv(
        scenario=scenario,
        obs_source=spec.obs,
        obs_kwargs=dict(spec.obs_kwargs),
        episode_s=spec.episode_s,
        decision_interval_s=spec.decision_interval_s,
        **env_kwargs,
    )


def run_episode(env: TrayDispatchEnv, agent: Any, seed: int) -> dict[str, float]:
    """Play one episode with ``agent.predict``; return its metrics dict (per-tray latencies: ``env.world``)."""
    obs, _ = env.reset(seed=seed)
    if hasattr(agent, "reset"):
        agent.reset()
    if hasattr(agent, "seed_episode"):  # every episode seeded on its own: same result in any order, any worker
        agent.seed_episode(seed)
    start = True
    while True:
        action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info["episode_metrics"]


def evaluate(spec: EvaluationSpec, progress: bool = True, execution: Any = None) -> EvaluationResult:
    """Run ``spec.episodes`` episodes with seeds ``seed, seed + 1, ...``; with a parallel ``execution``
    (:class:`harvestsim.parallel.Execution`) one job per episode, replay streams shared through the backend."""
    desc = f"{spec.agent} on {scenario_label(spec.scenario)}/{spec.obs}"
    seeds = [spec.seed + k for k in range(spec.episodes)]
    if execution is None or not execution.parallel:
        env = make_env(spec)
        agent = make_agent(spec.agent, env, seed=spec.seed)
        episodes = [run_episode(env, agent, s) for s in tqdm(seeds, desc=desc, disable=not progress, unit="ep",
                                                             leave=False)]
        return EvaluationResult(spec, episodes)
    from harvestsim.parallel import run_jobs

    from .tasks import library_streams, play_episode

    streams = library_streams(spec.obs, spec.obs_kwargs)
    rows = run_jobs(play_episode, [(spec, s, streams) for s in seeds], desc=desc, progress=progress, unit="ep",
                    backend=execution)
    return EvaluationResult(spec, [r["metrics"] for r in rows])


def write_results(results: Sequence[EvaluationResult], out_dir: Path) -> tuple[Path, Path]:
    """Per-episode CSV and a summary JSON for one or more evaluations; returns both paths."""
    rows = []
    for res in results:
        for k, ep in enumerate(res.episodes):
            rows.append(
                {
                    "agent": res.spec.agent,
                    "scenario": scenario_label(res.spec.scenario),
                    "obs": res.spec.obs,
                    "seed": res.spec.seed + k,
                    **ep,
                }
            )
    csv_path, json_path = out_dir / "episodes.csv", out_dir / "summary.json"
    atomic_write_csv(csv_path, rows, restval="")  # every row's keys: sources add their own metrics (replay_*)
    summary = [
        {
            "agent": r.spec.agent,
            "scenario": scenario_label(r.spec.scenario),
            "scenario_config": scenario_to_dict(resolve_scenario(r.spec.scenario)),
            "obs": r.spec.obs,
            "obs_kwargs": r.spec.obs_kwargs,
            "episodes": r.spec.episodes,
            "seed": r.spec.seed,
            "metrics": r.summary(),
        }
        for r in results
    ]
    atomic_write_json(json_path, summary)
    return csv_path, json_path


json_safe = strict_json  # NaN and infinities become None (JSON has no NaN); kept for callers of the old name


TABLE_COLUMNS = (
    ("latency_mean_s", "latency mean s", "{:.1f}"),
    ("latency_p50_s", "p50 s", "{:.1f}"),
    ("latency_p95_s", "p95 s", "{:.1f}"),
    ("picker_efficiency", "efficiency", "{:.3f}"),
    ("trays_per_hour", "trays/h", "{:.1f}"),
    ("robot_utilisation", "robot util.", "{:.2f}"),  # near 1: latency is set by robot capacity, not perception
    ("false_dispatches", "false disp.", "{:.1f}"),
    ("open_calls", "open calls", "{:.1f}"),
    ("manual_trays", "manual", "{:.1f}"),
)


def format_table(results: Sequence[EvaluationResult]) -> str:
    """A readable table: one row per evaluation, each cell ``mean ± 95 % CI`` over episodes."""
    header = ["agent", "obs", *(label for _, label, _ in TABLE_COLUMNS)]
    body = []
    for res in results:
        summary = res.summary()
        cells = [res.spec.agent, res.spec.obs]
        for key, _, fmt in TABLE_COLUMNS:
            s = summary[key]
            if math.isnan(s["mean"]):
                cells.append("–")
            elif math.isnan(s["ci95"]):
                cells.append(fmt.format(s["mean"]))
            else:
                cells.append(f"{fmt.format(s['mean'])} ± {fmt.format(s['ci95'])}")
        body.append(cells)
    return text_table(header, body)


def text_table(header: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    """Left-aligned columns as wide as their longest cell, the header underlined with dashes."""
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in body]
    return "\n".join(lines)
