"""The paper's Table 2 for any predictor on a dataset split, TensorFlow-free.

Each image is read as the camera would give it (uint8 RGB, OpenCV), run through the predictor's
one preprocessing, and scored at its label's own resolution (the ground probability resized to
the label, then thresholded), as MMSegmentation and the CamVid literature score. With
``resolution="input"`` the labels are instead resized (nearest) to the model's input size.
"""

from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.datasets import read_labels, read_rgb
from navseg_keras.lite.predictor import resize_to
from navseg_keras.lite.progress import progress
from navseg_keras.lite.scores import confusion_matrix, ground_iou, summarize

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
            from navseg_keras.lite.overlay import save_overlay

            shown = resize_to(image, labels.shape)
            save_overlay(Path(overlays_dir) / f"{index:05d}.png", shown, predicted, labels)
    report = summarize(cm, per_image)
    report["resolution"] = RESOLUTIONS[resolution]
    return report
