"""DAgger from a privileged teacher: a policy that sees only perceived observations learns to call robots the
way the oracle dispatcher (which reads the true tray fill) would, before optional PPO fine-tuning.

This is "learning by cheating" (Chen et al. 2019) with DAgger (Ross et al. 2011): the teacher's ground truth is
used only for the training labels; the student's input is the observation any agent gets (perceived FL labels,
robots, fill-time features). Round k rolls every env for ``ROUND_STEPS`` steps, acting as the teacher with
probability ``0.5 ** e`` per step (e: episodes so far) and as the student otherwise, labels every visited state with
the teacher's calls, and fits the actor (cross-entropy) and the critic (discounted normalised returns, so PPO
starts from a value function that matches the policy) on the last rounds' data, with a learning rate that decays
over the rounds (or the time budget). Needs the native vector env and action mode ``call``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from envs.vector.privileged import picking_or_waiting, true_remaining_fill_s
from harvestsim.errors import ConfigError

from ..oracle import oracle_wants_robot
from .vector_fill import BatchedObservations
from .vector_modes import VectorModes

ROUND_STEPS = 120  # decision steps per round (10 simulated minutes); episodes run on across rounds
WINDOW_ROUNDS = 10  # rounds of data the student is fitted on (the newest ones)
MAX_SAMPLES = 150_000  # states kept over those rounds (sub-sampled per round beyond that)
EPOCHS = 1
BATCH = 1024
MIN_UPDATES = 32  # minibatches per round at least: early rounds hold little data, and the student must move fast
FINAL_LR_SHARE = 0.1  # the learning rate decays linearly to this share of imitation_lr over rounds / budget


def vector_parts(venv: Any) -> tuple[VectorModes, Any]:
    """The ``VectorModes`` wrapper and the ``TrayDispatchVectorEnv`` under an SB3 vec env stack."""
    node, modes = venv, None
    for _ in range(12):
        if isinstance(node, VectorModes):
            modes = node
        if modes is not None and hasattr(node, "state") and hasattr(node, "reference"):
            return modes, node
        node = getattr(node, "venv", None) or getattr(node, "env", None)
        if node is None:
            break
    raise ConfigError("imitation needs the native vector env (TrainConfig.vector = 'native')")


class OracleCallTeacher:
    """Per picker 1 = call a robot now, exactly when ``agents.oracle.OracleDispatcher`` would dispatch one:
    the true tray fills within the nearest free robot's travel time (plus one step), or is already full."""

    def __init__(self, modes: VectorModes, inner: Any, lead_s: float = 0.0) -> None:
        if modes.mode != "call":
            raise ConfigError(f"imitation teaches action mode 'call' (the run uses {modes.mode!r})")
        self.modes, self.inner = modes, inner
        robots = inner.scenario.robots
        self.speed, self.capacity = robots.speed_mps, robots.capacity_trays
        self.step_s = inner.reference.decision_interval_s
        self.lead_s = lead_s  # call this much earlier than the oracle (a student that is unsure should)

    def calls(self) -> np.ndarray:
        """(num_envs, n_pickers) int64 teacher actions for the envs' current states."""
        batch = BatchedObservations(self.modes.layout, self.modes._raw)
        remaining = true_remaining_fill_s(self.inner.state)
        free = batch.free_robots(self.capacity)
        nearest = np.where(free[:, :, None], batch.route_distances(), np.inf).min(axis=1)
        travel = np.where(free.any(axis=1)[:, None], nearest / self.speed, np.inf)
        wanted = oracle_wants_robot(remaining, picking_or_waiting(self.inner.state), travel,
                                    self.step_s + self.lead_s, batch.picker("assigned"))
        return wanted.astype(np.int64)


def student_actions(policy: Any, obs: np.ndarray) -> np.ndarray:
    """The policy's deterministic actions for a batch of (normalised) observations: what ``model.predict(obs,
    deterministic=True)`` returns, without its per-call checks and conversions."""
    import torch

    with torch.no_grad():
        return policy.get_distribution(torch.as_tensor(obs, dtype=torch.float32)).mode().numpy()


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, last_values: np.ndarray, gamma: float) -> np.ndarray:
    """(T, N) returns of a rollout: reset at episode ends, bootstrapped with ``last_values`` after step T."""
    out = np.zeros_like(rewards)
    running = last_values.astype(np.float64)
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running * (1.0 - dones[t])
        out[t] = running
    return out


def imitate(model: Any, venv: Any, cfg: Any, deadline: float = math.inf, log: Any = print, pbar: Any = None,
            ) -> list[dict[str, float]]:
    """Run DAgger rounds on ``venv`` (an SB3 VecNormalize over the native vector env) for
    ``cfg.imitation_timesteps`` env steps (all envs together) or until ``deadline`` (``time.monotonic()``);
    returns one row per round."""
    import torch

    modes, inner = vector_parts(venv)
    teacher = OracleCallTeacher(modes, inner, cfg.imitation_lead_s)
    policy = model.policy
    optimiser = torch.optim.Adam(policy.parameters(), lr=cfg.imitation_lr)
    rng = np.random.default_rng(cfg.seed)
    n = venv.num_envs
    episode_steps = max(1, round(cfg.episode_s / cfg.decision_interval_s))
    steps_per_round = min(ROUND_STEPS, episode_steps)
    rounds = max(1, math.ceil(cfg.imitation_timesteps / (n * steps_per_round)))
    keep = MAX_SAMPLES // WINDOW_ROUNDS
    data: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    rows: list[dict[str, float]] = []
    obs = venv.reset()
    t0, start = time.perf_counter(), time.monotonic()
    for k in range(rounds):
        beta = 0.5 ** (k * steps_per_round // episode_steps)  # halved every episode's worth of rounds
        raw, labels, rewards, dones, latencies = [], [], [], [], []
        round_start = time.perf_counter()
        for _ in range(steps_per_round):
            target = teacher.calls()
            raw.append(venv.get_original_obs().copy())
            labels.append(target)
            if beta < 1.0:
                student = student_actions(policy, obs)
                act = np.where((rng.random(n) < beta)[:, None], target, student)
            else:
                act = target
            obs, reward, done, infos = venv.step(act)
            rewards.append(reward)
            dones.append(done)
            latencies += [i["episode_metrics"]["latency_mean_s"] for i in infos if "episode_metrics" in i]
            if pbar is not None:
                pbar.update(n)
        with torch.no_grad():
            last = policy.predict_values(torch.as_tensor(obs, dtype=torch.float32)).numpy().reshape(-1)
        returns = discounted_returns(np.array(rewards), np.array(dones, dtype=float), last, cfg.gamma)
        x, y, g = np.concatenate(raw), np.concatenate(labels), returns.reshape(-1)
        if len(x) > keep:
            pick = rng.choice(len(x), keep, replace=False)
            x, y, g = x[pick], y[pick], g[pick]
        data = [*data[-(WINDOW_ROUNDS - 1):], (x, y, g)]
        done_share = (k + 1) / rounds
        if math.isfinite(deadline):
            done_share = max(done_share, 1.0 - (deadline - time.monotonic()) / max(deadline - start, 1e-9))
        for group in optimiser.param_groups:  # a single round's fit flips borderline calls: settle at the end
            group["lr"] = cfg.imitation_lr * max(FINAL_LR_SHARE, 1.0 - min(done_share, 1.0))
        fit_start = time.perf_counter()
        loss = fit(policy, optimiser, venv, data, rng)
        fit_s = time.perf_counter() - fit_start
        finite = [v for v in latencies if v == v]
        rows.append({"round": k, "beta": beta, "timesteps": (k + 1) * n * steps_per_round,
                     "wall_s": round(time.perf_counter() - t0, 1), "rollout_s": round(fit_start - round_start, 3),
                     "fit_s": round(fit_s, 3), "actor_loss": loss[0], "critic_loss": loss[1],
                     "latency_mean_s": float(np.mean(finite)) if finite else None})
        if finite:  # episodes end every few rounds
            log(f"imitation round {k + 1}/{rounds} (teacher share {beta:.2f}): training-episode latency "
                f"{rows[-1]['latency_mean_s']:.1f} s, actor loss {loss[0]:.3f}")
        if time.monotonic() > deadline:
            log("imitation stopped by the time budget")
            break
    return rows


def fit(policy: Any, optimiser: Any, venv: Any, data: list, rng: np.random.Generator) -> tuple[float, float]:
    """``EPOCHS`` passes over ``data`` (at least ``MIN_UPDATES`` minibatches): teacher actions' negative
    log-likelihood + 0.5 × critic MSE; returns the last minibatch's (actor, critic) losses."""
    import torch

    x = np.concatenate([d[0] for d in data])
    y = np.concatenate([d[1] for d in data])
    g = np.concatenate([d[2] for d in data])
    batch = min(BATCH, len(x))
    updates = max(MIN_UPDATES, EPOCHS * len(x) // batch)
    order = np.concatenate([rng.permutation(len(x)) for _ in range(math.ceil(updates * batch / len(x)))])
    actor = critic = 0.0
    for u in range(updates):
        idx = order[u * batch : (u + 1) * batch]
        o = torch.as_tensor(venv.normalize_obs(x[idx]), dtype=torch.float32)
        values, log_prob, _ = policy.evaluate_actions(o, torch.as_tensor(y[idx]))
        value_loss = torch.nn.functional.mse_loss(values.reshape(-1), torch.as_tensor(g[idx], dtype=torch.float32))
        loss = -log_prob.mean() + 0.5 * value_loss
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
        optimiser.step()
        actor, critic = float(-log_prob.mean().item()), float(value_loss.item())
    return actor, critic
