"""A ``.keras`` model behind the predictor interface of :mod:`navseg_keras.lite.runtime.predictor`."""

import numpy as np

from navseg_keras.lite.runtime.backends import capped_threads
from navseg_keras.lite.runtime.predictor import Predictor
from navseg_keras.model.io import load_keras_model
from navseg_keras.tfkeras import set_tf_threads, tf


class KerasPredictor(Predictor):
    """Runs a Keras model (from a ``.keras`` path or a model object) on frames, as the runtime does.

    The same preprocessing as :class:`~navseg_keras.lite.runtime.SegmentationRuntime`: the
    uint8 frame resized with OpenCV, then scaled to [0, 1] as training's pipeline scales it.
    """

    kind = "keras"

    def __init__(self, model_or_path, threads=2):
        # TensorFlow takes its thread count once per process: later requests cannot change it, so
        # ``threads`` records what it really runs with (0 while TF picks, one per core).
        threads = capped_threads(threads)
        self.threads = threads if set_tf_threads(threads) else tf.config.threading.get_intra_op_parallelism_threads()
        model = model_or_path if hasattr(model_or_path, "input_shape") else load_keras_model(model_or_path)
        self.model = model
        self.input_size = tuple(model.input_shape[1:3])
        self._fn = tf.function(lambda x: model(x, training=False))

    def to_model_input(self, batch):
        batch = np.asarray(batch)
        if batch.dtype == np.uint8:
            return batch.astype(np.float32) / 255.0
        return batch.astype(np.float32)

    def run(self, model_input):
        return self._fn(model_input).numpy()

    def dequantize(self, raw):
        return raw
