"""Rendered scenes with known geometry: a textured flat ground and boxes standing on it, seen through
a camera with lens distortion. The ground truth the scan is checked against (tests/lite/test_scan.py,
bench/scan.py).

The renderer is written apart from the projection it checks: its own camera axes (built from the
pitch and roll, not :meth:`Camera.rotation`), its own inverse of the plumb_bob lens model (fixed-point
iterations, not OpenCV's), and ray casting against the ground and the boxes.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """An axis-aligned box on the ground: ``x0..x1`` metres ahead, ``y0..y1`` to the left, ``height`` tall."""

    x0: float
    x1: float
    y0: float
    y1: float
    height: float = 1.0


def camera_axes(pitch_deg, roll_deg):
    """The camera's right, down and forward axes in the ground frame (x forward, y left, z up)."""
    pitch, roll = math.radians(pitch_deg), math.radians(roll_deg)
    forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    right = np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    # roll about the forward axis, right side down for a positive angle
    return (math.cos(roll) * right + math.sin(roll) * down, -math.sin(roll) * right + math.cos(roll) * down, forward)


def undistort_plumb_bob(xd, yd, coefficients, iterations=30):
    """Normalized pinhole coordinates of distorted ones under the plumb_bob model (k1, k2, p1, p2, k3)."""
    k1, k2, p1, p2, k3 = (list(coefficients) + [0.0] * 5)[:5]
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 ** 3
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x, y = (xd - dx) / radial, (yd - dy) / radial
    return x, y


def pixel_rays(camera, u, v):
    """Ray directions in the ground frame of pixels at ``u``, ``v`` (arrays of one shape)."""
    matrix = camera.matrix
    xd = (np.asarray(u, np.float64) - matrix[0, 2]) / matrix[0, 0]
    yd = (np.asarray(v, np.float64) - matrix[1, 2]) / matrix[1, 1]
    if camera.distortion_model not in ("plumb_bob", "none"):
        raise ValueError(f"the renderer models plumb_bob lenses, not {camera.distortion_model}")
    x, y = undistort_plumb_bob(xd, yd, camera.distortion) if camera.distortion.size else (xd, yd)
    right, down, forward = camera_axes(camera.pitch_deg, camera.roll_deg)
    return x[..., None] * right + y[..., None] * down + forward


def cast(camera, boxes, u, v):
    """``(what, distance along the ray)`` for pixels ``u``, ``v``: what is 0 sky, 1 ground, 2 a box."""
    rays = pixel_rays(camera, u, v)
    origin = np.array([0.0, 0.0, camera.height_m])
    with np.errstate(divide="ignore", invalid="ignore"):
        ground = np.where(rays[..., 2] < -1e-12, origin[2] / -rays[..., 2], np.inf)
        nearest_box = np.full(ground.shape, np.inf)
        for box in boxes:
            low = np.array([box.x0, box.y0, 0.0]) - origin
            high = np.array([box.x1, box.y1, box.height]) - origin
            t0, t1 = low / rays, high / rays
            enter = np.nanmax(np.minimum(t0, t1), axis=-1)
            leave = np.nanmin(np.maximum(t0, t1), axis=-1)
            hit = (leave >= enter) & (leave > 0)
            nearest_box = np.where(hit, np.minimum(nearest_box, np.maximum(enter, 0.0)), nearest_box)
    what = np.where(nearest_box < ground, 2, np.where(np.isfinite(ground), 1, 0))
    return what, np.minimum(ground, nearest_box), rays


def render(camera, boxes, checker_m=0.5):
    """``(frame BGR uint8, ground mask uint8 0/1)`` of the scene seen through ``camera``."""
    v, u = np.mgrid[0:camera.height, 0:camera.width].astype(np.float64)
    what, distance, rays = cast(camera, boxes, u, v)
    points = np.array([0.0, 0.0, camera.height_m]) + rays * np.where(np.isfinite(distance), distance, 0)[..., None]
    frame = np.empty((camera.height, camera.width, 3), np.uint8)
    frame[:] = (235, 206, 135)  # sky
    checker = ((np.floor(points[..., 0] / checker_m) + np.floor(points[..., 1] / checker_m)) % 2).astype(bool)
    ground = what == 1
    frame[ground & checker] = (120, 120, 120)
    frame[ground & ~checker] = (70, 80, 90)
    frame[what == 2] = (30, 90, 200)
    return frame, ground.astype(np.uint8)


def true_contacts(camera, boxes, boundary):
    """Per column, the ground position (x, y) where the box it sees meets the ground: the ray's
    ground point at the exact row between the box and the ground below it (bisection between rows
    ``boundary - 1`` and ``boundary``); NaN for columns that see no box at their boundary, and for
    columns where the box's edge above the ground hides the ground (a vertical edge that leans across
    columns, by perspective or the lens): there the column sees no foot to measure."""
    columns = np.arange(camera.width, dtype=np.float64)
    boundary = np.asarray(boundary)
    above, _, _ = cast(camera, boxes, columns, np.maximum(boundary - 1, 0).astype(np.float64))
    sees_box = (boundary > 0) & (boundary < camera.height) & (above == 2)
    low, high = boundary - 1.0, boundary.astype(np.float64)  # box at low, ground at high
    for _ in range(40):
        middle = (low + high) / 2
        what, _, _ = cast(camera, boxes, columns, middle)
        low, high = np.where(what == 2, middle, low), np.where(what == 2, high, middle)
    _, distance, box_rays = cast(camera, boxes, columns, low)
    box_point_height = camera.height_m + box_rays[:, 2] * distance
    foot = box_point_height < 0.01  # the box's pixel above the transition is at its foot
    rays = pixel_rays(camera, columns, high)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = camera.height_m / -rays[:, 2]
    contact = rays[:, :2] * scale[:, None]
    contact[~(sees_box & foot)] = np.nan
    return contact


def steady_beams(truth, edge_beams=4):
    """The beams further than ``edge_beams`` from a jump of ``truth`` (a box's edge): there a beam may
    hold the nearer box, as it keeps the nearest surface of the columns it spans."""
    jump = np.concatenate([[0], np.abs(np.diff(np.nan_to_num(truth, posinf=99)))]) > 0.05
    return ~np.convolve(jump, np.ones(2 * edge_beams + 1, bool), mode="same").astype(bool)


def beam_truth(boxes, angles):
    """The range along each ground-plane bearing in ``angles`` to the nearest box footprint (inf for none)."""
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    best = np.full(len(angles), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for box in boxes:
            t0 = np.array([box.x0, box.y0]) / direction
            t1 = np.array([box.x1, box.y1]) / direction
            enter = np.nanmax(np.minimum(t0, t1), axis=-1)
            leave = np.nanmin(np.maximum(t0, t1), axis=-1)
            hit = (leave >= enter) & (enter > 0)
            best = np.where(hit, np.minimum(best, enter), best)
    return best
