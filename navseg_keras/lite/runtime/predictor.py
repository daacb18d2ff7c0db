"""One predictor interface for ``.tflite`` and ``.keras`` models, with the one preprocessing.

A predictor maps an RGB frame of any size to a ground mask. Every model format implements the
same three steps (``to_model_input``, ``run``, ``dequantize``); :class:`Predictor` puts the
frame checks, the resize to the model size and the resize of the output back to the frame here,
once, so evaluation, profiling, streams and the robustness benchmark all see the same pixels.
"""

import threading
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Prediction:
    """One frame's result: ``mask`` (uint8, 1 = ground) and ``ground_probability`` (float32); a stream
    adds the frame's ``confidence`` (navseg_keras.lite.masks.confidence)."""

    mask: np.ndarray
    ground_probability: np.ndarray
    confidence: float | None = None


def check_frame(frame, scale=None):
    """An RGB frame as uint8 ``(H, W, 3)``; refuses, with a one-line ValueError, what it cannot take.

    uint8 frames pass as they are. Any other numeric dtype needs ``scale``, the factor that maps
    its values onto [0, 255] (``255.0`` for floats in [0, 1], ``1 / 257`` for uint16); the scaled
    values must lie in [0, 255] and be finite. Nothing is cast silently.
    """
    if not isinstance(frame, np.ndarray):
        raise ValueError(f"expected a numpy array (H, W, 3) uint8 RGB frame, got {type(frame).__name__}; "
                         "pass np.asarray(frame, np.uint8) if it holds 0-255 values")
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.shape[0] == 0 or frame.shape[1] == 0:
        raise ValueError(f"expected an RGB frame of shape (H, W, 3) with H, W > 0, got shape {frame.shape}")
    if frame.dtype == np.uint8:
        if scale is not None:
            raise ValueError("scale is for frames of other dtypes; a uint8 frame is used as it is")
        return frame
    if frame.dtype == np.bool_ or not np.issubdtype(frame.dtype, np.number) or np.iscomplexobj(frame):
        raise ValueError(f"a {frame.dtype} frame cannot be an image; pass uint8 RGB")
    if scale is None:
        hint = "scale=255.0 for values in [0, 1]" if np.issubdtype(frame.dtype, np.floating) else \
            f"scale=255 / {np.iinfo(frame.dtype).max} for the full {frame.dtype} range"
        raise ValueError(f"got a {frame.dtype} frame; pass uint8 RGB, or give the factor to 0-255 ({hint})")
    scaled = frame.astype(np.float64) * float(scale)
    if not np.all(np.isfinite(scaled)):
        raise ValueError(f"the {frame.dtype} frame holds NaN or infinite values")
    low, high = float(scaled.min()), float(scaled.max())
    if low < -0.5 or high > 255.5:
        raise ValueError(f"the {frame.dtype} frame times scale={scale} spans [{low:.3g}, {high:.3g}], "
                         "outside [0, 255]; give the scale that maps it onto 0-255")
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)


def resize_to(frame, size, interpolation=cv2.INTER_LINEAR):
    """``frame`` resized to ``(height, width)`` (unchanged when it already has that size)."""
    height, width = size
    if frame.shape[:2] == (height, width):
        return frame
    return cv2.resize(frame, (width, height), interpolation=interpolation)


def ground_probability(logits):
    """Softmax probability of class 1 (ground) from ``(H, W, classes)`` logits."""
    logits = logits.astype(np.float32)
    if logits.shape[-1] == 2:
        return 1.0 / (1.0 + np.exp(logits[..., 0] - logits[..., 1]))
    shifted = np.exp(logits - logits.max(-1, keepdims=True))
    return shifted[..., 1] / shifted.sum(-1)


class Predictor:
    """The interface every model format implements; subclasses set ``input_size`` (height, width).

    Subclasses implement ``to_model_input(batch)`` (a ``(1, H, W, 3)`` uint8 batch, or float32
    in [0, 1], to the model's input tensor), ``run(model_input)`` (the raw output tensor) and
    ``dequantize(raw)`` (float32 logits). ``kind`` names the format in reports.
    """

    input_size = (0, 0)
    kind = "model"

    def preprocess(self, frame_rgb, scale=None):
        """An RGB frame of any size to a ``(1, H, W, 3)`` uint8 batch at the model size."""
        return self._batch(check_frame(frame_rgb, scale))

    def _batch(self, frame):
        return np.ascontiguousarray(resize_to(frame, self.input_size))[None]

    def logits(self, batch):
        """Float32 logits ``(1, H, W, classes)`` for a batch of :meth:`preprocess`.

        Safe to call from several threads: calls on one predictor run one at a time (an
        interpreter holds one set of tensors); give each thread its own predictor to run in parallel.
        """
        model_input = self.to_model_input(batch)
        with self.__dict__.setdefault("_run_lock", threading.Lock()):  # setdefault is atomic: one lock
            return self.dequantize(self.run(model_input))

    def ground_probability(self, batch, out=None):
        """The float32 ground probability ``(H, W)`` of a batch of :meth:`preprocess`, at the model's
        size, into ``out`` when given (a stream's ring)."""
        probability = ground_probability(self.logits(batch)[0])
        if out is None:
            return probability
        out[...] = probability
        return out

    def predict(self, frame_rgb, output_size="frame", scale=None):
        """Ground mask and probability for one RGB frame.

        Args:
            frame_rgb: RGB frame, any size; uint8, or another dtype with ``scale`` (see
                :func:`check_frame`).
            output_size: ``"frame"`` (the frame's size), ``"model"`` (the model's input size) or
                ``(height, width)``, e.g. a label's size; the probability is resized, then thresholded.
            scale: the factor that maps a non-uint8 frame onto [0, 255].
        """
        frame = check_frame(frame_rgb, scale)  # checked once, here
        if isinstance(output_size, str) and output_size not in ("frame", "model"):
            raise ValueError(f"output_size must be 'frame', 'model' or (height, width), got {output_size!r}")
        if output_size == "frame":
            output_size = frame.shape[:2]
        elif output_size == "model":
            output_size = self.input_size
        try:
            height, width = output_size
            valid = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in (height, width))
        except (TypeError, ValueError):
            valid = False
        if not valid:
            raise ValueError(f"output_size must be 'frame', 'model' or (height, width) of positive ints, "
                             f"got {output_size!r}")
        probability = ground_probability(self.logits(self._batch(frame))[0])
        probability = resize_to(probability, (int(height), int(width)))
        return Prediction((probability > 0.5).astype(np.uint8), probability)
