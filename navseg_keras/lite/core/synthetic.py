"""Procedural construction-site scenes with exact ground masks, deterministic per seed.

A perspective ground plane (dirt or gravel texture, ruts, puddles, shadows) bounded by rubble
and spoil heaps, obstacles standing on it (cones, barriers, pallets, walls, machinery blocks,
people-sized shapes), sky and buildings behind, and global lighting changes. The mask is
1 where the navigable ground is visible and 0 elsewhere; obstacles occlude the ground exactly.

Only numpy and OpenCV drawing: one 512x256 scene takes a few milliseconds.
"""

import os
from pathlib import Path

import cv2
import numpy as np

GROUND, NOT_GROUND = 1, 0

_DIRT = [(112, 128, 150), (90, 110, 135), (120, 120, 120), (95, 105, 110), (140, 150, 165)]  # BGR
_RUBBLE = [(70, 90, 80), (60, 75, 95), (85, 85, 75), (50, 70, 60)]
_SKY = [(235, 200, 150), (220, 215, 205), (200, 170, 120), (240, 230, 220)]
_BUILDING = [(150, 150, 160), (120, 130, 140), (90, 100, 170), (170, 175, 180), (80, 80, 90)]
_HIVIS = [(0, 140, 255), (0, 255, 220), (60, 255, 160)]


def _noise(rng, height, width, scale, amplitude):
    """Smooth value noise: a coarse random grid upsampled bicubically."""
    grid = rng.normal(0, amplitude, (max(2, height // scale), max(2, width // scale))).astype(np.float32)
    return cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)


def _textured(rng, height, width, color, grain):
    base = np.empty((height, width, 3), np.float32)
    base[:] = color
    base += _noise(rng, height, width, 16, grain)[..., None]
    base += rng.normal(0, grain * 0.6, (height, width, 1)).astype(np.float32)
    return base


def _ground_polygon(rng, height, width, horizon):
    """Navigable area: from a wide base at the bottom to a narrow stretch at the horizon."""
    vanish = rng.uniform(0.3, 0.7) * width
    left_bottom = rng.uniform(-0.4, 0.25) * width
    right_bottom = rng.uniform(0.75, 1.4) * width
    spread = rng.uniform(0.02, 0.15) * width
    return np.array([[left_bottom, height], [vanish - spread, horizon], [vanish + spread, horizon],
                     [right_bottom, height]], np.float32)


def _draw_ruts_and_puddles(rng, image, ground_mask, horizon, polygon):
    height, width = ground_mask.shape
    vanish_x = float(polygon[1:3, 0].mean())
    for _ in range(rng.integers(0, 3)):  # tyre ruts converging to the vanishing point
        x_bottom = rng.uniform(0.2, 0.8) * width
        thickness = int(rng.integers(3, 9))
        points = np.array([[x_bottom, height], [vanish_x + (x_bottom - vanish_x) * 0.05, horizon + 2]],
                          np.int32)
        shade = rng.uniform(0.55, 0.8)
        rut = np.zeros_like(ground_mask)
        cv2.polylines(rut, [points], False, 1, thickness)
        image[rut.astype(bool)] *= shade
    for _ in range(rng.integers(0, 3)):  # puddles: reflective, still navigable
        cy = int(rng.uniform(horizon + 0.2 * (height - horizon), height * 0.95))
        depth = (cy - horizon) / max(1, height - horizon)
        axes = (int(rng.uniform(10, 60) * depth * width / 512) + 2, int(rng.uniform(3, 12) * depth) + 1)
        cx = int(rng.uniform(0.1, 0.9) * width)
        puddle = np.zeros_like(ground_mask)
        cv2.ellipse(puddle, (cx, cy), axes, 0, 0, 360, 1, -1)
        puddle = puddle.astype(bool) & ground_mask.astype(bool)
        image[puddle] = image[puddle] * 0.5 + np.array(_SKY[rng.integers(len(_SKY))], np.float32) * 0.45


def _obstacle(rng, canvas, mask, kind, x, base_y, scale):
    """Draws one obstacle standing at (x, base_y), scaled by distance; marks it not-ground."""
    s = scale
    def fill(points, color):
        points = np.asarray(points, np.int32)
        cv2.fillPoly(canvas, [points], color)
        cv2.fillPoly(mask, [points], NOT_GROUND)

    if kind == "cone":
        w, h = 10 * s, 26 * s
        fill([[x - w, base_y], [x + w, base_y], [x, base_y - h]], (0, 100, 250))
        band = base_y - h * 0.45
        cv2.line(canvas, (int(x - w * 0.5), int(band)), (int(x + w * 0.5), int(band)), (240, 240, 240),
                 max(1, int(3 * s)))
    elif kind == "barrier":
        w, h = 45 * s, 18 * s
        fill([[x - w, base_y], [x + w, base_y], [x + w, base_y - h], [x - w, base_y - h]], (30, 30, 220))
        for i in range(0, 6, 2):
            x0 = x - w + i * w / 3
            cv2.fillPoly(canvas, [np.array([[x0, base_y - h], [x0 + w / 3, base_y - h],
                                            [x0 + w / 3, base_y], [x0, base_y]], np.int32)], (235, 235, 235))
    elif kind == "pallet":
        w, h = 35 * s, 12 * s
        fill([[x - w, base_y], [x + w, base_y], [x + w, base_y - h], [x - w, base_y - h]], (60, 110, 160))
        for i in range(4):
            y = int(base_y - h + (i + 0.5) * h / 4)
            cv2.line(canvas, (int(x - w), y), (int(x + w), y), (40, 80, 120), max(1, int(s)))
    elif kind == "wall":
        w, h = rng.uniform(60, 140) * s, rng.uniform(30, 60) * s
        color = _BUILDING[rng.integers(len(_BUILDING))]
        fill([[x - w, base_y], [x + w, base_y], [x + w, base_y - h], [x - w, base_y - h]], color)
    elif kind == "machine":
        w, h = 50 * s, 45 * s
        fill([[x - w, base_y - 8 * s], [x + w, base_y - 8 * s], [x + w, base_y - h * 0.6],
              [x + w * 0.2, base_y - h * 0.6], [x + w * 0.1, base_y - h], [x - w * 0.6, base_y - h],
              [x - w * 0.7, base_y - h * 0.6], [x - w, base_y - h * 0.6]], (0, 190, 240))
        fill([[x - w * 0.5, base_y - h * 0.95], [x, base_y - h * 0.95], [x, base_y - h * 0.65],
              [x - w * 0.5, base_y - h * 0.65]], (60, 50, 40))
        for wx in (x - w * 0.6, x + w * 0.6):
            cv2.circle(canvas, (int(wx), int(base_y - 8 * s)), max(2, int(9 * s)), (25, 25, 25), -1)
            cv2.circle(mask, (int(wx), int(base_y - 8 * s)), max(2, int(9 * s)), NOT_GROUND, -1)
    else:  # person-sized shape in high-visibility clothing
        w, h = 7 * s, 42 * s
        fill([[x - w, base_y], [x + w, base_y], [x + w, base_y - h * 0.8], [x - w, base_y - h * 0.8]],
             _HIVIS[rng.integers(len(_HIVIS))])
        radius = max(2, int(5 * s))
        cv2.circle(canvas, (int(x), int(base_y - h * 0.8 - radius)), radius, (120, 150, 190), -1)
        cv2.circle(mask, (int(x), int(base_y - h * 0.8 - radius)), radius, NOT_GROUND, -1)


OBSTACLES = ("cone", "barrier", "pallet", "wall", "machine", "person")


def generate_scene(seed, height=256, width=512):
    """Returns one synthetic scene: ``(image RGB uint8 HxWx3, mask uint8 HxW in {0, 1})``."""
    rng = np.random.default_rng(seed)
    horizon = int(rng.uniform(0.3, 0.5) * height)
    image = np.zeros((height, width, 3), np.float32)
    # Sky and buildings above the horizon.
    sky_top, sky_bottom = np.array(_SKY[rng.integers(len(_SKY))]), np.array(_SKY[rng.integers(len(_SKY))])
    ramp = np.linspace(0, 1, horizon + 1, dtype=np.float32)[:, None, None]
    image[: horizon + 1] = sky_top * (1 - ramp) + sky_bottom * ramp
    x = -rng.uniform(0, 40)
    while x < width:
        w = rng.uniform(0.05, 0.2) * width
        top = horizon - rng.uniform(0.05, 0.9) * horizon
        color = np.array(_BUILDING[rng.integers(len(_BUILDING))], np.float32)
        x0, x1 = int(max(0, x)), int(min(width, x + w))
        if rng.uniform() < 0.8 and x1 > x0:
            image[int(top): horizon + 1, x0:x1] = color + rng.normal(0, 6)
        x += w
    # Off-limits terrain below the horizon, then the navigable ground polygon on it.
    below = height - horizon
    rubble = _textured(rng, below, width, _RUBBLE[rng.integers(len(_RUBBLE))], 22)
    dirt = _textured(rng, below, width, _DIRT[rng.integers(len(_DIRT))], 12)
    mask = np.zeros((height, width), np.uint8)
    polygon = _ground_polygon(rng, height, width, horizon)
    cv2.fillPoly(mask, [polygon.astype(np.int32)], GROUND)
    mask[:horizon] = NOT_GROUND
    ground_rows = mask[horizon:].astype(bool)
    image[horizon:] = np.where(ground_rows[..., None], dirt, rubble)
    for _ in range(rng.integers(0, 3)):  # spoil heaps on the edges (not navigable)
        cx = rng.choice([rng.uniform(-0.1, 0.25), rng.uniform(0.75, 1.1)]) * width
        cy = rng.uniform(horizon + 5, height)
        axes = (int(rng.uniform(30, 120)), int(rng.uniform(15, 50)))
        heap = np.zeros_like(mask)
        cv2.ellipse(heap, (int(cx), int(cy)), axes, 0, 180, 360, 1, -1)
        heap = heap.astype(bool)
        image[heap] = np.array(_RUBBLE[rng.integers(len(_RUBBLE))], np.float32) * rng.uniform(0.6, 1.1)
        mask[heap] = NOT_GROUND
    _draw_ruts_and_puddles(rng, image, mask, horizon, polygon)
    if rng.uniform() < 0.5:  # a cast shadow across the ground: still ground
        shadow = np.zeros_like(mask)
        xs = rng.uniform(0, width, 2)
        cv2.fillPoly(shadow, [np.array([[xs[0], height], [xs[1], horizon], [xs[1] + 80, horizon],
                                        [xs[0] + 200, height]], np.int32)], 1)
        image[shadow.astype(bool)] *= rng.uniform(0.45, 0.75)
    # Obstacles, far ones first so that near ones occlude them.
    bases = np.sort(rng.uniform(horizon + 4, height + 10, rng.integers(1, 7)))
    for base_y in bases:
        scale = (base_y - horizon) / max(1, below) * 2.2 * height / 256
        _obstacle(rng, image, mask, OBSTACLES[rng.integers(len(OBSTACLES))],
                  rng.uniform(0.05, 0.95) * width, base_y, scale)
    # Lighting: exposure, contrast and a colour cast, then sensor noise.
    gain, contrast = rng.uniform(0.6, 1.35), rng.uniform(0.75, 1.2)
    cast = rng.uniform(0.9, 1.1, 3).astype(np.float32)
    image = ((image - 128) * contrast + 128) * gain * cast
    image += rng.normal(0, 3, image.shape).astype(np.float32)
    bgr = np.clip(image, 0, 255).astype(np.uint8)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), mask


def calibration_scenes(height, width, count=16):
    """``count`` synthetic scenes as a float32 batch in [0, 1]: the int8 calibration of the benchmarks'
    random-weight exports (latency does not depend on which frames calibrated them)."""
    return np.stack([generate_scene(i, height, width)[0] for i in range(count)]).astype(np.float32) / 255.0


def write_synthetic_split(directory, count, seed, height=256, width=512):
    """Writes ``count`` scenes as ``images/NNNNN.png`` and ``masks/NNNNN.png`` (0/1); returns it.

    Scene ``i`` uses seed ``seed * 100003 + i``, so splits with different seeds never share
    scenes and a split is the same on every machine. An already complete folder is reused.
    """
    directory = Path(directory)
    images, masks = directory / "images", directory / "masks"
    names = [f"{i:05d}.png" for i in range(count)]
    if all((images / n).exists() and (masks / n).exists() for n in names):
        return directory
    images.mkdir(parents=True, exist_ok=True)
    masks.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        image, mask = generate_scene(seed * 100003 + i, height, width)
        # Write through a temporary name so an interrupted run never leaves a truncated PNG; the
        # name is per process because several workers of one run may fill the same cache.
        for folder, array in ((images, cv2.cvtColor(image, cv2.COLOR_RGB2BGR)), (masks, mask)):
            tmp = folder / f".{os.getpid()}.{name}"
            cv2.imwrite(str(tmp), array)
            tmp.replace(folder / name)
    return directory
