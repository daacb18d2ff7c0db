"""The free-space boundary a planner reads from a ground mask, and mask flicker between frames."""

import numpy as np


def check_mask(mask, name="mask"):
    """A 2-D mask of 0 / 1 (uint8 or bool) as a bool array; refuses a probability map or a frame."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"{name} must be 2-D (H, W) of 0 and 1, got shape {mask.shape}; pass Prediction.mask")
    if mask.dtype.kind == "f":
        raise ValueError(f"{name} is {mask.dtype}: a probability map, not a mask; pass Prediction.mask (or "
                         "probability > 0.5)")
    if mask.dtype != bool and mask.size and (mask.min() < 0 or mask.max() > 1):
        raise ValueError(f"{name} holds values {int(mask.min())}..{int(mask.max())}; a mask is 0 (not ground) or 1 (ground)")
    return mask.astype(bool)


def freespace_boundary(mask):
    """Per column, the row where ground connected to the bottom edge ends.

    Returns an int array of length W: the smallest row index ``r`` such that rows ``r .. H-1``
    of that column are all ground; ``H`` where the bottom pixel is not ground (no free space).
    """
    mask = check_mask(mask)
    height = mask.shape[0]
    from_bottom = mask[::-1]
    run = np.where(from_bottom.all(axis=0), height, np.argmin(from_bottom, axis=0))
    return (height - run).astype(np.int32)


def boundary_vertices(boundary):
    """The columns where the boundary's row changes (and the two ends): the vertices of the polyline
    that passes through every column's point, a few dozen instead of one per column."""
    boundary = np.asarray(boundary)
    change = np.flatnonzero(np.diff(boundary))
    return np.unique(np.concatenate([[0], change, change + 1, [len(boundary) - 1]]))


def flicker(previous_mask, mask):
    """Fraction of pixels whose class differs between two consecutive masks."""
    previous_mask, mask = check_mask(previous_mask, "previous_mask"), check_mask(mask)
    if previous_mask.shape != mask.shape:
        raise ValueError(f"the masks differ in shape: {previous_mask.shape} and {mask.shape}")
    return float(np.mean(previous_mask != mask))
