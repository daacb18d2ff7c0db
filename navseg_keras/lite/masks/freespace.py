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


def frame_boundary(probability, model_boundary, frame_size):
    """The free-space boundary at the frame's size from the model-sized ``probability`` and its
    ``model_boundary``, without upsampling the map: per model column, where the probability crosses
    0.5 between the last obstacle row and the first ground row (linear, as a bilinear resize puts
    it), in frame rows, then per frame column interpolated between the two nearest model columns
    (the nearest one where either has no edge: ground to the top, or no ground at the bottom).

    Within a row or two of :func:`freespace_boundary` of the bilinearly resized mask (the tests hold
    it to that), for a few hundred values a frame instead of a frame-sized resize.
    """
    model_height, model_width = probability.shape
    height, width = frame_size
    scale = height / model_height
    edge = (model_boundary > 0) & (model_boundary < model_height)
    columns = np.arange(model_width)
    above = probability[np.maximum(model_boundary - 1, 0), columns]
    below = probability[np.minimum(model_boundary, model_height - 1), columns]
    step = np.where(edge, below - above, 1.0)
    t = np.clip((0.5 - above) / np.where(step > 1e-6, step, 1.0), 0.0, 1.0)
    rows = np.where(edge, (model_boundary - 0.5 + t) * scale - 0.5, model_boundary * scale)
    position = (np.arange(width) + 0.5) * (model_width / width) - 0.5
    left = np.clip(np.floor(position).astype(np.intp), 0, model_width - 1)
    right = np.minimum(left + 1, model_width - 1)
    weight = np.clip(position - left, 0.0, 1.0)
    nearest = np.where(weight < 0.5, left, right)
    both = edge[left] & edge[right]
    value = np.where(both, rows[left] * (1 - weight) + rows[right] * weight, rows[nearest])
    return np.clip(np.ceil(value - 1e-6), 0, height).astype(np.int32)
