"""How far to trust a mask: per-frame confidences from the model's own probabilities, and their calibration.

The ground probability ``p`` is first softened by a temperature ``T`` (``p_T = sigmoid(logit(p) /
T)``), fitted on labelled val frames (:func:`fit_temperature`, the pixels' negative log-likelihood)
so that a pixel's ``max(p_T, 1 - p_T)`` is the chance it is right (the expected calibration error,
:func:`calibration_error`, says how far it is). Two frame scores: :func:`frame_confidence`, the mean
of that over the pixels (the share of pixels the model expects to have right), and
:func:`boundary_confidence`, how sharp the free-space boundary is, which ranked the failed frames of
unseen domains better and is what ``navseg stream`` reports (docs/reports/confidence.md).
"""

import numpy as np

EPS = 1e-6
ECE_BINS = 15


def logit(probability):
    p = np.clip(np.asarray(probability, np.float64), EPS, 1 - EPS)
    return np.log(p) - np.log1p(-p)


def soften(probability, temperature=1.0):
    """The ground probability at ``temperature`` (1 leaves it as it is; above 1 softens it)."""
    if temperature == 1.0:
        return np.asarray(probability, np.float32)
    if not temperature > 0:
        raise ValueError(f"temperature must be above 0, got {temperature}")
    return (1.0 / (1.0 + np.exp(-logit(probability) / temperature))).astype(np.float32)


def frame_confidence(probability, temperature=1.0):
    """One frame's confidence in [0.5, 1]: the mean of ``max(p_T, 1 - p_T)`` over its pixels."""
    p = np.asarray(probability)
    if temperature != 1.0:
        p = soften(p, temperature)
    return float(np.mean(np.maximum(p, 1 - p)))


CONFIDENCE_BAND = 4  # rows above and below the boundary whose probabilities say how sharp it is


def column_confidence(probability, boundary, band=CONFIDENCE_BAND):
    """Per column, how sure the model is of where its ground ends: the mean of ``|2p - 1|`` over the
    ``band`` rows above and below the boundary (1 for a sharp edge between sure ground and sure
    obstacle, near 0 where the probability hovers at one half). A column whose ground reaches the
    top or whose bottom pixel is not ground takes the rows at that edge."""
    probability = np.asarray(probability, np.float32)
    height, width = probability.shape
    offsets = np.arange(-band, band)
    rows = np.clip(np.asarray(boundary)[None, :] + offsets[:, None], 0, height - 1)
    return np.abs(2 * probability[rows, np.arange(width)[None, :]] - 1).mean(axis=0)


def boundary_confidence(probability, temperature=1.0):
    """One frame's confidence in [0, 1]: how sharp its free-space boundary is, the mean over columns of
    :func:`column_confidence` (the probability at ``temperature``; the boundary of its 0.5 threshold).
    navseg stream's per-frame ``confidence``: it ranked failed frames of unseen domains best of the
    candidates docs/reports/confidence.md compares."""
    from navseg_keras.lite.masks.freespace import freespace_boundary

    p = soften(probability, temperature)
    return float(column_confidence(p, freespace_boundary(p > 0.5)).mean())


def pixel_sample(probabilities, labels, per_frame=4000, seed=0):
    """Up to ``per_frame`` (probability, label) pixels of each frame, void (255) left out, pooled."""
    rng = np.random.default_rng(seed)
    ps, ys = [], []
    for probability, label in zip(probabilities, labels, strict=True):
        p, y = np.asarray(probability).reshape(-1), np.asarray(label).reshape(-1)
        keep = np.flatnonzero(y != 255)
        if keep.size > per_frame:
            keep = rng.choice(keep, per_frame, replace=False)
        ps.append(p[keep])
        ys.append(y[keep])
    return np.concatenate(ps), np.concatenate(ys).astype(np.float64)


def fit_temperature(probability, labels, low=0.05, high=20.0):
    """The temperature that minimizes the pixels' negative log-likelihood (a golden-section search on
    log T): ``probability`` and ``labels`` (0 / 1) are matching 1-D samples (:func:`pixel_sample`)."""
    z, y = logit(probability), np.asarray(labels, np.float64)

    def nll(log_t):
        scaled = z / np.exp(log_t)
        return float(np.mean(np.logaddexp(0, scaled) - y * scaled))

    a, b = np.log(low), np.log(high)
    ratio = (np.sqrt(5) - 1) / 2
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    for _ in range(60):
        if nll(c) < nll(d):
            b, d = d, c
            c = b - ratio * (b - a)
        else:
            a, c = c, d
            d = a + ratio * (b - a)
    return float(np.exp((a + b) / 2))


def reliability(probability, labels, temperature=1.0, bins=ECE_BINS):
    """Per confidence bin (``max(p_T, 1 - p_T)`` in [0.5, 1]): ``(mean confidence, accuracy, share of
    pixels)``, and the expected calibration error (the share-weighted gap)."""
    p = soften(probability, temperature).astype(np.float64)
    y = np.asarray(labels)
    confidence = np.maximum(p, 1 - p)
    correct = (p > 0.5) == (y == 1)
    edges = np.linspace(0.5, 1.0, bins + 1)
    which = np.clip(np.digitize(confidence, edges) - 1, 0, bins - 1)
    rows, ece = [], 0.0
    for b in range(bins):
        inside = which == b
        if not inside.any():
            continue
        share = float(inside.mean())
        mean_confidence, accuracy = float(confidence[inside].mean()), float(correct[inside].mean())
        rows.append((mean_confidence, accuracy, share))
        ece += share * abs(mean_confidence - accuracy)
    return rows, float(ece)


def calibration_error(probability, labels, temperature=1.0):
    """The expected calibration error of the pixels' confidence (:func:`reliability`)."""
    return reliability(probability, labels, temperature)[1]


def auroc(scores, positives):
    """The area under the ROC curve of ``scores`` for picking out ``positives`` (bool), from ranks
    (ties averaged); None when either class is empty."""
    scores, positives = np.asarray(scores, np.float64), np.asarray(positives, bool)
    n_pos, n_neg = int(positives.sum()), int((~positives).sum())
    if not n_pos or not n_neg:
        return None
    ranks = _ranks(scores)
    return float((ranks[positives].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def spearman(a, b):
    """Spearman's rank correlation of two equal-length samples."""
    ra, rb = _ranks(np.asarray(a, np.float64)), _ranks(np.asarray(b, np.float64))
    ra, rb = ra - ra.mean(), rb - rb.mean()
    denominator = np.sqrt((ra * ra).sum() * (rb * rb).sum())
    return float((ra * rb).sum() / denominator) if denominator else 0.0


def _ranks(values):
    """1-based ranks, ties given the mean of the ranks they span."""
    unique, inverse, counts = np.unique(np.asarray(values, np.float64), return_inverse=True, return_counts=True)
    last = np.cumsum(counts)
    return ((last - counts + 1 + last) / 2.0)[inverse.reshape(-1)]
