"""The paper's Table 2 scores (recall, precision, accuracy) and IoU: from confusion matrices (numpy),
and for any predictor on a dataset split.

Ground is the positive class; void pixels are excluded. The streaming Keras metric used during
training (``navseg_keras.training.metrics``) computes the same formulas, so logs and reports agree.
:func:`evaluate_predictor` reads each image as the camera would give it (uint8 RGB, OpenCV), runs it
through the predictor's one preprocessing, and scores it at its label's own resolution (the ground
probability resized to the label, then thresholded), as MMSegmentation and the CamVid literature
score; with ``resolution="input"`` the labels are instead resized (nearest) to the model's input size.
"""

from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.datasets import read_labels, read_rgb
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.core.progress import progress
from navseg_keras.lite.runtime.predictor import resize_to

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


RESOLUTIONS = {"label": "each label's own resolution", "input": "the model's input size"}


def evaluate_predictor(predictor, split, resolution="label", overlays_dir=None):
    """Table 2 scores of ``predictor`` on a validated split; returns the report dict."""
    if resolution not in RESOLUTIONS:
        raise ValueError(f"resolution must be one of {', '.join(RESOLUTIONS)}, got {resolution!r}")
    cm, per_image = np.zeros((2, 2), np.int64), []
    for index, (image_path, mask_path) in enumerate(progress(split.pairs, f"scoring {split.where}")):
        image, labels = read_rgb(image_path), read_labels(mask_path, split)
        if resolution == "input":
            labels = resize_to(labels, predictor.input_size, cv2.INTER_NEAREST)
        predicted = predictor.predict(image, output_size=labels.shape).mask
        image_cm = confusion_matrix(labels, predicted)
        cm += image_cm
        per_image.append(ground_iou(image_cm))
        if overlays_dir is not None:
            from navseg_keras.lite.masks.overlay import save_overlay

            shown = resize_to(image, labels.shape)
            save_overlay(Path(overlays_dir) / f"{index:05d}.png", shown, predicted, labels)
    report = summarize(cm, per_image)
    report["resolution"] = RESOLUTIONS[resolution]
    return report
