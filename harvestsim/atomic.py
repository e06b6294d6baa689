"""Atomic file writes: a temp file in the target's directory, then ``os.replace``, so nobody sees half a file.

Every result, cache entry and figure the project writes goes through here. Files get the usual permissions
(0666 minus the umask), not the owner-only mode of a raw ``mkstemp`` file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_open(path: str | Path, mode: str = "w", **open_kwargs: Any) -> Iterator[IO]:
    """Open a temp file beside ``path`` for writing; on a clean exit it replaces ``path``, else it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    with atomic_open(path, "w", newline="") as fh:
        fh.write(text)
    return Path(path)


def atomic_write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]], fieldnames: Sequence[str] | None = None,
                     **writer_kwargs: Any) -> Path:
    """``rows`` as a CSV table with a header (``csv.DictWriter``); ``fieldnames`` default: every key of the rows,
    in the order first seen."""
    import csv
    import io

    names = list(fieldnames) if fieldnames is not None else list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=names, **writer_kwargs)
    writer.writeheader()
    writer.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def strict_json(value: Any) -> Any:
    """``value`` as plain JSON types: NaN and infinities become None (JSON has neither), tuples and numpy arrays
    lists, numpy scalars Python numbers, mapping keys strings."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, Mapping):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    tolist = getattr(value, "tolist", None)  # numpy scalars and arrays
    if callable(tolist):
        return strict_json(tolist())
    return value  # anything else: json.dumps raises TypeError, as for any unserialisable value


def dumps_strict(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict_json` ``(obj)`` with ``allow_nan=False``: the only JSON encoder the project
    writes files with, so every file is strict JSON that any parser (JavaScript's ``JSON.parse``) reads."""
    return json.dumps(strict_json(obj), allow_nan=False, **kwargs)


def atomic_write_json(path: str | Path, obj: Any, indent: int | None = 2, **kwargs: Any) -> Path:
    """Strict JSON (:func:`dumps_strict`: NaN → null) with a trailing newline, written atomically."""
    return atomic_write_text(path, dumps_strict(obj, indent=indent, **kwargs) + "\n")


def atomic_save_figure(fig: Any, path: str | Path, dpi: int = 110, **savefig_kwargs: Any) -> Path:
    """Save a matplotlib figure as PNG atomically (rendered to memory, then written like any other file)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, **savefig_kwargs)
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_png(path: str | Path, image: Any) -> Path:
    """A BGR uint8 image as a lossless PNG (encoded by OpenCV in memory, then written atomically)."""
    import cv2

    ok, data = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR / grey image
        raise ValueError(f"{path}: OpenCV could not encode a {getattr(image, 'shape', '?')} image as PNG")
    return atomic_write_bytes(path, data.tobytes())


def check_writable_dir(path: str | Path) -> Path:
    """Create folder ``path`` if needed and prove a file can be written there, before any long work; a one-line
    UserInputError naming it otherwise."""
    from harvestsim.errors import UserInputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserInputError(f"{path}: output folder is a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path, prefix=".write-test-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise UserInputError(f"{path}: output folder is not writable ({exc.strerror or exc})") from None
    return path


def check_writable_file(path: str | Path) -> Path:
    """Prove output file ``path`` can be written (not a folder; its folder created if needed and writable) before
    any long work; a one-line UserInputError naming it otherwise."""
    from harvestsim.errors import UserInputError

    path = Path(path)
    if path.is_dir():
        raise UserInputError(f"{path}: is a folder; give the file to write (e.g. {path / 'out.json'})")
    if not path.name:
        raise UserInputError(f"{path!s}: not a file name")
    check_writable_dir(path.parent)
    if path.exists() and not os.access(path, os.W_OK):
        raise UserInputError(f"{path}: output file is not writable")
    return path
