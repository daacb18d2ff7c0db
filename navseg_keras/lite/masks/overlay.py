"""Masks drawn over frames: ground, errors against labels, the free-space boundary."""

from pathlib import Path

import cv2
import numpy as np

GROUND_RGB = (40, 220, 90)
MISSED_RGB = (240, 60, 40)  # ground the model missed
FALSE_RGB = (250, 200, 0)  # predicted ground that is not ground


def _as_uint8(image):
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image
    image = image.astype(np.float32)
    if image.max() <= 1.0:
        image = image * 255.0
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def _tinted(image, where, colour, alpha, out):
    """``out`` with the pixels of ``where`` blended towards ``colour``: a uint8 scale and add of the
    frame (OpenCV), copied through the mask. A float blend with boolean indexing took 30 ms a 960x540
    frame, as long as the model (bench/bag_io.py); filling a frame-sized colour layer took 8 ms; the
    colour as float scalars 2.2 ms (OpenCV adds them in float), as ints 0.06 ms."""
    tinted = cv2.add(cv2.convertScaleAbs(image, alpha=1 - alpha), tuple(round(alpha * c) for c in colour) + (0,))
    cv2.copyTo(tinted, where.view(np.uint8), out)


def overlay(image_rgb, predicted, labels=None, alpha=0.45, colour_order="rgb"):
    """Colours predicted ground green over an RGB image (uint8 or float in [0, 1]).

    With ``labels`` the errors are coloured too: missed ground red, false ground yellow.
    ``colour_order="bgr"`` takes and returns a BGR image instead.
    """
    image = np.ascontiguousarray(_as_uint8(image_rgb))
    out = image.copy()
    predicted = np.asarray(predicted).astype(bool)
    colours = [(predicted, GROUND_RGB)]
    if labels is not None:
        labels = np.asarray(labels)
        colours = [(predicted & (labels == 1), GROUND_RGB), (~predicted & (labels == 1), MISSED_RGB),
                   (predicted & (labels == 0), FALSE_RGB)]
    for where, colour in colours:
        _tinted(image, np.ascontiguousarray(where), colour[::-1] if colour_order == "bgr" else colour, alpha, out)
    return out


def save_overlay(path, image_rgb, predicted, labels=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(overlay(image_rgb, predicted, labels), cv2.COLOR_RGB2BGR))


def draw_overlay(frame_bgr, mask, boundary, fps_now=None):
    """The frame with the ground mask, the free-space boundary and the fps drawn on it (BGR)."""
    out = overlay(frame_bgr, mask, colour_order="bgr")
    points = np.stack([np.arange(len(boundary)), np.clip(boundary, 0, len(mask) - 1)], axis=1).astype(np.int32)
    cv2.polylines(out, [points], False, (0, 0, 255), 2)
    if fps_now is not None:
        cv2.putText(out, f"{fps_now:5.1f} fps", (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    return out
