"""One frame's result and the post-processing that makes it, at the model's resolution: what the
frame pipeline (navseg_keras.lite.video.engine) hands each sink."""

import threading
from dataclasses import dataclass, field

import numpy as np

from navseg_keras.lite.masks.confidence import column_confidence, soften
from navseg_keras.lite.masks.freespace import flicker, frame_boundary, freespace_boundary
from navseg_keras.lite.runtime.predictor import Prediction, resize_to


class FrameResult:
    """One frame through the model: what every sink reads.

    ``probability`` and ``model_rgb`` are at the model's input size; ``boundary`` is per column of
    the frame (int32, the frame's rows); :meth:`mask` and :meth:`probability_at` make the
    frame-sized (or any-sized) versions on first use, once, in whichever thread asks first.
    """

    def __init__(self, index, frame, model_rgb, probability, boundary, confidence, ground, fps_now, delivered):
        self.index, self.frame, self.model_rgb = index, frame, model_rgb
        self.probability, self.boundary, self.confidence = probability, boundary, confidence
        self.ground, self.fps_now, self.delivered = ground, fps_now, delivered
        self.model_mask = probability > 0.5  # bool, the model's size: cheap, and what most sinks need
        self._sized, self._lock = {}, threading.Lock()

    @property
    def frame_bgr(self):
        return self.frame.image

    @property
    def frame_size(self):
        return self.frame.image.shape[:2]

    @property
    def timestamp(self):
        return self.frame.timestamp

    @property
    def ground_fraction(self):
        return float(self.model_mask.mean())

    def probability_at(self, size=None):
        """The ground probability resized to ``size`` (height, width; the frame's by default)."""
        size = tuple(size or self.frame_size)
        with self._lock:
            if ("p", size) not in self._sized:
                self._sized["p", size] = resize_to(self.probability, size)
            return self._sized["p", size]

    def mask(self, size=None):
        """The uint8 ground mask (1 = ground) at ``size`` (the frame's by default)."""
        size = tuple(size or self.frame_size)
        probability = self.probability_at(size)
        with self._lock:
            if ("m", size) not in self._sized:
                self._sized["m", size] = (probability > 0.5).view(np.uint8)
            return self._sized["m", size]

    def prediction(self):
        """A :class:`~navseg_keras.lite.runtime.predictor.Prediction` at the frame's size (made on first use)."""
        return LazyPrediction(self)


class LazyPrediction(Prediction):
    """A Prediction whose frame-sized mask and probability are made when read, in the reader's thread."""

    def __init__(self, result):  # noqa: D107 - the dataclass fields become properties
        self._result, self.confidence = result, result.confidence

    mask = property(lambda self: self._result.mask())
    ground_probability = property(lambda self: self._result.probability_at())


def column_map(model_width, frame_width):
    """For each frame column, the model column whose centre it falls in."""
    return np.minimum(model_width - 1, ((np.arange(frame_width) + 0.5) * model_width / frame_width).astype(np.intp))


@dataclass
class PostProcess:
    """What the model thread computes from each probability map, and how."""

    smooth: float | None = None
    temperature: float = 1.0
    scanner: object = None  # navseg_keras.lite.scan.GroundScanner
    _smoothed: np.ndarray | None = field(default=None, repr=False)
    _previous: np.ndarray | None = field(default=None, repr=False)
    _columns: dict = field(default_factory=dict, repr=False)

    def __call__(self, probability, frame_size, stats):
        if self.smooth:
            if self._smoothed is not None:
                probability *= 1 - self.smooth
                probability += self.smooth * self._smoothed  # the ring keeps the previous one alive
            self._smoothed = probability
        model_mask = probability > 0.5
        model_boundary = freespace_boundary(model_mask)
        sure = self.temperature == 1.0
        confidence = float(column_confidence(probability if sure else soften(probability, self.temperature),
                                             model_boundary).mean())
        height, width = frame_size
        boundary = frame_boundary(probability, model_boundary, frame_size)
        ground = None
        if self.scanner is not None:
            unsure = None
            if self.scanner.camera.scan.min_confidence > 0:
                unsure = column_confidence(probability, model_boundary)[self._columns_for(probability.shape[1], width)]
            ground = self.scanner.update((height, width), boundary, confidence=unsure)
        if self._previous is not None and self._previous.shape == model_mask.shape:
            stats.flicker.add(flicker(self._previous, model_mask))
        self._previous = model_mask
        return boundary, confidence, ground

    def _columns_for(self, model_width, width):
        if (model_width, width) not in self._columns:
            self._columns[model_width, width] = column_map(model_width, width)
        return self._columns[model_width, width]
