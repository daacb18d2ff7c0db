"""Run an exported ``.tflite`` model with LiteRT or OpenVINO, numpy and OpenCV only (no TensorFlow).

This is the embedded path: it starts in a fraction of a second and needs only the
``ai-edge-litert`` wheel (OpenVINO, which reads the same ``.tflite`` files, is the optional
``[openvino]`` extra; it also runs the OpenVINO IR ``.xml`` files that ``export --format
openvino`` quantizes with NNCF). Importing this module never imports TensorFlow or Keras.
The file checks live in :mod:`~navseg_keras.lite.runtime.modelfile`, the ways of running a file in
:mod:`~navseg_keras.lite.runtime.backends`; this module maps frames onto a model's input and back.

Example:
    >>> runtime = SegmentationRuntime("navseg_int8.tflite", num_threads=2)
    >>> result = runtime.predict(frame_rgb)          # any size, uint8 RGB
    >>> result.mask.shape == frame_rgb.shape[:2]     # 1 = ground, at the frame's size
    True
"""

import threading
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.runtime.backends import (
    BACKENDS,
    available_cores,
    capped_threads,
    installed_backends,
    litert_version,
    open_backend,
)
from navseg_keras.lite.runtime.modelfile import OPENVINO_IR_SUFFIX, RuntimeModelError
from navseg_keras.lite.runtime.predictor import Predictor

# Names callers reach through this module, the runtime's front door.
__all__ = ["BACKENDS", "RuntimeModelError", "SegmentationRuntime", "available_cores", "fastest_runtime",
           "installed_backends", "litert_version"]


class SegmentationRuntime(Predictor):
    """A ``.tflite`` segmentation model with its pre- and post-processing.

    Args:
        model_path: the ``.tflite`` file; input ``(1, H, W, 3)`` float32 in [0, 1], uint8 or
            int8 (quantized); output ``(1, H, W, classes)`` logits, float or quantized. Or an
            OpenVINO IR ``.xml`` (float32 input and output), which runs on OpenVINO.
        num_threads: CPU threads for the runtime, capped at the cores this process may use
            (``self.num_threads`` holds the count used); ``predict`` from several threads is safe,
            the calls run one at a time.
        backend: ``litert`` (LiteRT with XNNPACK) or ``openvino`` (OpenVINO's CPU plugin, which
            reads the same file; ``pip install 'navseg-keras[openvino]'``). Both take the same
            input tensor and give the same output tensor, so pre- and post-processing are shared.
            None: ``litert`` for a ``.tflite`` file, ``openvino`` for an ``.xml``.
        fp16: compute the float operators in fp16 (XNNPACK's FORCE_FP16, through LiteRT's
            CompiledModel): faster on CPUs with fp16 arithmetic (AVX512-FP16, ARMv8.2-A and
            later). Use an fp16 export (``--quant fp16``): its unpooling sharpness fits fp16's
            range, where the fp32 export's 2**64 overflows.

    Raises:
        RuntimeModelError: for a missing, corrupt or wrongly shaped model, naming the file,
            ``fp16=True`` on a LiteRT without CompiledModel, or an unknown or missing backend.
    """

    def __init__(self, model_path, num_threads=2, fp16=False, backend=None):
        self.num_threads = capped_threads(num_threads)
        self.fp16 = bool(fp16)
        self.engine = open_backend(model_path, self.num_threads, backend=backend, fp16=self.fp16)
        self.backend = self.engine.name
        self.path = self.engine.path
        self._check_shapes(self.engine.inputs, self.engine.outputs)
        self.input, self.output = self.engine.inputs[0], self.engine.outputs[0]
        if Path(self.path).suffix == OPENVINO_IR_SUFFIX:
            self.kind = "OpenVINO IR"
        else:
            self.kind = "fp16 run" if self.fp16 else str(self.input_dtype)
            if self.backend != "litert":
                self.kind += f" on {self.backend}"
        self._passthrough = self._uint8_passthrough()
        self._sigmoid_table = self._two_class_int8_table()

    def _two_class_int8_table(self):
        """sigmoid(scale * d) for each difference d of two int8 logits, or None for other outputs."""
        if np.dtype(self.output["dtype"]) != np.int8 or int(self.output["shape"][-1]) != 2:
            return None
        scale, _ = self.output["quantization"]
        return (1.0 / (1.0 + np.exp(-scale * np.arange(-255, 256, dtype=np.float64)))).astype(np.float32)

    @property
    def interpreter(self):
        """The LiteRT interpreter that describes (and on plain LiteRT runs) a ``.tflite`` file; None for an IR."""
        return self.engine.interpreter

    def _check_shapes(self, inputs, outputs):
        """Sets ``input_size`` and ``num_classes``; refuses a model that is not ``(1, H, W, 3)`` to logits."""
        if len(inputs) != 1 or len(outputs) != 1:
            raise RuntimeModelError(f"{self.path}: expected one input and one output, found "
                                    f"{len(inputs)} and {len(outputs)}")
        shape = tuple(inputs[0]["shape"])
        if len(shape) != 4 or shape[0] != 1 or shape[3] != 3:
            raise RuntimeModelError(f"{self.path}: input shape {shape} is not (1, H, W, 3)")
        out_shape = tuple(outputs[0]["shape"])
        if len(out_shape) != 4 or out_shape[1:3] != shape[1:3] or out_shape[3] < 2:
            raise RuntimeModelError(f"{self.path}: output shape {out_shape} is not (1, {shape[1]}, {shape[2]}, classes)")
        self.input_size = (int(shape[1]), int(shape[2]))
        self.num_classes = int(out_shape[3])

    def run(self, model_input):
        """Runs the model on a batch already in its input dtype; returns the raw output tensor."""
        return self.engine.run(model_input)

    @property
    def input_dtype(self):
        return np.dtype(self.input["dtype"])

    def _uint8_passthrough(self):
        """How a uint8 frame maps onto the input with no arithmetic: "same", "xor" or None.

        An input quantized with scale 1/255 takes the frame's bytes as they are (uint8, zero
        point 0) or with the top bit flipped (int8, zero point -128: ``(v ^ 0x80) as int8 ==
        v - 128``). The export calibrates the input to exactly [0, 1] for this.
        """
        dtype = self.input_dtype
        if dtype == np.float32:
            return None
        scale, zero_point = self.input["quantization"]
        if abs(scale * 255.0 - 1.0) > 1e-6:
            return None
        if dtype == np.uint8 and zero_point == 0:
            return "same"
        if dtype == np.int8 and zero_point == -128:
            return "xor"
        return None

    def to_model_input(self, images):
        """A ``(1, H, W, 3)`` batch, uint8 [0, 255] or float [0, 1], to the model's input type."""
        images = np.asarray(images)
        if images.dtype == np.uint8:
            passthrough = self._passthrough
            if passthrough == "same":
                return images
            if passthrough == "xor":
                return (images ^ np.uint8(0x80)).view(np.int8)
            images = images.astype(np.float32) / 255.0
        dtype = self.input_dtype
        if dtype == np.float32:
            return images.astype(np.float32)
        scale, zero_point = self.input["quantization"]
        info = np.iinfo(dtype)
        return np.clip(np.round(images / scale + zero_point), info.min, info.max).astype(dtype)

    def ground_probability(self, batch, out=None):
        """As :meth:`Predictor.ground_probability`; for a two-class int8 output, looked up from the
        difference of the two quantized logits (511 values), with no float logits made: what a stream
        runs every frame."""
        table = self.__dict__.get("_sigmoid_table")
        if table is None:
            return super().ground_probability(batch, out)
        model_input = self.to_model_input(batch)
        with self.__dict__.setdefault("_run_lock", threading.Lock()):
            raw = self.run(model_input)[0]
        difference = raw[..., 1].astype(np.int16)
        difference -= raw[..., 0]
        difference += 255
        return np.take(table, difference, out=out)

    def dequantize(self, raw):
        """The output tensor as float32 logits."""
        if np.dtype(self.output["dtype"]) == np.float32:
            return raw
        scale, zero_point = self.output["quantization"]
        return (raw.astype(np.float32) - zero_point) * scale


def fastest_runtime(model_path, num_threads=2, trials=15):
    """The installed backend that runs ``model_path`` fastest here: each one's median of ``trials``
    interleaved runs on one frame (an OpenVINO IR has one). Returns ``(runtime, {backend: median ms})``."""
    backends = ("openvino",) if Path(model_path).suffix == OPENVINO_IR_SUFFIX else installed_backends()
    runtimes = {backend: SegmentationRuntime(model_path, num_threads, backend=backend) for backend in backends}
    inputs = {backend: runtime.to_model_input(np.zeros((1, *runtime.input_size, 3), np.uint8))
              for backend, runtime in runtimes.items()}
    times = {backend: [] for backend in runtimes}
    for trial in range(trials + 2):
        for backend, runtime in runtimes.items():
            start = time.perf_counter()
            runtime.run(inputs[backend])
            if trial >= 2:  # the first runs warm caches and allocate
                times[backend].append((time.perf_counter() - start) * 1000.0)
    medians = {backend: float(np.median(values)) for backend, values in times.items()}
    return runtimes[min(medians, key=medians.get)], medians
