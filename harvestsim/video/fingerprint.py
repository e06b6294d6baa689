"""A short hash of the renderer's code, for cache keys: a rendered video is reused only by the renderer that drew it."""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def renderer_fingerprint() -> str:
    """Hash of harvestsim.video's modules and harvestsim.activity (world-model changes are not tracked: the timelines
    a video is drawn from are seeded)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for path in sorted([*root.glob("video/*.py"), root / "activity.py"]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:8]
