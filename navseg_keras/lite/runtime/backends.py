"""The ways a model file runs, one backend object each: LiteRT with XNNPACK, LiteRT's fp16 path and
OpenVINO's CPU plugin (no TensorFlow).

Every backend describes its one input and one output as LiteRT does (``shape``, ``dtype``,
``quantization``) and runs a batch already in the input's dtype, so the pre- and post-processing in
:class:`~navseg_keras.lite.runtime.SegmentationRuntime` is shared by all of them.
"""

import os
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.quiet import stderr_silenced
from navseg_keras.lite.runtime import amx
from navseg_keras.lite.runtime.modelfile import (
    OPENVINO_IR_SUFFIX,
    RuntimeModelError,
    check_openvino_ir,
    check_tflite_file,
)

# The runtimes that run a .tflite file; the first is the default.
BACKENDS = ("litert", "openvino")
# XNNPACK delegate flags (tflite/delegates/xnnpack/xnnpack_delegate.h): signed and unsigned
# int8 operators, and float operators computed in fp16.
XNNPACK_FLAGS_FP16 = 0x1 | 0x2 | 0x4


def available_cores():
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def capped_threads(num_threads):
    """A thread count for a runtime: a whole number of at least 1, capped at :func:`available_cores`
    (more threads than cores only contend; a huge count would exhaust the interpreter's memory)."""
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)):
        raise ValueError(f"num_threads must be a whole number of at least 1, got {num_threads!r}")
    if num_threads < 1:
        raise ValueError(f"num_threads must be at least 1, got {num_threads}")
    return int(min(num_threads, available_cores()))


def open_backend(path, num_threads, backend=None, fp16=False):
    """The backend object that runs ``path``: ``backend`` None is LiteRT for a ``.tflite`` file and
    OpenVINO for an IR ``.xml``; ``fp16`` picks LiteRT's fp16 path. Refuses a combination that cannot
    run, and a missing or corrupt file, with :class:`RuntimeModelError`."""
    is_ir = Path(path).suffix == OPENVINO_IR_SUFFIX
    if backend is None:
        backend = "openvino" if is_ir else BACKENDS[0]
    if backend not in BACKENDS:
        raise RuntimeModelError(f"unknown backend {backend!r}; use one of {', '.join(BACKENDS)}")
    if fp16 and backend != "litert":
        raise RuntimeModelError(f"fp16 arithmetic is a LiteRT option; backend {backend} runs the file as it is")
    if is_ir and backend != "openvino":
        raise RuntimeModelError(f"{path} is an OpenVINO IR: it runs on backend openvino, not {backend}")
    if backend == "openvino":
        return OpenVINOBackend(path, num_threads)
    return LiteRTFP16Backend(path, num_threads) if fp16 else LiteRTBackend(path, num_threads)


class LiteRTBackend:
    """LiteRT's Interpreter with the XNNPACK delegate: the default path."""

    name = "litert"

    def __init__(self, path, num_threads):
        self.path = check_tflite_file(path)
        self.interpreter = _opened(self.path, lambda: litert_interpreter(self.path, num_threads), allocate=True)
        self.inputs, self.outputs = self.interpreter.get_input_details(), self.interpreter.get_output_details()

    def run(self, model_input):
        self.interpreter.set_tensor(self.inputs[0]["index"], model_input)
        self.interpreter.invoke()
        return self.interpreter.get_tensor(self.outputs[0]["index"])


class LiteRTFP16Backend:
    """LiteRT's CompiledModel with XNNPACK computing the float operators in fp16 (fp16 exports only)."""

    name = "litert"

    def __init__(self, path, num_threads):
        self.path = check_tflite_file(path)
        self.interpreter = _opened(self.path, lambda: describing_interpreter(self.path))
        self.inputs, self.outputs = self.interpreter.get_input_details(), self.interpreter.get_output_details()
        _check_fp16_support()
        if not has_fp16_weights(self.interpreter):
            # An fp32 export's unpooling scale (2**64) is inf in half precision: wrong masks, silently.
            raise RuntimeModelError(f"{self.path}: fp16 arithmetic needs an fp16 export (python -m "
                                    "navseg_keras.export --quant fp16); this file has no fp16 weights")
        from ai_edge_litert.compiled_model import CompiledModel
        from ai_edge_litert.options import CpuOptions, Options

        options = Options(cpu_options=CpuOptions(num_threads=num_threads, xnnpack_flags=XNNPACK_FLAGS_FP16))
        with stderr_silenced():
            self._compiled = CompiledModel.from_file(str(self.path), options=options)
        self._buffers = (self._compiled.create_input_buffers(0), self._compiled.create_output_buffers(0))

    def run(self, model_input):
        inputs, outputs = self._buffers
        inputs[0].write(model_input)
        self._compiled.run_by_index(0, inputs, outputs)
        shape = self.outputs[0]["shape"]
        return outputs[0].read(int(np.prod(shape)), self.outputs[0]["dtype"]).reshape(shape)


class OpenVINOBackend:
    """OpenVINO's CPU plugin, on a ``.tflite`` file (read as it is, quantization included) or an IR."""

    name = "openvino"

    def __init__(self, path, num_threads):
        if Path(path).suffix == OPENVINO_IR_SUFFIX:
            self.path = check_openvino_ir(path)
            self.interpreter = None
            compiled = openvino_compiled(self.path, num_threads)
            self.inputs = [_openvino_details(port) for port in compiled.inputs]
            self.outputs = [_openvino_details(port) for port in compiled.outputs]
            for what, tensors in (("input", self.inputs), ("output", self.outputs)):
                if tensors and np.dtype(tensors[0]["dtype"]) != np.float32:  # an IR keeps no quantization parameters
                    raise RuntimeModelError(f"{self.path}: its {what} is {np.dtype(tensors[0]['dtype'])}; an OpenVINO "
                                            "IR must take float32 frames in [0, 1] and give float32 logits, as "
                                            "export --format openvino writes (run an int8 .tflite file as it is)")
        else:
            self.path = check_tflite_file(path)
            self.interpreter = _opened(self.path, lambda: describing_interpreter(self.path))  # describes only
            self.inputs, self.outputs = self.interpreter.get_input_details(), self.interpreter.get_output_details()
            compiled = openvino_compiled(self.path, num_threads)
        self._request = compiled.create_infer_request()

    def run(self, model_input):
        self._request.infer([model_input])
        return self._request.get_output_tensor(0).data.copy()  # the request reuses its buffer


def _opened(path, make, allocate=False):
    """A LiteRT interpreter from ``make()``, its load errors as :class:`RuntimeModelError` naming ``path``."""
    try:
        with stderr_silenced():
            interpreter = make()
            if allocate:
                interpreter.allocate_tensors()
    except (ValueError, RuntimeError) as error:
        raise RuntimeModelError(f"{path} could not be loaded by LiteRT: {str(error).splitlines()[0]}") from None
    return interpreter


def litert_interpreter(path, num_threads=1, **options):
    """A LiteRT ``Interpreter`` for ``path`` (tensors not yet allocated), honouring NAVSEG_NO_AMX."""
    from ai_edge_litert.interpreter import Interpreter

    amx.before_first_interpreter()  # NAVSEG_NO_AMX=1 must act before XNNPACK picks its kernels
    return Interpreter(model_path=str(path), num_threads=num_threads, **options)


def describing_interpreter(path):
    """An interpreter that reads the model's tensors without building XNNPACK (nothing runs on it)."""
    from ai_edge_litert.interpreter import OpResolverType

    return litert_interpreter(path, experimental_op_resolver_type=OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)


def has_fp16_weights(interpreter):
    """Whether a LiteRT interpreter's model stores float16 tensors (an fp16 export does)."""
    return any(np.dtype(d["dtype"]) == np.float16 for d in interpreter.get_tensor_details())


def _check_fp16_support():
    try:
        import ai_edge_litert.compiled_model  # noqa: F401
        import ai_edge_litert.options  # noqa: F401
    except ImportError:
        raise RuntimeModelError(f"fp16 arithmetic runs through LiteRT's CompiledModel with CPU options, which this "
                                f"ai-edge-litert ({litert_version()}) lacks: pip install 'ai-edge-litert>=2.3'") from None


def openvino_compiled(path, num_threads):
    """A ``.tflite`` file or an OpenVINO IR compiled for OpenVINO's CPU plugin, tuned for one frame at a time."""
    try:
        import openvino
    except ImportError:
        raise RuntimeModelError("backend openvino needs OpenVINO: pip install 'navseg-keras[openvino]' "
                                "(or pip install openvino)") from None
    core = openvino.Core()
    try:
        with stderr_silenced():
            compiled = core.compile_model(core.read_model(str(path)), "CPU", {
                "INFERENCE_NUM_THREADS": int(num_threads), "PERFORMANCE_HINT": "LATENCY"})
    except RuntimeError as error:
        raise RuntimeModelError(f"{path} could not be loaded by OpenVINO: {str(error).splitlines()[0]}") from None
    return compiled


def _openvino_details(port):
    """An OpenVINO model input or output described as LiteRT describes tensors (shape, dtype,
    quantization); an IR's tensors are float, so its quantization is LiteRT's "none"."""
    if port.get_partial_shape().is_dynamic:
        raise RuntimeModelError(f"OpenVINO model tensor {port.get_any_name()} has a dynamic shape "
                                f"{port.get_partial_shape()}; export it with a fixed (1, H, W, 3) input")
    return {"shape": np.array(list(port.get_shape()), np.int64), "dtype": port.get_element_type().to_dtype().type,
            "quantization": (0.0, 0)}


def installed_backends():
    """The runtimes this machine can run a .tflite file on, LiteRT first."""
    return ("litert",) + (("openvino",) if openvino_version() else ())


def openvino_version():
    """The installed OpenVINO's version, or None."""
    try:
        import openvino
    except ImportError:
        return None
    return openvino.__version__.split("-")[0]


def litert_version():
    """The installed ai-edge-litert version, for messages."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ai-edge-litert")
    except PackageNotFoundError:
        return "unknown version"
