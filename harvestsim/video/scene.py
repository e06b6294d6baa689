"""The fixed headland camera and the crop-row scene it sees: a static background plate per look, leaves
that sway in the wind (background motion) and near occluders (posts, hanging foliage) drawn each frame.

World axes: X lateral (right in the image), Y up from the ground, Z along the row away from the camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from .config import RenderConfig

SHAKE_MARGIN = 8  # the plate is this many pixels larger on each side so camera shake is a free slice
SHIFT = 4  # cv2 sub-pixel drawing: coordinates are multiplied by 2**SHIFT
ONE = 1 << SHIFT
MAX_SWAYING_LEAVES = 120


@dataclass(frozen=True)
class Camera:
    """Pinhole camera at the headland looking along +Z; projects into plate pixel coordinates."""

    focal_px: float
    cx: float
    horizon_y: float
    height_m: float

    def project(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.maximum(z, 0.3)
        return self.cx + self.focal_px * x / z, self.horizon_y + self.focal_px * (self.height_m - y) / z

    def scale(self, z: float) -> float:
        """Pixels per metre at depth ``z``."""
        return self.focal_px / max(z, 0.3)


@dataclass(frozen=True)
class RowGeometry:
    """Where pickers stand and what they reach into, per look (metres)."""

    lane_x: float  # |X| of a picker working one side of the aisle
    walk_x: float  # |X| while walking along the aisle
    canopy_x: float  # |X| of the canopy face pickers reach into
    reach_y: tuple[float, float]  # height range of fruit
    torso_bend: float  # typical forward lean while picking (rad)


GEOMETRY = {
    "polytunnel": RowGeometry(lane_x=0.28, walk_x=0.12, canopy_x=0.62, reach_y=(0.8, 1.12), torso_bend=0.32),
    "orchard": RowGeometry(lane_x=0.85, walk_x=0.35, canopy_x=1.35, reach_y=(0.9, 2.0), torso_bend=0.08),
}


@dataclass(frozen=True)
class Leaf:
    """A leaf cluster drawn every frame (plate coordinates); sways with the wind."""

    x: float
    y: float
    axes: tuple[float, float]
    angle: float
    color: tuple[int, int, int]
    amplitude: float  # pixels at wind strength 1
    freq: float  # Hz
    phase: float
    depth: float  # metres (foreground sprays are depth-sorted against pickers)


@dataclass(frozen=True)
class Post:
    """A vertical post near the camera (plate polygon), drawn depth-sorted in front of farther pickers."""

    polygon: np.ndarray  # (4, 2) int32, SHIFT-scaled plate coordinates
    color: tuple[int, int, int]
    depth: float


@dataclass(frozen=True)
class Scene:
    """Everything static about one look at one frame size."""

    plate: np.ndarray  # (H + 2 margin, W + 2 margin, 3) uint8 BGR, read-only
    camera: Camera
    geometry: RowGeometry
    background_leaves: tuple[Leaf, ...]
    sprays: tuple[Leaf, ...]  # hanging foliage that can occlude pickers
    posts: tuple[Post, ...]


def make_camera(config: RenderConfig) -> Camera:
    return Camera(
        focal_px=config.focal_scale * config.width,
        cx=config.width / 2 + SHAKE_MARGIN,
        horizon_y=config.horizon * config.height + SHAKE_MARGIN,
        height_m=config.camera_height_m,
    )


def _poly(cam: Camera, pts: list[tuple[float, float, float]]) -> np.ndarray:
    arr = np.asarray(pts, dtype=np.float64)
    u, v = cam.project(arr[:, 0], arr[:, 1], arr[:, 2])
    return np.round(np.stack([u, v], axis=1) * ONE).astype(np.int32)


def _fill(img: np.ndarray, cam: Camera, pts, color) -> None:
    cv2.fillPoly(img, [_poly(cam, pts)], color, lineType=cv2.LINE_AA, shift=SHIFT)


def _jitter(rng: np.random.Generator, color, spread: float) -> tuple[int, int, int]:
    c = np.asarray(color, dtype=np.float64) * rng.uniform(1 - spread, 1 + spread) + rng.normal(0, 6, 3)
    return tuple(int(v) for v in np.clip(c, 0, 255))


def _texture(rng: np.random.Generator, shape: tuple[int, int], sigma: float, amount: float) -> np.ndarray:
    noise = rng.standard_normal(shape).astype(np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), sigma)
    return noise / (noise.std() + 1e-6) * amount


def _sample_depths(rng: np.random.Generator, n: int, near: float, far: float) -> np.ndarray:
    """Depths spread evenly on screen (uniform in 1/Z), sorted far to near for painting."""
    inv = rng.uniform(1 / far, 1 / near, n)
    return np.sort(1 / inv)[::-1]


def _foliage_blobs(img, cam, rng, x_range, y_range, n, near, far, greens, fruit, fruit_rate, leaves_out, sway):
    """Paint leaf/fruit blobs on a canopy volume; a fraction becomes wind-swaying leaves."""
    for z in _sample_depths(rng, n, near, far):
        x = rng.uniform(*x_range)
        y = rng.uniform(*y_range)
        u, v = cam.project(np.array([x]), np.array([y]), np.array([z]))
        s = cam.scale(z)
        ax = (max(1.0, s * rng.uniform(0.025, 0.06)), max(1.0, s * rng.uniform(0.015, 0.04)))
        color = _jitter(rng, greens[rng.integers(len(greens))], 0.25)
        angle = rng.uniform(0, 180)
        center = (round(u[0] * ONE), round(v[0] * ONE))
        axes = (round(ax[0] * ONE), round(ax[1] * ONE))
        cv2.ellipse(img, center, axes, angle, 0, 360, color, -1, cv2.LINE_AA, SHIFT)
        if rng.random() < fruit_rate:
            r = max(1.0, s * 0.022)
            fc = _jitter(rng, fruit, 0.15)
            cv2.circle(img, (round(u[0] * ONE), round((v[0] + ax[1] * 0.6) * ONE)), round(r * ONE), fc, -1,
                       cv2.LINE_AA, SHIFT)
        if rng.random() < sway and z < 30:
            leaves_out.append(Leaf(float(u[0]), float(v[0]), ax, angle, color, rng.uniform(0.8, 2.0) * min(1.5, s / 80),
                                   rng.uniform(0.3, 1.2), rng.uniform(0, 2 * np.pi), float(z)))


def _polytunnel(config: RenderConfig, cam: Camera, rng: np.random.Generator):
    h, w = config.height + 2 * SHAKE_MARGIN, config.width + 2 * SHAKE_MARGIN
    img = np.zeros((h, w, 3), np.uint8)
    yy = np.linspace(0, 1, h)[:, None]
    hz = cam.horizon_y / h
    sky = np.clip(1 - np.abs(yy - hz) * 0.6, 0, 1)
    plastic = np.array([222, 228, 226], np.float64)
    img[:] = np.clip(plastic * (0.82 + 0.18 * sky)[..., None] , 0, 255).astype(np.uint8)
    ground = np.array([58, 78, 92], np.float64)  # damp soil / ground cover (BGR)
    _fill(img, cam, [(-4, 0, 1.0), (4, 0, 1.0), (4, 0, 400), (-4, 0, 400)], ground.tolist())
    _fill(img, cam, [(-0.45, 0.001, 1.0), (0.45, 0.001, 1.0), (0.45, 0.001, 400), (-0.45, 0.001, 400)],
          [70, 92, 86])  # the walked aisle (woven ground cover)
    # tunnel hoops and lengthwise purlins
    for z in np.arange(1.5, 120, 2.4):
        phi = np.linspace(0, np.pi, 40)
        pts = _poly(cam, [(3.9 * np.cos(p), 0.4 + 3.2 * np.sin(p), z) for p in phi])
        cv2.polylines(img, [pts], False, (170, 176, 178), max(1, int(cam.scale(z) * 0.035)), cv2.LINE_AA, SHIFT)
    for px in (-2.5, 0.0, 2.5):
        py = 0.4 + 3.2 * np.sqrt(max(0.0, 1 - (px / 3.9) ** 2))
        cv2.polylines(img, [_poly(cam, [(px, py, 1.0), (px, py, 300)])], False, (185, 190, 190), 2, cv2.LINE_AA, SHIFT)
    greens = [(40, 120, 50), (50, 140, 70), (30, 100, 45), (60, 150, 90)]
    leaves: list[Leaf] = []
    sprays: list[Leaf] = []
    posts: list[Post] = []
    for side in (-1, 1):
        for bed_x in (0.75, 2.25):
            inner, outer = side * (bed_x - 0.17), side * (bed_x + 0.17)
            for z in np.arange(120, 1.0, -2.0):  # legs
                for lx in (inner, outer):
                    _fill(img, cam, [(lx - 0.02, 0, z), (lx + 0.02, 0, z), (lx + 0.02, 0.95, z), (lx - 0.02, 0.95, z)],
                          (70, 75, 80))
            _fill(img, cam, [(inner, 0.95, 1.0), (outer, 0.95, 1.0), (outer, 0.95, 300), (inner, 0.95, 300)],
                  (40, 45, 50))  # gutter
            _fill(img, cam, [(inner, 0.9, 1.0), (inner, 1.05, 1.0), (inner, 1.05, 300), (inner, 0.9, 300)],
                  (35, 80, 45))
            _foliage_blobs(img, cam, rng, sorted((inner, outer)), (0.85, 1.18), 5000 if bed_x < 1 else 2000, 1.2,
                           150, greens, (40, 40, 200), 0.12, leaves, 0.06)
            if bed_x < 1:
                for z in _sample_depths(rng, int(14 * max(config.occlusion, 0.0)), 3.0, 22.0):
                    sprays.append(_spray(cam, rng, inner - side * rng.uniform(0.0, 0.12), rng.uniform(0.8, 1.1), z,
                                         greens))
                for z in np.arange(4.0, 26.0, 4.0) if config.occlusion > 0 else ():
                    px = inner - side * 0.03
                    pts = [(px - 0.025, 0, z), (px + 0.025, 0, z), (px + 0.025, 1.7, z), (px - 0.025, 1.7, z)]
                    posts.append(Post(_poly(cam, pts), (120, 124, 128), float(z)))
    return img, leaves, sprays, posts


def _orchard(config: RenderConfig, cam: Camera, rng: np.random.Generator):
    h, w = config.height + 2 * SHAKE_MARGIN, config.width + 2 * SHAKE_MARGIN
    yy = np.linspace(0, 1, h)[:, None, None]
    top, low = np.array([200, 150, 95], np.float64), np.array([235, 215, 195], np.float64)
    t = np.clip(yy / (cam.horizon_y / h), 0, 1)
    img = np.broadcast_to((top * (1 - t) + low * t), (h, w, 3)).astype(np.uint8).copy()
    for _ in range(6):  # soft clouds
        c = (int(rng.uniform(0, w)), int(rng.uniform(0, cam.horizon_y * 0.7)))
        cv2.ellipse(img, c, (int(rng.uniform(40, 120)), int(rng.uniform(10, 25))), 0, 0, 360, (245, 242, 240), -1)
    img = cv2.GaussianBlur(img, (0, 0), 6)
    _fill(img, cam, [(-60, 0, 1.0), (60, 0, 1.0), (60, 0, 600), (-60, 0, 600)], (60, 135, 95))
    for tx in (-0.55, 0.55):  # tractor tracks
        _fill(img, cam, [(tx - 0.18, 0.001, 1.0), (tx + 0.18, 0.001, 1.0), (tx + 0.18, 0.001, 600),
                         (tx - 0.18, 0.001, 600)], (70, 120, 115))
    hy = int(cam.horizon_y)
    for x in range(0, w, 6):  # distant tree line
        top_y = hy - int(rng.uniform(4, 14))
        cv2.rectangle(img, (x, top_y), (x + 6, hy + 2), _jitter(rng, (50, 90, 60), 0.15), -1)
    greens = [(40, 110, 45), (55, 135, 65), (35, 90, 40), (70, 150, 95)]
    leaves: list[Leaf] = []
    sprays: list[Leaf] = []
    posts: list[Post] = []
    for side in (-1, 1):
        for row_x in (1.75, 5.25):
            for z in np.arange(200, 1.0, -1.3):  # trunks
                tx = side * row_x + rng.normal(0, 0.05)
                color = _jitter(rng, (45, 70, 95), 0.15)
                if z > 26 or row_x > 2 or config.occlusion <= 0:
                    _fill(img, cam, [(tx - 0.05, 0, z), (tx + 0.05, 0, z), (tx + 0.04, 1.0, z), (tx - 0.04, 1.0, z)],
                          color)
                else:
                    pts = [(tx - 0.05, 0, z), (tx + 0.05, 0, z), (tx + 0.04, 1.0, z), (tx - 0.04, 1.0, z)]
                    posts.append(Post(_poly(cam, pts), color, float(z)))
            lo, hi = side * (row_x - 0.45), side * (row_x + 0.45)
            _foliage_blobs(img, cam, rng, sorted((lo, hi)), (0.7, 3.0), 7000 if row_x < 3 else 2500, 1.2, 220, greens,
                           (40, 45, 190), 0.1, leaves, 0.05)
            if row_x < 3:
                for z in _sample_depths(rng, int(12 * max(config.occlusion, 0.0)), 3.0, 22.0):
                    sprays.append(_spray(cam, rng, lo - side * rng.uniform(0.0, 0.2), rng.uniform(1.0, 1.9), z, greens))
    return img, leaves, sprays, posts


def _spray(cam: Camera, rng: np.random.Generator, x: float, y: float, z: float, greens) -> Leaf:
    u, v = cam.project(np.array([x]), np.array([y]), np.array([z]))
    s = cam.scale(z)
    return Leaf(float(u[0]), float(v[0]), (s * rng.uniform(0.08, 0.16), s * rng.uniform(0.05, 0.1)),
                rng.uniform(0, 180), _jitter(rng, greens[rng.integers(len(greens))], 0.2),
                rng.uniform(1.0, 2.5) * min(1.5, s / 80), rng.uniform(0.3, 1.0), rng.uniform(0, 2 * np.pi), float(z))


SCENE_VARIANTS = 4  # distinct plates per look: clips share a few camera set-ups, as real datasets do


def scene_variant(seed: int) -> int:
    """Which of the look's plate variants a clip seed uses."""
    return int(seed) % SCENE_VARIANTS


@lru_cache(maxsize=8)
def build_scene(config: RenderConfig, seed: int) -> Scene:
    """The look's background plate and scene objects (cached: deterministic in config and seed)."""
    rng = np.random.default_rng([seed, 0x5CE7E])
    cam = make_camera(config)
    painter = _polytunnel if config.look == "polytunnel" else _orchard
    img, leaves, sprays, posts = painter(config, cam, rng)
    shade = _texture(rng, img.shape[:2], 3.0, 6.0) + _texture(rng, img.shape[:2], 25.0, 8.0)
    img = np.clip(img.astype(np.float32) + shade[..., None], 0, 255)
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    vignette = 1 - 0.18 * (((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2) / 2
    img = np.clip(img * vignette[..., None], 0, 255).astype(np.uint8)
    img.setflags(write=False)
    if len(leaves) > MAX_SWAYING_LEAVES:  # a sample is enough to make the canopy's flow unclean, and cheap
        keep = np.sort(rng.choice(len(leaves), MAX_SWAYING_LEAVES, replace=False))
        leaves = [leaves[i] for i in keep]
    return Scene(img, cam, GEOMETRY[config.look], tuple(leaves), tuple(sprays), tuple(posts))
