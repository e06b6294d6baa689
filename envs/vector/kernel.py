"""The batched step and reset of N worlds: one ``prange`` over worlds, each running ``TrayDispatchEnv.step``'s
sequence (orders, ticks, observation source, perception, reward, observation row) on its own slices.

The per-world functions are compiled without numba's reference counting (``_nrt=False``: they allocate nothing,
all scratch space lives in ``VectorState``) and inline their helpers, so a tick costs arithmetic, not calls.
"""

from __future__ import annotations

import numba
from numba import njit, prange

from .perceive_kernel import observe_step, reset_perception, write_observation
from .state import C_DIST_W, C_DT, C_EPISODE_S, C_TICKS, CONFLICTS, DIST, INVALID, LAST_COLL, LC0, TIME
from .world_kernel import activity_code, apply_action, reset_world, tick


@njit(cache=True, _nrt=False)
def reset_one(e, pf, pi, rf, ri, wf, wi, win, lat, rng, activity, cfg, pcls, stations, obs, act_block) -> None:
    reset_world(pf[e], pi[e], rf[e], ri[e], wf[e], wi[e], lat[e], rng[e], cfg, pcls, stations)
    reset_perception(pf[e], pi[e], win[e], activity[e])
    write_observation(obs[e], pf[e], pi[e], rf[e], ri[e], win[e], activity[e], wf[e, TIME], cfg, act_block)


@njit(cache=True, _nrt=False)
def step_one(e, actions, valid_shape, pf, pi, rf, ri, wf, wi, win, lat, rng, labels, codes, activity, want, scratch,
             acc, cfg, pcls, stations, kind, sp, lib_fl, lib_next, lib_proba, choose, fallback, pool_off, pool_start,
             pool_end, pool_cum, obs, rewards, terminated, act_block, keep) -> None:
    """``TrayDispatchEnv.step`` for world ``e`` (``keep``: also write the step's FL labels to ``labels``)."""
    p, q, r, s, w, c, st = pf[e], pi[e], rf[e], ri[e], wf[e], wi[e], rng[e]
    if valid_shape:
        apply_action(p, q, r, s, c, cfg, stations, actions[e], want[e], INVALID, CONFLICTS)
    else:
        c[INVALID] += 1
    start_t = w[TIME]
    start_dist = 0.0
    for j in range(r.shape[0]):
        start_dist += r[j, DIST]
    for i in range(p.shape[0]):
        p[i, LC0] = p[i, LAST_COLL]
    waiting = 0
    cod, la = codes[e], lat[e]
    for k in range(int(cfg[C_TICKS])):
        for i in range(p.shape[0]):
            cod[i, k] = activity_code(q, p, i)
        waiting += tick(p, q, r, s, w, c, la, st, cfg, pcls, stations)
    observe_step(p, q, win[e], c, cod, labels[e], activity[e], scratch[e], acc[e], st, cfg, kind, sp, lib_fl,
                 lib_next, lib_proba, choose, fallback, pool_off, pool_start, pool_end, pool_cum, start_t, act_block,
                 keep)
    end_dist = 0.0
    for j in range(r.shape[0]):
        end_dist += r[j, DIST]
    rewards[e] = -(waiting * cfg[C_DT] + cfg[C_DIST_W] * (end_dist - start_dist))
    terminated[e] = w[TIME] >= cfg[C_EPISODE_S] - 1e-9
    write_observation(obs[e], p, q, r, s, win[e], activity[e], w[TIME], cfg, act_block)


@njit(cache=True, parallel=True)
def reset_worlds(which, pf, pi, rf, ri, wf, wi, win, lat, rng, activity, cfg, pcls, stations, obs,
                 act_block) -> None:
    """Reset the worlds listed in ``which`` and write their first observation."""
    for k in prange(which.shape[0]):
        reset_one(which[k], pf, pi, rf, ri, wf, wi, win, lat, rng, activity, cfg, pcls, stations, obs, act_block)


@njit(cache=True, parallel=True)
def step_worlds(actions, valid_shape, autoreset, pf, pi, rf, ri, wf, wi, win, lat, rng, labels, codes, activity, want,
                scratch, acc, cfg, pcls, stations, kind, sp, lib_fl, lib_next, lib_proba, choose, fallback, pool_off,
                pool_start, pool_end, pool_cum, obs, rewards, terminated, act_block, keep) -> None:
    """One decision step of every world (worlds flagged in ``autoreset`` are reset instead, reward 0)."""
    for e in prange(pf.shape[0]):
        if autoreset[e]:
            reset_one(e, pf, pi, rf, ri, wf, wi, win, lat, rng, activity, cfg, pcls, stations, obs, act_block)
            rewards[e] = 0.0
            terminated[e] = False
        else:
            step_one(e, actions, valid_shape, pf, pi, rf, ri, wf, wi, win, lat, rng, labels, codes, activity, want,
                     scratch, acc, cfg, pcls, stations, kind, sp, lib_fl, lib_next, lib_proba, choose, fallback,
                     pool_off, pool_start, pool_end, pool_cum, obs, rewards, terminated, act_block, keep)


def set_threads(n: int | None) -> None:
    """Numba worker threads for the kernels (None: numba's default, one per core)."""
    if n is not None:
        numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
