"""The batch-frame-level (BFL) label: the seed paper's rolling mode of the last 5 frame-level (FL) labels.

One implementation, in two forms that give identical labels: :class:`BflFilter` (streaming, one frame at a time,
for per-track perception) and :func:`bfl_labels` (vectorised over frames and any leading axes, for the
environment and the reports). FL and BFL codes are int8: 1 = Picking (P), 0 = Not Picking (NP),
-1 = ``MISSING_LABEL``.

Rules (pinned by ``tests/harvestsim/test_bfl.py``):

1. **Window**: the BFL at frame t looks at the FL labels of frames t-4 … t (``BFL_WINDOW`` = 5 frames, half a
   second at 10 fps), counting missing frames as frames. Labels older than the window never vote, so after a
   detection gap the decision follows the fresh evidence only.
2. **Votes**: every P or NP label in the window votes once; missing frames (-1: not detected, no flow yet, or
   undecided, a window classifier's P(picking) inside its undecided band) do not vote.
3. **Majority**: more P votes than NP → P; more NP than P → NP.
4. **Ties** (equal votes, including no votes at all, possible only with fewer than 5 labels in the window)
   keep the BFL of the previous frame, so a decision changes only on a strict majority.
5. **Start**: before the first decision the BFL is ``MISSING_LABEL`` (nothing seen yet); a missing frame
   after that still carries the decision in force, so the BFL of every frame is what a dispatcher acts on.

Examples: FL ``[1, 0]`` → ``[1, 1]``; FL ``[1, 1, 1, -1, -1, -1, -1, -1, 0]`` → BFL ends in ``0``.
BFL P → "Wait to Finish", NP → "Call a robot" (``BFL_ACTIONS``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from harvestsim.activity import MISSING_LABEL, ActivityClass
from harvestsim.errors import ConfigError

BFL_WINDOW = 5
WAIT_TO_FINISH = "Wait to Finish"
CALL_A_ROBOT = "Call a robot"
BFL_ACTIONS: dict[int, str] = {ActivityClass.PICKING: WAIT_TO_FINISH, ActivityClass.NOT_PICKING: CALL_A_ROBOT}
_TIE = -2


def _check_window(window: int) -> int:
    if int(window) < 1:
        raise ConfigError(f"BFL window must be >= 1, got {window!r}")
    return int(window)


class BflFilter:
    """Streaming BFL for one picker or track: ``push`` one FL label per frame (``MISSING_LABEL`` when not seen)."""

    def __init__(self, window: int = BFL_WINDOW, previous: int = MISSING_LABEL) -> None:
        self.window = _check_window(window)
        self._recent: deque[int] = deque(maxlen=self.window)
        self.bfl = int(previous)

    def push(self, fl: int) -> int:
        """Add this frame's FL label and return the frame's BFL (module rules)."""
        self._recent.append(int(fl))
        n_p = sum(1 for v in self._recent if v == 1)
        n_np = sum(1 for v in self._recent if v == 0)
        if n_p != n_np:
            self.bfl = int(n_p > n_np)
        return self.bfl


def bfl_labels(
    fl: np.ndarray,
    window: int = BFL_WINDOW,
    *,
    previous: np.ndarray | int = MISSING_LABEL,
    history: np.ndarray | None = None,
) -> np.ndarray:
    """BFL of every frame of ``fl`` (frames on the last axis), int8, same shape (module rules).

    To continue a stream chunk by chunk, pass ``history``: the last ``window - 1`` FL labels before ``fl``
    (shape ``(..., window - 1)``, default all missing), and ``previous``: the BFL in force before ``fl``.
    """
    window = _check_window(window)
    fl = np.asarray(fl, dtype=np.int8)
    lead, n = fl.shape[:-1], fl.shape[-1]
    if history is None:
        history = np.full((*lead, window - 1), MISSING_LABEL, np.int8)
    history = np.asarray(history, dtype=np.int8)
    if history.shape != (*lead, window - 1):
        raise ConfigError(f"BFL history has shape {history.shape}, expected {(*lead, window - 1)}")
    full = np.concatenate([history, fl], axis=-1)
    zero = np.zeros((*lead, 1), np.int32)
    p = np.concatenate([zero, np.cumsum(full == 1, axis=-1, dtype=np.int32)], axis=-1)
    q = np.concatenate([zero, np.cumsum(full == 0, axis=-1, dtype=np.int32)], axis=-1)
    p_win = p[..., window:] - p[..., :n]  # votes over full[t : t + window] = the window ending at fl[t]
    q_win = q[..., window:] - q[..., :n]
    decided = np.where(p_win > q_win, 1, np.where(q_win > p_win, 0, _TIE)).astype(np.int8)
    # ties carry the last decision forward (vectorised forward fill), else the BFL in force before the chunk
    index = np.maximum.accumulate(np.where(decided != _TIE, np.arange(n), -1), axis=-1) if n else decided
    carried = np.take_along_axis(decided, np.maximum(index, 0), axis=-1) if n else decided
    before = np.broadcast_to(np.asarray(previous, dtype=np.int8)[..., None], decided.shape)
    return np.where(index >= 0, carried, before).astype(np.int8)


def bfl_decision(label: int) -> str:
    """The paper's MCM output for a BFL label (``""`` for ``MISSING_LABEL``: nothing decided yet)."""
    return BFL_ACTIONS.get(int(label), "")
