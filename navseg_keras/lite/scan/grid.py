"""A bird's-eye occupancy grid in front of the camera, from the ground mask and the scan.

Cells are free where the ground that reaches the image's bottom edge projects (the region below
the free-space boundary: ground seen past an obstacle is left unknown, as a planner should not
plan through what may be a false island), occupied where the scan's beams end, unknown
elsewhere (outside the view, behind obstacles). Values as ``nav_msgs/OccupancyGrid``: -1 unknown,
0 free, 100 occupied. Cell ``[j, i]`` lies at ``GroundGrid.x[i]`` ahead and ``GroundGrid.y[j]`` to the
left (y rising with j from the grid's right edge), so the array is the message's row-major data.
"""

import cv2
import numpy as np

UNKNOWN, FREE, OCCUPIED = -1, 0, 100
INSET_COLOURS_BGR = {UNKNOWN: (60, 60, 60), FREE: (90, 200, 40), OCCUPIED: (40, 40, 230)}


class GroundGrid:
    """The cells of ``camera.grid`` and, once per image size, the pixel each cell's centre falls on."""

    def __init__(self, camera):
        settings = camera.grid
        self.camera, self.resolution = camera, settings.resolution_m
        self.nx = max(1, int(round(settings.forward_m / self.resolution)))
        self.ny = max(1, int(round(settings.width_m / self.resolution)))
        self.origin_x, self.origin_y = 0.0, -self.ny * self.resolution / 2
        self.x = self.origin_x + (np.arange(self.nx) + 0.5) * self.resolution
        self.y = self.origin_y + (np.arange(self.ny) + 0.5) * self.resolution
        centres = np.stack(np.broadcast_arrays(self.x[None, :], self.y[:, None]), axis=-1).reshape(-1, 2)
        pixels = camera.ground_to_image(centres)
        seen = np.isfinite(pixels).all(axis=1)
        u = np.rint(np.where(seen, pixels[:, 0], -1)).astype(np.int64)
        v = np.where(seen, pixels[:, 1], -1.0)
        seen &= (u >= 0) & (u < camera.width) & (v >= -0.5) & (v < camera.height - 0.5)
        self._seen = np.flatnonzero(seen)
        # a cell is free when its centre lies at or below the centre of its column's first ground pixel:
        # the contact lies somewhere between that pixel's centre and the one above it
        self._u, self._v = u[self._seen], v[self._seen]

    def occupancy(self, boundary, scan=None):
        """The grid (ny, nx) int8 of one frame: ``boundary`` per column (rows 0..H) and the frame's
        :class:`~navseg_keras.lite.scan.projection.Scan` (its contacts become occupied cells)."""
        grid = np.full(self.ny * self.nx, UNKNOWN, np.int8)
        free = self._v >= np.asarray(boundary)[self._u]
        grid[self._seen[free]] = FREE
        grid = grid.reshape(self.ny, self.nx)
        if scan is not None:
            # from the beams, not the columns: a column crossing an obstacle's leaning vertical edge sees the
            # edge, not its foot, and lands behind it on the same bearing; the beam keeps the nearest
            hit = np.isfinite(scan.ranges)
            angles = scan.angle_min + np.flatnonzero(hit) * scan.angle_increment
            ranges = scan.ranges[hit].astype(np.float64)
            i = np.floor((ranges * np.cos(angles) - self.origin_x) / self.resolution).astype(np.int64)
            j = np.floor((ranges * np.sin(angles) - self.origin_y) / self.resolution).astype(np.int64)
            inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
            grid[j[inside], i[inside]] = OCCUPIED
        return grid


def draw_inset(grid, height):
    """A BGR picture of ``grid`` as seen from above, forward up and the camera at the bottom centre,
    ``height`` pixels tall: what the overlay video shows in its corner."""
    seen_from_above = grid[::-1, ::-1].T  # rows: far to near; columns: left to right
    width = max(1, int(round(height * seen_from_above.shape[1] / seen_from_above.shape[0])))
    seen_from_above = cv2.resize(seen_from_above, (width, height), interpolation=cv2.INTER_NEAREST)
    picture = np.empty((height, width, 3), np.uint8)
    for value in (UNKNOWN, FREE):
        picture[seen_from_above == value] = INSET_COLOURS_BGR[value]
    # obstacles drawn three pixels wide: a cell is often under a pixel of the inset
    occupied = cv2.dilate((seen_from_above == OCCUPIED).astype(np.uint8), np.ones((3, 3), np.uint8))
    picture[occupied.astype(bool)] = INSET_COLOURS_BGR[OCCUPIED]
    cv2.circle(picture, (width // 2, height - 1), max(2, height // 40), (255, 255, 255), -1)
    cv2.rectangle(picture, (0, 0), (width - 1, height - 1), (255, 255, 255), 1)
    return picture


def with_inset(image, grid, share=0.35):
    """``image`` (BGR) with the grid's bird's-eye picture in its top-right corner, ``share`` of its height."""
    inset = draw_inset(grid, max(16, int(image.shape[0] * share)))
    height, width = inset.shape[:2]
    width = min(width, image.shape[1])
    image[:height, image.shape[1] - width:] = inset[:, :width]
    return image
