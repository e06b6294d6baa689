"""``TrayDispatchVectorEnv``: N TrayDispatch worlds held as arrays and stepped by one numba kernel (Gymnasium
``VectorEnv``), with the single env's observation / action layout, options and dynamics."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.layout import ACTIVITY_FEATURES, PICKER_FEATURES, ROBOT_FEATURES
from envs.tray_dispatch import TrayDispatchEnv, integer_action
from harvestsim.errors import ConfigError
from harvestsim.world import ScenarioConfig

from .kernel import reset_worlds, set_threads, step_worlds
from .metrics import finished_metrics
from .rng import seed_states
from .sources import VECTOR_SOURCES, batched_source
from .state import ASSIGNED, CONFLICTS, INVALID, LOAD, RSTATE, STATE, TIME, VectorState, scenario_arrays
from .world_kernel import EXCHANGE, IDLE, MANUAL_RETURN, TO_PICKER, TO_STATION


def parse_autoreset_mode(value: str | AutoresetMode) -> AutoresetMode:
    """``AutoresetMode.NEXT_STEP`` / ``SAME_STEP``, their values ("NextStep") or names in any case ("same_step")."""
    if isinstance(value, str) and not isinstance(value, AutoresetMode):
        value = {m.name.lower(): m for m in AutoresetMode}.get(value.lower(), value)
    try:
        mode = AutoresetMode(value)
    except ValueError:
        mode = None
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ConfigError(f"autoreset_mode = {value!r} (allowed: next_step, same_step)")
    return mode


class TrayDispatchVectorEnv(VectorEnv):
    """N independent ``TrayDispatchEnv`` worlds stepped together as arrays (``docs/environment.md``, "Vector env").

    Arguments: ``num_envs`` plus every ``TrayDispatchEnv`` argument (``scenario``, ``obs_source`` one of
    ``oracle`` / ``confusion`` / ``replay``, ``obs_kwargs``, ``episode_s``, ``decision_interval_s``,
    ``distance_weight``, ``dict_observation``, ``activity_probabilities``; ``record_events`` and ``render_mode``
    only at their defaults), ``autoreset_mode`` (``NEXT_STEP`` default, or ``SAME_STEP``), ``copy`` (return fresh
    observation arrays, default True), ``num_threads`` (numba threads, default one per core) and ``keep_labels``
    (also keep each step's FL labels in ``state.labels``, with the true codes in ``state.codes``; off for speed).

    Seeding: ``reset(seed=s)`` gives world i the streams of seed ``s + i`` (a list gives each world its own), so a
    world's episodes do not depend on ``num_envs``; later autoresets continue each world's streams.
    Infos every step: ``time_s``, ``invalid_actions``, ``conflicts`` (arrays with ``_key`` masks); for the worlds that
    finished this step ``episode_metrics`` (same keys as the single env, one array per key with its ``_key`` mask);
    with ``SAME_STEP`` also ``final_obs`` (object array) and ``final_info`` (the finished worlds' last infos), the
    Gymnasium 1.x way. ``action_masks()`` is ``(num_envs, sum(nvec))`` bool.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | ScenarioConfig = "polytunnel",
        obs_source: Any = "replay",
        obs_kwargs: dict[str, Any] | None = None,
        episode_s: float = 3600.0,
        decision_interval_s: float = 5.0,
        distance_weight: float = 0.01,
        dict_observation: bool = False,
        record_events: bool = False,
        render_mode: str | None = None,
        activity_probabilities: bool = False,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        num_threads: int | None = None,
        keep_labels: bool = False,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ConfigError(f"num_envs = {num_envs!r} must be a positive integer")
        if isinstance(obs_source, str) and obs_source not in VECTOR_SOURCES:
            raise ConfigError(f"obs_source = {obs_source!r} is not a vector-env source (known: "
                              f"{', '.join(VECTOR_SOURCES)})")
        if record_events or render_mode is not None:
            raise ConfigError("the vector env records no events and does not render: use TrayDispatchEnv for "
                              "record_events / render_mode")
        self.autoreset_mode = parse_autoreset_mode(autoreset_mode)
        # The single env validates every shared option, and gives the layout and spaces (the reference).
        ref = TrayDispatchEnv(scenario, obs_source, obs_kwargs, episode_s, decision_interval_s, distance_weight,
                              dict_observation, activity_probabilities=activity_probabilities)
        self.reference = ref
        self.scenario, self.layout = ref.scenario, ref.layout
        self.n_pickers, self.n_robots = ref.n_pickers, ref.n_robots
        self.ticks_per_step, self.episode_s = ref.ticks_per_step, ref.episode_s
        self.dict_observation, self.activity_probabilities = dict_observation, bool(activity_probabilities)
        self.num_envs = int(num_envs)
        self.copy = bool(copy)
        self.keep_labels = bool(keep_labels)  # write every step's FL labels to state.labels (tests, diagnostics)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.source = batched_source(ref.source, obs_kwargs, self.activity_probabilities)
        self._source_args = self.source.kernel_args()
        self.cfg, self.pcls, self.stations = scenario_arrays(self.scenario, ref.ticks_per_step,
                                                             ref.decision_interval_s, ref.episode_s,
                                                             ref.distance_weight)
        self.single_observation_space = ref.observation_space
        self.single_action_space = ref.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.state = VectorState.allocate(self.num_envs, self.n_pickers, self.n_robots, self.cfg)
        n = self.num_envs
        self._obs = np.zeros((n, self.layout.size), np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._no_reset = np.zeros(n, dtype=bool)
        self._idle_actions = np.zeros((n, self.n_robots), np.int64)
        self._all = np.ones(n, dtype=bool)
        self._robot_ids = np.arange(self.n_robots)
        self._needs_reset = True
        self._num_threads = num_threads
        set_threads(num_threads)

    # ------------------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Reset every world; ``seed=s`` seeds world i with ``s + i`` (deterministic), a list one seed per world."""
        n = self.num_envs
        if seed is None:
            seeds = [int(x) for x in np.random.SeedSequence().generate_state(n, np.uint64) >> np.uint64(1)]
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != n:
                raise ConfigError(f"reset(seed=...) got {len(seeds)} seeds for {n} envs")
        self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seeds[0])
        self.state.rng[:] = seed_states(seeds, 2)
        set_threads(self._num_threads)
        st = self.state
        reset_worlds(np.arange(n), st.pf, st.pi, st.rf, st.ri, st.wf, st.wi, st.win, st.lat, st.rng, st.activity,
                     self.cfg, self.pcls, self.stations, self._obs, self.activity_probabilities)
        self._autoreset[:] = False
        self._needs_reset = False
        return self._observations(), self._step_infos()

    def step(self, actions):
        if self._needs_reset:
            raise gym.error.ResetNeeded("TrayDispatchVectorEnv.step() before reset()")
        arr = integer_action(actions, self.action_space)
        valid_shape = arr.size == self.num_envs * self.n_robots
        acts = arr.reshape(self.num_envs, self.n_robots) if valid_shape else self._idle_actions
        st = self.state
        st.ensure_latency_room(self.n_pickers * self.ticks_per_step)
        autoreset = self._autoreset if self.autoreset_mode is AutoresetMode.NEXT_STEP else self._no_reset
        step_worlds(acts, valid_shape, autoreset, st.pf, st.pi, st.rf, st.ri, st.wf, st.wi, st.win, st.lat, st.rng,
                    st.labels, st.codes, st.activity, st.want, st.scratch, st.acc, self.cfg, self.pcls,
                    self.stations, *self._source_args, self._obs, self._rewards, self._terminated,
                    self.activity_probabilities, self.keep_labels)
        terminated = self._terminated.copy()
        rewards = self._rewards.copy()
        finished = np.flatnonzero(terminated)
        infos = self._step_infos()
        if finished.size:
            episode = finished_metrics(st, finished, self.num_envs, self.cfg, self.source.kind)
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[finished] = True
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                final_obs = np.full(self.num_envs, None, dtype=object)
                last = self._observations(copy=True)
                for e in finished:
                    final_obs[e] = {k: v[e] for k, v in last.items()} if self.dict_observation else last[e]
                final_info = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in infos.items()}
                for key in ("time_s", "invalid_actions", "conflicts"):
                    final_info[f"_{key}"] = mask.copy()
                final_info["episode_metrics"], final_info["_episode_metrics"] = episode, mask.copy()
                reset_worlds(finished, st.pf, st.pi, st.rf, st.ri, st.wf, st.wi, st.win, st.lat, st.rng,
                             st.activity, self.cfg, self.pcls, self.stations, self._obs, self.activity_probabilities)
                infos = self._step_infos()
                infos.update(final_obs=final_obs, _final_obs=mask.copy(), final_info=final_info,
                             _final_info=mask.copy())
            infos["episode_metrics"], infos["_episode_metrics"] = episode, mask
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            self._autoreset[:] = terminated
        return self._observations(), rewards, terminated, np.zeros(self.num_envs, dtype=bool), infos

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_robots * (n_pickers + 1))`` bool: per robot [keep plan] + [may serve picker i]."""
        st = self.state
        rs, load = st.ri[:, :, RSTATE], st.ri[:, :, LOAD]
        cap = self.scenario.robots.capacity_trays
        robot_ok = (load < cap) & ((rs == IDLE) | (rs == TO_PICKER) | (rs == TO_STATION))
        ps, assigned = st.pi[:, :, STATE], st.pi[:, :, ASSIGNED]
        picker_ok = (ps != EXCHANGE) & (ps != MANUAL_RETURN)
        free = (assigned[:, None, :] < 0) | (assigned[:, None, :] == self._robot_ids[None, :, None])
        mask = np.empty((self.num_envs, self.n_robots, self.n_pickers + 1), dtype=bool)
        mask[:, :, 0] = True
        mask[:, :, 1:] = robot_ok[:, :, None] & picker_ok[:, None, :] & free
        return mask.reshape(self.num_envs, -1)

    def memory_bytes(self) -> int:
        """Bytes of all per-world arrays (state, scratch, observation buffer)."""
        return self.state.nbytes() + self._obs.nbytes + self._rewards.nbytes + self._terminated.nbytes

    # ------------------------------------------------------------------------------------ internals
    def _observations(self, copy: bool | None = None):
        obs = self._obs.copy() if (self.copy if copy is None else copy) else self._obs
        if not self.dict_observation:
            return obs
        n_p, n_r = self.n_pickers, self.n_robots
        a, b = n_p * len(PICKER_FEATURES), n_p * len(PICKER_FEATURES) + n_r * len(ROBOT_FEATURES)
        out = {"pickers": obs[:, :a], "robots": obs[:, a:b], "shift": obs[:, b : b + 1]}
        if self.activity_probabilities:
            out["activity"] = obs[:, b + 1 : b + 1 + n_p * len(ACTIVITY_FEATURES)]
        return out

    def _step_infos(self) -> dict[str, Any]:
        st = self.state
        return {"time_s": st.wf[:, TIME].copy(), "_time_s": self._all.copy(),
                "invalid_actions": st.wi[:, INVALID].copy(), "_invalid_actions": self._all.copy(),
                "conflicts": st.wi[:, CONFLICTS].copy(), "_conflicts": self._all.copy()}
