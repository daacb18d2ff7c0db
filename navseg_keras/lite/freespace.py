"""The free-space boundary a planner reads from a ground mask, and mask flicker between frames."""

import numpy as np


def freespace_boundary(mask):
    """Per column, the row where ground connected to the bottom edge ends.

    Returns an int array of length W: the smallest row index ``r`` such that rows ``r .. H-1``
    of that column are all ground; ``H`` where the bottom pixel is not ground (no free space).
    """
    mask = np.asarray(mask).astype(bool)
    height = mask.shape[0]
    from_bottom = mask[::-1]
    run = np.where(from_bottom.all(axis=0), height, np.argmin(from_bottom, axis=0))
    return (height - run).astype(np.int32)


def flicker(previous_mask, mask):
    """Fraction of pixels whose class differs between two consecutive masks."""
    return float(np.mean(np.asarray(previous_mask) != np.asarray(mask)))
