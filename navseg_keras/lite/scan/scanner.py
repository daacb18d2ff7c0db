"""One object per stream that turns each frame's boundary into its scan and grid, sized on the first frame."""

from dataclasses import dataclass

import numpy as np

from navseg_keras.lite.masks.confidence import column_confidence
from navseg_keras.lite.scan.grid import GroundGrid
from navseg_keras.lite.scan.projection import GroundProjector, Scan


@dataclass
class GroundView:
    """One frame on the ground plane: its ``scan``, its ``occupancy`` (int8 (ny, nx), or None) and
    the ``grid`` (:class:`~navseg_keras.lite.scan.grid.GroundGrid`) that lays the cells out."""

    scan: Scan
    occupancy: np.ndarray | None
    grid: GroundGrid | None


class GroundScanner:
    """The scan (:class:`~navseg_keras.lite.scan.projection.Scan`) and occupancy grid of each frame,
    for ``camera`` (a :class:`~navseg_keras.lite.scan.camera.Camera`). The tables are built for the
    first frame's size (the intrinsics scaled to it, or a one-line error when its shape differs from
    the calibration's) and rebuilt if the size changes."""

    def __init__(self, camera, grid=True):
        self.camera, self.with_grid = camera, grid
        self.projector = self.grid = None
        self._size = None

    def _tables_for(self, height, width):
        if self._size != (height, width):
            camera = self.camera.for_size(height, width)
            self.projector = GroundProjector(camera)
            self.grid = GroundGrid(camera) if self.with_grid else None
            self._size = (height, width)

    def update(self, mask_shape, boundary, probability=None, confidence=None):
        """The :class:`GroundView` of a frame whose mask has ``mask_shape`` and free-space ``boundary``;
        with ``scan.min_confidence`` set, ``probability`` (the ground probability, the mask's size)
        marks the columns whose boundary is unsure (:func:`column_confidence`), or ``confidence`` gives
        that per column directly (the frame pipeline computes it at the model's resolution)."""
        self._tables_for(*mask_shape[:2])
        if self.camera.scan.min_confidence <= 0:
            confidence = None
        elif confidence is None and probability is not None:
            confidence = column_confidence(probability, boundary)
        scan = self.projector.project(boundary, confidence)
        occupancy = self.grid.occupancy(boundary, scan) if self.grid is not None else None
        return GroundView(scan, occupancy, self.grid)

    @property
    def frame_id(self):
        return self.camera.frame_id
