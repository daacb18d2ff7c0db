"""The free-space boundary on the ground plane: per image column, where the ground ends, in metres.

The row where the ground reaching the image's bottom edge ends is where an obstacle stands on the
ground, so on flat ground it projects to the obstacle's foot: one calibrated camera becomes a
virtual 2-D laser scanner. Each column's contact, taken at the edge between its last obstacle
pixel and its first ground pixel (row ``boundary - 0.5``), is intersected with the ground plane
once per image size (a table), so a frame costs a lookup and a resampling onto the LaserScan's
evenly spaced angles.

Ranges follow REP 117: ``+inf`` no return (the ground reaches the horizon, the image's top edge or
past ``range_max_m``), ``-inf`` too close (the boundary touches the image's bottom edge, or lies
nearer than ``range_min_m``), ``NaN`` a column the model is unsure of. What the scan cannot see:
overhangs (a table top's legs are the contact, not its edge), holes and drops below the ground
plane, and slopes (a ramp up reads nearer, a ramp down farther, than the obstacle is).
"""

from dataclasses import dataclass

import numpy as np

OK, NO_RETURN, TOO_CLOSE, UNSURE = 0, 1, 2, 3
STATUS_NAMES = ("ok", "no_return", "too_close", "unsure")


@dataclass
class Scan:
    """One frame's scan: ``ranges`` (float32, metres, +inf / -inf / NaN as REP 117) at angles
    ``angle_min + i * angle_increment`` (radians, counter-clockwise from forward: the image's left
    edge is the largest angle), and per image column the ground contact (``column_x``, ``column_y``
    in metres, NaN without one) and its status (:data:`STATUS_NAMES`)."""

    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    column_x: np.ndarray
    column_y: np.ndarray
    column_status: np.ndarray
    frame_id: str

    def json_line(self, stamp):
        """What ``navseg stream --scan`` writes for a frame: metres, null for anything but a return."""
        ranges = np.round(self.ranges.astype(np.float64), 4).tolist()  # rounded in numpy: 960 beams, every frame
        for beam in np.flatnonzero(~np.isfinite(self.ranges)):
            ranges[beam] = None
        return {"stamp": stamp, "frame_id": self.frame_id, "angle_min": round(self.angle_min, 6),
                "angle_increment": round(self.angle_increment, 8), "range_min": self.range_min,
                "range_max": self.range_max, "ranges": ranges,
                "too_close": int(np.count_nonzero(np.isneginf(self.ranges))),
                "unsure": int(np.count_nonzero(np.isnan(self.ranges)))}


class GroundProjector:
    """Turns a frame's free-space boundary into a :class:`Scan`, for frames of the camera's size."""

    def __init__(self, camera):
        self.camera = camera
        self.settings = camera.scan
        width, height = camera.width, camera.height
        rows = np.arange(height + 1, dtype=np.float64) - 0.5  # boundary r: the contact between rows r-1 and r
        columns = np.arange(width, dtype=np.float64)
        pixels = np.stack(np.broadcast_arrays(columns[None, :], rows[:, None]), axis=-1).reshape(-1, 2)
        ground = camera.image_to_ground(pixels).reshape(height + 1, width, 2)
        self.x, self.y = ground[..., 0], ground[..., 1]
        self.range = np.hypot(self.x, self.y)
        # a bearing for every contact, where the ray meets the ground or not (its heading, horizontal)
        if camera.homography is None:
            rays = camera.image_to_rays(pixels).reshape(height + 1, width, 3)
            bearing = np.arctan2(rays[..., 1], rays[..., 0])
        else:
            bearing = np.arctan2(self.y, self.x)
            bearing = _filled_along_columns(bearing)
        self.bearing = bearing
        visible = np.isfinite(self.range)
        if not visible.any():
            from navseg_keras.lite.scan.camera import CameraError

            raise CameraError(f"--camera {camera.source}: no pixel sees the ground")
        left = bearing[:, 0][visible[:, 0]]
        right = bearing[:, -1][visible[:, -1]]
        if not left.size or not right.size:
            left, right = bearing[visible].max(keepdims=True), bearing[visible].min(keepdims=True)
        self.angle_max, self.angle_min = float(left.max()), float(right.min())
        if not self.angle_max > self.angle_min:
            from navseg_keras.lite.scan.camera import CameraError

            raise CameraError(f"--camera {camera.source}: the image's left edge does not look left of its right edge "
                              "on the ground (a roll near 90 degrees, or a one-column image); check mount.roll_deg")
        beams = self.settings.beams or width
        self.angle_increment = (self.angle_max - self.angle_min) / max(1, beams - 1)
        self.beams = beams
        self._columns = np.arange(width)

    def project(self, boundary, column_confidence=None):
        """The :class:`Scan` of a frame whose free-space boundary is ``boundary`` (length W, rows 0..H,
        :func:`~navseg_keras.lite.masks.freespace.freespace_boundary`); ``column_confidence`` (length W, in
        [0, 1]) marks the columns below ``scan.min_confidence`` unsure."""
        boundary = np.asarray(boundary)
        height = self.camera.height
        if boundary.shape != (self.camera.width,):
            from navseg_keras.lite.scan.camera import CameraError

            raise CameraError(f"--camera {self.camera.source}: a boundary of {boundary.shape[0]} columns for a camera "
                              f"of {self.camera.width}; the frames and the camera file differ in size")
        settings = self.settings
        columns = self._columns
        rows = np.clip(boundary, 0, height)
        ranges = self.range[rows, columns]
        status = np.full(len(columns), OK, np.int8)
        status[~np.isfinite(ranges) | (rows == 0) | (ranges > settings.range_max_m)] = NO_RETURN
        status[(rows == height) | (ranges < settings.range_min_m)] = TOO_CLOSE
        if column_confidence is not None and settings.min_confidence > 0:
            status[np.asarray(column_confidence) < settings.min_confidence] = UNSURE
        bearing = self.bearing[np.minimum(rows, height - 1) if height else rows, columns]
        ok = status == OK
        x = np.where(ok, self.x[rows, columns], np.nan)
        y = np.where(ok, self.y[rows, columns], np.nan)
        return Scan(self.angle_min, self.angle_max, self.angle_increment, settings.range_min_m, settings.range_max_m,
                    self._resample(bearing, np.where(ok, ranges, np.inf), status), x, y, status,
                    self.camera.frame_id)

    def _resample(self, bearing, ranges, status):
        """The columns' ranges on the scan's evenly spaced beams: per beam the nearest return among the
        columns it holds and, where it holds none, among the two columns whose bearings bracket it
        (conservative, as a laser sees the nearest surface). A beam without a return is too close,
        unsure or no return, in that order, as its columns are."""
        beams = self.beams
        index = np.rint((bearing - self.angle_min) / self.angle_increment).astype(np.int64)
        inside = (index >= 0) & (index < beams)
        # one key per column: its status's rank, then its range, so that one minimum picks both
        key = _PRIORITY[status] * _KEY_STEP + np.where(status == OK, ranges, 0.0)
        best = np.full(beams, np.inf)
        np.minimum.at(best, index[inside], key[inside])
        empty = np.flatnonzero(np.isinf(best))
        if empty.size and np.count_nonzero(inside) >= 2:
            order = np.argsort(bearing[inside])
            sorted_bearing, sorted_key = bearing[inside][order], key[inside][order]
            after = np.clip(np.searchsorted(sorted_bearing, self.angle_min + empty * self.angle_increment), 1,
                            len(order) - 1)
            best[empty] = np.minimum(sorted_key[after - 1], sorted_key[after])
        rank = np.where(np.isfinite(best), best // _KEY_STEP, _PRIORITY[NO_RETURN])
        out = np.choose(rank.astype(np.int64), [best, np.full(beams, -np.inf), np.full(beams, np.nan),
                                                np.full(beams, np.inf)])
        return out.astype(np.float32)


# the rank of each status in a beam holding several columns: a return, too close, unsure, no return
_PRIORITY = np.array([0, 3, 1, 2], np.float64)[[OK, NO_RETURN, TOO_CLOSE, UNSURE]]
_KEY_STEP = 1e6  # above any range in metres


def _filled_along_columns(values):
    """NaNs of each column replaced by the column's nearest finite value (a homography's sky rows)."""
    filled = values.copy()
    for column in range(values.shape[1]):
        finite = np.flatnonzero(np.isfinite(values[:, column]))
        if finite.size:
            nearest = finite[np.clip(np.searchsorted(finite, np.arange(values.shape[0])), 0, finite.size - 1)]
            filled[:, column] = values[nearest, column]
    return filled
