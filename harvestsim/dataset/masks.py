"""Lossless, compact instance-mask storage (``masks.npz``): each picker's mask per frame, cropped to its
bounding rectangle and bit-packed, all in one compressed npz.

Arrays in the file (format 1):
  ``format``      int64 scalar, the mask-file format (1)
  ``frame_size``  int64 (2,)   height, width of the frames the masks belong to
  ``rects``       int32 (n_frames, n_pickers, 4)  y0, x0, h, w of each crop (h = w = 0: empty mask)
  ``offsets``     int64 (n_frames * n_pickers + 1,)  byte offsets into ``bits``, frame-major
  ``bits``        uint8  np.packbits of every crop, row-major, concatenated
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from harvestsim.atomic import atomic_open
from harvestsim.errors import DatasetError

MASKS_FILE = "masks.npz"
MASKS_FORMAT = 1
_KEYS = ("format", "frame_size", "rects", "offsets", "bits")


def crop_rect(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Tight (y0, x0, h, w) of a bool mask's True pixels; (0, 0, 0, 0) when empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return (0, 0, 0, 0)
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    return (int(rows[0]), int(cols[0]), int(rows[-1] - rows[0] + 1), int(cols[-1] - cols[0] + 1))


class MaskEncoder:
    """Accumulates per-frame picker masks (as crops) and writes them to ``masks.npz`` atomically."""

    def __init__(self, height: int, width: int, n_pickers: int) -> None:
        self.height, self.width, self.n_pickers = height, width, n_pickers
        self._rects: list[tuple[int, int, int, int]] = []
        self._chunks: list[bytes] = []
        self.n_frames = 0

    def add_crops(self, crops: list[tuple[tuple[int, int], np.ndarray]]) -> None:
        """Add one frame: per picker, ``((y0, x0), crop_bool)`` where the crop lies inside the frame."""
        if len(crops) != self.n_pickers:
            raise ValueError(f"expected {self.n_pickers} masks, got {len(crops)}")
        self.n_frames += 1
        for (y0, x0), crop in crops:
            h, w = crop.shape
            if h == 0 or w == 0 or not crop.any():
                self._rects.append((0, 0, 0, 0))
                self._chunks.append(b"")
                continue
            if y0 < 0 or x0 < 0 or y0 + h > self.height or x0 + w > self.width:
                raise ValueError(f"crop at ({y0}, {x0}) size {h}x{w} leaves the {self.width}x{self.height} frame")
            self._rects.append((y0, x0, h, w))
            self._chunks.append(np.packbits(crop, axis=None).tobytes())

    def add_frame(self, masks: np.ndarray) -> None:
        """Add one frame from full-frame masks (n_pickers, H, W) bool."""
        crops = []
        for mask in masks:
            y0, x0, h, w = crop_rect(mask)
            crops.append(((y0, x0), mask[y0 : y0 + h, x0 : x0 + w]))
        self.add_crops(crops)

    def save(self, path: str | Path) -> Path:
        """Write the npz atomically (temp file in the same directory, then os.replace)."""
        path = Path(path)
        n = self.n_frames
        rects = np.asarray(self._rects, dtype=np.int32).reshape(n, self.n_pickers, 4)
        sizes = np.fromiter((len(c) for c in self._chunks), dtype=np.int64, count=len(self._chunks))
        offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        bits = np.frombuffer(b"".join(self._chunks), dtype=np.uint8)
        with atomic_open(path, "wb") as fh:
            np.savez_compressed(
                fh,
                format=np.int64(MASKS_FORMAT),
                frame_size=np.array([self.height, self.width], dtype=np.int64),
                rects=rects,
                offsets=offsets,
                bits=bits,
            )
        return path


class MaskStore:
    """Read side of ``masks.npz``: validated on open, decodes one frame's masks on demand."""

    def __init__(self, path: str | Path, *, height: int, width: int, n_frames: int, n_pickers: int) -> None:
        self.path = Path(path)
        self.height, self.width = height, width
        try:
            with np.load(self.path, allow_pickle=False) as npz:
                missing = [k for k in _KEYS if k not in npz.files]
                if missing:
                    raise DatasetError(f"{self.path}: masks file lacks arrays {', '.join(missing)}")
                arrays = {k: npz[k] for k in _KEYS}
        except FileNotFoundError:
            raise DatasetError(f"{self.path}: masks file is missing") from None
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise DatasetError(f"{self.path}: masks file is unreadable ({type(exc).__name__}: {exc})") from None
        if int(arrays["format"]) != MASKS_FORMAT:
            raise DatasetError(f"{self.path}: masks format {int(arrays['format'])} is not supported ({MASKS_FORMAT})")
        fh, fw = (int(v) for v in arrays["frame_size"].reshape(-1)[:2])
        if (fh, fw) != (height, width):
            raise DatasetError(f"{self.path}: masks are {fw}x{fh} but the labels' frame size is {width}x{height}")
        rects, offsets, bits = arrays["rects"], arrays["offsets"], arrays["bits"]
        if rects.shape != (n_frames, n_pickers, 4):
            raise DatasetError(
                f"{self.path}: masks cover {rects.shape[:2]} (frames, pickers), labels need ({n_frames}, {n_pickers})"
            )
        self._check_layout(rects.astype(np.int64), offsets, bits)
        self._rects, self._offsets, self._bits = rects.astype(np.int64), offsets, bits
        self.n_frames, self.n_pickers = n_frames, n_pickers

    def _check_layout(self, rects: np.ndarray, offsets: np.ndarray, bits: np.ndarray) -> None:
        y0, x0, h, w = (rects[..., i].reshape(-1) for i in range(4))
        if (rects < 0).any() or (y0 + h > self.height).any() or (x0 + w > self.width).any():
            raise DatasetError(f"{self.path}: a mask crop lies outside the {self.width}x{self.height} frame")
        expected = (h * w + 7) // 8
        if offsets.shape != (expected.size + 1,) or offsets[0] != 0 or offsets[-1] != bits.size:
            raise DatasetError(f"{self.path}: mask offsets do not match the packed data (corrupt file)")
        if not np.array_equal(np.diff(offsets), expected):
            raise DatasetError(f"{self.path}: mask crop sizes do not match their rectangles (corrupt file)")

    def crops(self, frame_index: int) -> list[tuple[tuple[int, int, int, int], np.ndarray]]:
        """Per picker ``((y0, x0, h, w), crop_bool)`` for one frame (cheap: no full-frame arrays)."""
        if not 0 <= frame_index < self.n_frames:
            raise IndexError(f"frame {frame_index} outside [0, {self.n_frames})")
        out = []
        for p in range(self.n_pickers):
            y0, x0, h, w = (int(v) for v in self._rects[frame_index, p])
            k = frame_index * self.n_pickers + p
            packed = self._bits[self._offsets[k] : self._offsets[k + 1]]
            crop = np.unpackbits(packed, count=h * w).astype(bool).reshape(h, w)
            out.append(((y0, x0, h, w), crop))
        return out

    def frame(self, frame_index: int) -> np.ndarray:
        """(n_pickers, H, W) bool masks of one frame."""
        full = np.zeros((self.n_pickers, self.height, self.width), dtype=bool)
        for p, ((y0, x0, h, w), crop) in enumerate(self.crops(frame_index)):
            full[p, y0 : y0 + h, x0 : x0 + w] = crop
        return full

