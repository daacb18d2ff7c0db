"""Opens a model file as a predictor: ``.tflite`` on LiteRT or OpenVINO and OpenVINO IR ``.xml`` on OpenVINO
(no TensorFlow), ``.keras`` on Keras.

Shared by the evaluate, profile and stream commands, so each takes both formats the same way.
"""

import sys
from pathlib import Path

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.runtime import SegmentationRuntime, fastest_runtime
from navseg_keras.lite.runtime.modelfile import OPENVINO_IR_SUFFIX, RuntimeModelError

MODEL_SUFFIXES = (".tflite", OPENVINO_IR_SUFFIX, ".keras")


def load_predictor(path, threads=2, fp16=False, backend="litert", announce=True):
    """A :class:`~navseg_keras.lite.runtime.predictor.Predictor` for ``path``; raises :class:`UserError` naming
    the file when it cannot be opened. ``backend="auto"`` times the installed runtimes and, with
    ``announce``, says on stderr which it chose (a caller that reports ``predictor.kind`` itself
    passes ``announce=False``, so that an error later stays the only line on stderr)."""
    path = Path(path)
    if path.suffix not in MODEL_SUFFIXES:
        raise UserError(f"--model {path}: expected a .tflite, OpenVINO .xml or .keras file")
    if fp16 and path.suffix != ".tflite":
        raise UserError(f"--fp16 runs a .tflite file with fp16 arithmetic; {path} is not one")
    if path.suffix == OPENVINO_IR_SUFFIX:  # --backend chooses the runtime of .tflite files; an IR has one
        try:
            return SegmentationRuntime(path, num_threads=threads, backend="openvino")
        except RuntimeModelError as error:
            raise UserError(str(error)) from None
    if backend not in ("litert", "auto") and path.suffix != ".tflite":
        raise UserError(f"--backend {backend} runs .tflite files; {path} runs on Keras (export it first)")
    if path.suffix == ".tflite":
        try:
            if backend == "auto" and not fp16:
                runtime, medians = fastest_runtime(path, threads)
                if announce:
                    print(f"--backend auto: {runtime.backend} (" + ", ".join(f"{b} {ms:.2f} ms" for b, ms in
                                                                           medians.items())
                          + f" per frame on {threads} thread(s))", file=sys.stderr)
                return runtime
            return SegmentationRuntime(path, num_threads=threads, fp16=fp16,
                                       backend="litert" if backend == "auto" else backend)
        except RuntimeModelError as error:
            raise UserError(str(error)) from None
    try:
        from navseg_keras.model.keras_predictor import KerasPredictor
    except ImportError as error:
        raise UserError(f"{path}: .keras models need TensorFlow and Keras ({error.name} is not installed): "
                        "pip install 'navseg-keras[train]', or export the model to .tflite") from None
    return KerasPredictor(path, threads)
