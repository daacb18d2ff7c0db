"""A calibrated camera and how it is mounted above the ground: what turns image rows into metres.

:class:`Camera` holds the intrinsics, the lens distortion and the mount (height, pitch, roll), or a
ground homography, and maps pixels to the ground and back; ``navseg_keras.lite.scan.camera_files``
reads one from the calibration files users have.

The ground frame (REP-103): origin on the ground below the camera, x forward along the camera's
heading, y to the left, z up; LaserScan angles count counter-clockwise from x.
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from navseg_keras.lite.core.errors import UserError

ASPECT_TOLERANCE = 0.01  # frames of another size are taken when their aspect ratio is the calibration's


class CameraError(UserError):
    """A camera file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class ScanSettings:
    """The LaserScan's limits: ranges outside [range_min_m, range_max_m] are -inf / +inf (REP 117);
    ``beams`` evenly spaced angles (0: one per image column); columns whose boundary confidence
    (:func:`~navseg_keras.lite.scan.scanner.column_confidence`, in [0, 1]) is below
    ``min_confidence`` are NaN (0 marks none)."""

    range_min_m: float = 0.2
    range_max_m: float = 10.0
    beams: int = 0
    min_confidence: float = 0.0


@dataclass(frozen=True)
class GridSettings:
    """The bird's-eye OccupancyGrid in front of the camera: ``forward_m`` ahead, ``width_m`` across."""

    resolution_m: float = 0.05
    forward_m: float = 10.0
    width_m: float = 8.0


@dataclass(frozen=True)
class Camera:
    """Intrinsics (``matrix`` 3x3, ``distortion`` and its model) for ``width`` x ``height`` frames, and
    the mount (``height_m``, ``pitch_deg``, ``roll_deg``); or a ground ``homography`` (image pixel to
    ground metres) in place of both."""

    width: int
    height: int
    matrix: np.ndarray | None = None
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(0))
    distortion_model: str = "none"
    height_m: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    homography: np.ndarray | None = None
    frame_id: str = "camera_ground"
    scan: ScanSettings = ScanSettings()
    grid: GridSettings = GridSettings()
    source: str = "camera"

    def rotation(self):
        """The ground frame's axes from the camera's optical ones (x right, y down, z forward)."""
        level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        pitch, roll = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        about_y = np.array([[math.cos(pitch), 0.0, math.sin(pitch)], [0.0, 1.0, 0.0],
                            [-math.sin(pitch), 0.0, math.cos(pitch)]])
        about_x = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(roll), -math.sin(roll)],
                            [0.0, math.sin(roll), math.cos(roll)]])
        return about_y @ about_x @ level

    def for_size(self, height, width, what="the frames"):
        """This camera for frames of ``height`` x ``width``: the intrinsics scaled when only the
        resolution differs (same aspect ratio), refused otherwise."""
        if (height, width) == (self.height, self.width):
            return self
        sx, sy = width / self.width, height / self.height
        if self.homography is not None or abs(sx / sy - 1) > ASPECT_TOLERANCE:
            kind = "its ground points were measured" if self.homography is not None else "it was calibrated"
            raise CameraError(f"--camera {self.source}: {what} are {width}x{height} but {kind} at "
                              f"{self.width}x{self.height}; calibrate at this size"
                              + ("" if self.homography is not None else " or resize the frames to the same aspect ratio"))
        matrix = self.matrix.copy()
        matrix[0] *= sx
        matrix[1] *= sy
        # OpenCV's pixel centres sit at integers: scaling keeps the image's corners in place
        matrix[0, 2] += (sx - 1) / 2
        matrix[1, 2] += (sy - 1) / 2
        return replace(self, width=width, height=height, matrix=matrix)

    def image_to_rays(self, points):
        """Unit-free ray directions in the ground frame for pixel ``points`` (N, 2), lens undistorted."""
        normal = self._undistorted(points)
        rays = np.concatenate([normal, np.ones((len(normal), 1))], axis=1)
        return rays @ self.rotation().T

    def image_to_ground(self, points):
        """Ground positions (N, 2) in metres, x forward and y left, of pixel ``points`` (N, 2); NaN for a
        pixel whose ray does not meet the ground in front of the camera (at or above the horizon)."""
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if self.homography is not None:
            mapped = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ self.homography.T
            with np.errstate(divide="ignore", invalid="ignore"):
                ground = mapped[:, :2] / mapped[:, 2:3]
            # a homography maps the horizon to infinity and the sky to points behind the camera
            behind = (mapped[:, 2] * self._homography_sign <= 1e-12) | (ground[:, 0] <= 0)
            ground[behind] = np.nan
            return ground
        rays = self.image_to_rays(points)
        down = rays[:, 2] < -1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(down, self.height_m / -rays[:, 2], np.nan)
        return rays[:, :2] * scale[:, None]

    @property
    def _homography_sign(self):
        """The sign of the homography's third coordinate on the ground the camera sees (its bottom centre)."""
        centre = self.homography @ np.array([self.width / 2, self.height - 1.0, 1.0])
        return 1.0 if centre[2] >= 0 else -1.0

    def ground_to_image(self, ground):
        """Pixel positions (N, 2) of ground points (N, 2) in metres; NaN for a point behind the camera."""
        import cv2

        ground = np.asarray(ground, np.float64).reshape(-1, 2)
        if self.homography is not None:
            inverse = np.linalg.inv(self.homography)
            mapped = np.concatenate([ground, np.ones((len(ground), 1))], axis=1) @ inverse.T
            with np.errstate(divide="ignore", invalid="ignore"):
                pixels = mapped[:, :2] / mapped[:, 2:3]
            pixels[mapped[:, 2] * self._homography_sign <= 1e-12] = np.nan  # only for the sign's side
            pixels[ground[:, 0] <= 0] = np.nan
            return pixels
        points = np.concatenate([ground, np.zeros((len(ground), 1))], axis=1) - [0.0, 0.0, self.height_m]
        in_camera = points @ self.rotation()  # R^T applied to each row: ground -> optical axes
        pixels = np.full((len(ground), 2), np.nan)
        ahead = in_camera[:, 2] > 1e-6
        if ahead.any():
            # only points ahead of the lens: OpenCV's distortion polynomials fold points far off axis back in
            normal = in_camera[ahead, :2] / in_camera[ahead, 2:3]
            limit = self._max_normal_radius()
            inside = np.hypot(normal[:, 0], normal[:, 1]) <= limit
            chosen = np.flatnonzero(ahead)[inside]
            objects = in_camera[chosen].reshape(-1, 1, 3)
            if len(chosen):
                zero = np.zeros(3)
                if self.distortion_model == "equidistant":
                    projected, _ = cv2.fisheye.projectPoints(objects, zero, zero, self.matrix, self.distortion[:4])
                else:
                    projected, _ = cv2.projectPoints(objects, zero, zero, self.matrix,
                                                     self.distortion if self.distortion.size else None)
                pixels[chosen] = projected.reshape(-1, 2)
        return pixels

    def _max_normal_radius(self):
        """How far off axis (normalized) the image reaches, with a margin: beyond it the lens model is not valid."""
        corners = np.array([[0, 0], [self.width - 1, 0], [0, self.height - 1], [self.width - 1, self.height - 1]],
                           np.float64)
        return 1.2 * float(np.max(np.hypot(*self._undistorted(corners).T)))

    def _undistorted(self, points):
        """Normalized pinhole coordinates (N, 2) of pixel ``points``: the lens model inverted to a
        thousandth of a pixel (OpenCV's default five iterations leave a tenth at a wide lens's corners)."""
        import cv2

        points = np.asarray(points, np.float64).reshape(-1, 1, 2)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
        if self.distortion_model == "equidistant":
            normal = cv2.fisheye.undistortPoints(points, self.matrix, self.distortion[:4], criteria=criteria)
        elif not self.distortion.size:
            normal = cv2.undistortPoints(points, self.matrix, None)
        elif hasattr(cv2, "undistortPointsIter"):  # OpenCV 4: the iterations' own name
            normal = cv2.undistortPointsIter(points, self.matrix, self.distortion, None, None, criteria)
        else:
            normal = cv2.undistortPoints(points, self.matrix, self.distortion, R=None, P=None, criteria=criteria)
        return normal.reshape(-1, 2)
