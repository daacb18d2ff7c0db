"""Masks drawn over frames: ground, errors against labels, the free-space boundary."""

from pathlib import Path

import cv2
import numpy as np

GROUND_RGB = np.array([40, 220, 90], np.float32)
MISSED_RGB = np.array([240, 60, 40], np.float32)  # ground the model missed
FALSE_RGB = np.array([250, 200, 0], np.float32)  # predicted ground that is not ground


def overlay(image_rgb, predicted, labels=None, alpha=0.45):
    """Colours predicted ground green over an RGB image (uint8 or float in [0, 1]).

    With ``labels`` the errors are coloured too: missed ground red, false ground yellow.
    """
    image = np.asarray(image_rgb, np.float32)
    if image.max() <= 1.0:
        image = image * 255.0
    out = image.copy()
    predicted = np.asarray(predicted).astype(bool)
    colours = [(predicted, GROUND_RGB)]
    if labels is not None:
        labels = np.asarray(labels)
        colours = [(predicted & (labels == 1), GROUND_RGB), (~predicted & (labels == 1), MISSED_RGB),
                   (predicted & (labels == 0), FALSE_RGB)]
    for where, colour in colours:
        out[where] = out[where] * (1 - alpha) + colour * alpha
    return np.clip(out, 0, 255).astype(np.uint8)


def save_overlay(path, image_rgb, predicted, labels=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(overlay(image_rgb, predicted, labels), cv2.COLOR_RGB2BGR))


def draw_overlay(frame_bgr, mask, boundary, fps_now=None):
    """The frame with the ground mask, the free-space boundary and the fps drawn on it (BGR)."""
    rgb = overlay(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB), mask)
    out = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    points = np.stack([np.arange(len(boundary)), np.clip(boundary, 0, len(mask) - 1)], axis=1).astype(np.int32)
    cv2.polylines(out, [points], False, (0, 0, 255), 2)
    if fps_now is not None:
        cv2.putText(out, f"{fps_now:5.1f} fps", (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    return out
