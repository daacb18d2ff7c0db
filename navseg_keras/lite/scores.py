"""The paper's Table 2 scores (recall, precision, accuracy) and IoU, from confusion matrices (numpy).

Ground is the positive class; void pixels are excluded. The streaming Keras metric used during
training (``navseg_keras.training.metrics``) computes the same formulas, so logs and reports agree.
"""

import numpy as np

from navseg_keras.lite.labels import VOID

SCORES = ("recall", "precision", "accuracy", "ground_iou", "mean_iou", "f1")


def confusion_matrix(labels, predictions, num_classes=2, ignore_label=VOID):
    """``cm[true, predicted]`` pixel counts, void pixels excluded."""
    labels = np.asarray(labels).ravel().astype(np.int64)
    predictions = np.asarray(predictions).ravel().astype(np.int64)
    if labels.shape != predictions.shape:
        raise ValueError(f"labels and predictions differ in size: {labels.size} and {predictions.size} pixels")
    keep = labels != ignore_label
    return np.bincount(labels[keep] * num_classes + predictions[keep],
                       minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def _safe_div(a, b):
    return a / b if b else 0.0


def scores(cm, positive=1):
    """Recall, precision, accuracy, ground IoU, mean IoU and F1 from a confusion matrix."""
    cm = np.asarray(cm, np.float64)
    tp = cm[positive, positive]
    fn = cm[positive].sum() - tp
    fp = cm[:, positive].sum() - tp
    ious = [_safe_div(cm[c, c], cm[c].sum() + cm[:, c].sum() - cm[c, c]) for c in range(len(cm))]
    recall, precision = _safe_div(tp, tp + fn), _safe_div(tp, tp + fp)
    return {
        "recall": recall,
        "precision": precision,
        "accuracy": _safe_div(np.trace(cm), cm.sum()),
        "ground_iou": ious[positive],
        "mean_iou": float(np.mean(ious)),
        "f1": _safe_div(2 * precision * recall, precision + recall),
    }


def ground_iou(cm):
    """Ground IoU of one confusion matrix; 1.0 where neither labels nor prediction hold ground."""
    union = cm[1].sum() + cm[:, 1].sum() - cm[1, 1]
    return float(cm[1, 1] / union) if union else 1.0


def summarize(cm, per_image):
    """The report's scores: totals over all pixels, and the per-image ground IoU distribution."""
    per_image = np.asarray(per_image, np.float64)
    return {
        "scores": {k: round(float(v), 6) for k, v in scores(cm).items()},
        "confusion_matrix": np.asarray(cm).tolist(),
        "images": int(per_image.size),
        "per_image_ground_iou": {
            "mean": round(float(per_image.mean()), 6), "min": round(float(per_image.min()), 6),
            "p10": round(float(np.percentile(per_image, 10)), 6),
            "median": round(float(np.median(per_image)), 6),
            "p90": round(float(np.percentile(per_image, 90)), 6),
        },
    }
