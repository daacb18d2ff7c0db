"""Run an exported ``.tflite`` model with LiteRT or OpenVINO, numpy and OpenCV only (no TensorFlow).

This is the embedded path: it starts in a fraction of a second and needs only the
``ai-edge-litert`` wheel (OpenVINO, which reads the same ``.tflite`` files, is the optional
``[openvino]`` extra; it also runs the OpenVINO IR ``.xml`` files that ``export --format
openvino`` quantizes with NNCF). Importing this module never imports TensorFlow or Keras.

Example:
    >>> runtime = SegmentationRuntime("navseg_int8.tflite", num_threads=2)
    >>> result = runtime.predict(frame_rgb)          # any size, uint8 RGB
    >>> result.mask.shape == frame_rgb.shape[:2]     # 1 = ground, at the frame's size
    True
"""

import os
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite import amx
from navseg_keras.lite.errors import UserError
from navseg_keras.lite.predictor import Predictor
from navseg_keras.lite.quiet import stderr_silenced

TFLITE_MAGIC = b"TFL3"
# XNNPACK delegate flags (tflite/delegates/xnnpack/xnnpack_delegate.h): signed and unsigned
# int8 operators, and float operators computed in fp16.
XNNPACK_FLAGS_FP16 = 0x1 | 0x2 | 0x4


# The runtimes that run a .tflite file; the first is the default.
BACKENDS = ("litert", "openvino")
# OpenVINO's own model format (graph .xml, weights .bin beside it): runs on backend openvino only.
OPENVINO_IR_SUFFIX = ".xml"


class RuntimeModelError(UserError):
    """A .tflite file that is missing, corrupt or not a segmentation model of the expected shape."""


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


def litert_interpreter(path, num_threads=1, **options):
    """A LiteRT ``Interpreter`` for ``path`` (tensors not yet allocated), honouring NAVSEG_NO_AMX."""
    from ai_edge_litert.interpreter import Interpreter

    amx.before_first_interpreter()  # NAVSEG_NO_AMX=1 must act before XNNPACK picks its kernels
    return Interpreter(model_path=str(path), num_threads=num_threads, **options)


def check_tflite_file(path):
    """Raises :class:`RuntimeModelError` unless ``path`` looks like a TFLite flatbuffer."""
    path = Path(path)
    if not path.exists():
        raise RuntimeModelError(f"model file not found: {path}")
    if path.is_dir():
        raise RuntimeModelError(f"{path} is a folder; give the .tflite file inside it")
    data = path.read_bytes()
    if len(data) < 8 or data[4:8] != TFLITE_MAGIC:
        raise RuntimeModelError(f"{path} is not a TFLite model (no TFL3 identifier; truncated, corrupt or "
                                "another format)")
    if not _flatbuffer_is_whole(data):
        raise RuntimeModelError(f"{path} could not be loaded by LiteRT: the file is truncated or corrupt "
                                "(its tables point past its end); export it again")
    return path


def check_openvino_ir(path):
    """Raises :class:`RuntimeModelError` unless ``path`` is an OpenVINO IR ``.xml`` with its ``.bin``."""
    path = Path(path)
    if not path.is_file():
        raise RuntimeModelError(f"model file not found: {path}")
    if not path.with_suffix(".bin").is_file():
        raise RuntimeModelError(f"{path}: its weights {path.with_suffix('.bin').name} are missing; an OpenVINO "
                                "IR is the .xml and the .bin beside it, copy both")
    return path


def model_file_kb(path):
    """A model's size on disk in KiB; an OpenVINO IR counts its .xml and its .bin."""
    path = Path(path)
    size = path.stat().st_size
    if path.suffix == OPENVINO_IR_SUFFIX:
        size += path.with_suffix(".bin").stat().st_size
    return round(size / 1024, 1)


def _flatbuffer_is_whole(data):
    """Whether every table, vector and buffer the model's flatbuffer points to lies inside the file.

    Older LiteRT releases (1.x) crash the process on a truncated file instead of raising; reading
    the tables from Python raises instead, so a bad file becomes an error message.
    """
    from ai_edge_litert import schema_py_generated as schema

    try:
        model = schema.Model.GetRootAsModel(data, 0)
        for index in range(model.BuffersLength()):
            buffer = model.Buffers(index)
            if buffer.DataLength():
                buffer.Data(buffer.DataLength() - 1)
            if buffer.Offset() > 1 and buffer.Offset() + buffer.Size() > len(data):
                return False
        for index in range(model.OperatorCodesLength()):
            model.OperatorCodes(index).BuiltinCode()
        for graph_index in range(model.SubgraphsLength()):
            graph = model.Subgraphs(graph_index)
            for index in range(graph.TensorsLength()):
                tensor = graph.Tensors(index)
                tensor.ShapeAsNumpy()
                if tensor.Buffer() >= model.BuffersLength():
                    return False
            for index in range(graph.OperatorsLength()):
                operator = graph.Operators(index)
                operator.InputsAsNumpy()
                operator.OutputsAsNumpy()
            graph.InputsAsNumpy()
            graph.OutputsAsNumpy()
    except Exception:  # flatbuffers raises struct.error, IndexError or ValueError past the end
        return False
    return True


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
        num_threads = capped_threads(num_threads)
        self.num_threads = num_threads
        is_ir = Path(model_path).suffix == OPENVINO_IR_SUFFIX
        if backend is None:
            backend = "openvino" if is_ir else BACKENDS[0]
        if backend not in BACKENDS:
            raise RuntimeModelError(f"unknown backend {backend!r}; use one of {', '.join(BACKENDS)}")
        if fp16 and backend != "litert":
            raise RuntimeModelError(f"fp16 arithmetic is a LiteRT option; backend {backend} runs the file as it is")
        if is_ir and backend != "openvino":
            raise RuntimeModelError(f"{model_path} is an OpenVINO IR: it runs on backend openvino, not {backend}")
        self.fp16 = bool(fp16)
        self.backend = backend
        self._compiled = None
        self._request = None
        if is_ir:
            self.path = check_openvino_ir(model_path)
            self.interpreter = None
            compiled = openvino_compiled(self.path, num_threads)
            self._request = compiled.create_infer_request()
            self.input, self.output = (_openvino_details(port) for port in (compiled.inputs[0], compiled.outputs[0]))
            self._check_shapes(len(compiled.inputs), len(compiled.outputs))
            for what, tensor in (("input", self.input), ("output", self.output)):
                if np.dtype(tensor["dtype"]) != np.float32:  # an IR keeps no quantization parameters to map them
                    raise RuntimeModelError(f"{self.path}: its {what} is {np.dtype(tensor['dtype'])}; an OpenVINO IR "
                                            "must take float32 frames in [0, 1] and give float32 logits, as "
                                            "export --format openvino writes (run an int8 .tflite file as it is)")
            self.kind = "OpenVINO IR"
            self._passthrough = None
            return
        self.path = check_tflite_file(model_path)
        try:
            with stderr_silenced():
                if self.fp16 or backend != "litert":  # the interpreter only describes the model
                    self.interpreter = describing_interpreter(self.path)
                else:
                    self.interpreter = litert_interpreter(self.path, num_threads)
                    self.interpreter.allocate_tensors()
        except (ValueError, RuntimeError) as error:
            raise RuntimeModelError(f"{self.path} could not be loaded by LiteRT: "
                                    f"{str(error).splitlines()[0]}") from None
        inputs, outputs = self.interpreter.get_input_details(), self.interpreter.get_output_details()
        self.input, self.output = inputs[0], outputs[0]
        self._check_shapes(len(inputs), len(outputs))
        self.kind = "fp16 run" if self.fp16 else str(self.input_dtype)
        if backend != "litert":
            self.kind += f" on {backend}"
            self._request = openvino_compiled(self.path, num_threads).create_infer_request()
        self._passthrough = self._uint8_passthrough()
        if self.fp16:
            _check_fp16_support()
            if not has_fp16_weights(self.interpreter):
                # An fp32 export's unpooling scale (2**64) is inf in half precision: wrong masks, silently.
                raise RuntimeModelError(f"{self.path}: fp16 arithmetic needs an fp16 export (python -m "
                                        "navseg_keras.export --quant fp16); this file has no fp16 weights")
            with stderr_silenced():
                self._compiled = _fp16_compiled_model(self.path, num_threads)
            self._buffers = (self._compiled.create_input_buffers(0), self._compiled.create_output_buffers(0))

    def _check_shapes(self, n_inputs, n_outputs):
        """Sets ``input_size`` and ``num_classes``; refuses a model that is not ``(1, H, W, 3)`` to logits."""
        if n_inputs != 1 or n_outputs != 1:
            raise RuntimeModelError(f"{self.path}: expected one input and one output, found "
                                    f"{n_inputs} and {n_outputs}")
        shape = tuple(self.input["shape"])
        if len(shape) != 4 or shape[0] != 1 or shape[3] != 3:
            raise RuntimeModelError(f"{self.path}: input shape {shape} is not (1, H, W, 3)")
        out_shape = tuple(self.output["shape"])
        if len(out_shape) != 4 or out_shape[1:3] != shape[1:3] or out_shape[3] < 2:
            raise RuntimeModelError(f"{self.path}: output shape {out_shape} is not (1, {shape[1]}, {shape[2]}, classes)")
        self.input_size = (int(shape[1]), int(shape[2]))
        self.num_classes = int(out_shape[3])

    def run(self, model_input):
        """Runs the model on a batch already in its input dtype; returns the raw output tensor."""
        if self._request is not None:
            self._request.infer([model_input])
            return self._request.get_output_tensor(0).data.copy()  # the request reuses its buffer
        if self._compiled is None:
            self.interpreter.set_tensor(self.input["index"], model_input)
            self.interpreter.invoke()
            return self.interpreter.get_tensor(self.output["index"])
        inputs, outputs = self._buffers
        inputs[0].write(model_input)
        self._compiled.run_by_index(0, inputs, outputs)
        shape = self.output["shape"]
        return outputs[0].read(int(np.prod(shape)), self.output["dtype"]).reshape(shape)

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

    def dequantize(self, raw):
        """The output tensor as float32 logits."""
        if np.dtype(self.output["dtype"]) == np.float32:
            return raw
        scale, zero_point = self.output["quantization"]
        return (raw.astype(np.float32) - zero_point) * scale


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


def openvino_version():
    """The installed OpenVINO's version, or None."""
    try:
        import openvino
    except ImportError:
        return None
    return openvino.__version__.split("-")[0]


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


def _fp16_compiled_model(path, num_threads):
    from ai_edge_litert.compiled_model import CompiledModel
    from ai_edge_litert.options import CpuOptions, Options

    options = Options(cpu_options=CpuOptions(num_threads=num_threads, xnnpack_flags=XNNPACK_FLAGS_FP16))
    return CompiledModel.from_file(str(path), options=options)


def litert_version():
    """The installed ai-edge-litert version, for messages."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ai-edge-litert")
    except PackageNotFoundError:
        return "unknown version"


def ops_in_model(interpreter):
    return [op["op_name"] for op in interpreter._get_ops_details()]


def delegation_report(model_path, num_threads=1):
    """How much of the graph XNNPACK takes: ``{"nodes", "delegated", "not_delegated", "partitions"}``.

    LiteRT lists the original nodes followed by one DELEGATE node per partition. A node runs
    outside the delegate when one of its outputs is materialized for a consumer that is not in
    the same partition: a DELEGATE input, a graph output, or a non-delegated node.
    """
    with stderr_silenced():
        interpreter = litert_interpreter(check_tflite_file(model_path), num_threads)
        interpreter.allocate_tensors()
    details = interpreter._get_ops_details()
    delegates = [op for op in details if op["op_name"] == "DELEGATE"]
    nodes = [op for op in details if op["op_name"] != "DELEGATE"]
    delegate_inputs = {int(t) for op in delegates for t in op["inputs"]}
    delegate_outputs = {int(t) for op in delegates for t in op["outputs"]}
    graph_outputs = {int(d["index"]) for d in interpreter.get_output_details()}
    consumers = {}
    for op in nodes:
        for t in op["inputs"]:
            consumers.setdefault(int(t), []).append(op["index"])
    outside = set()
    changed = True
    while changed:
        changed = False
        for op in nodes:
            if op["index"] in outside:
                continue
            for t in map(int, op["outputs"]):
                if t in delegate_outputs:
                    continue
                if t in delegate_inputs or t in graph_outputs or any(c in outside for c in consumers.get(t, [])):
                    outside.add(op["index"])
                    changed = True
                    break
    kinds = sorted({op["op_name"] for op in nodes if op["index"] in outside})
    return {"nodes": len(nodes), "delegated": len(nodes) - len(outside), "not_delegated": len(outside),
            "not_delegated_ops": kinds, "partitions": len(delegates)}
