"""A model file's checks and facts, before any runtime opens it (no TensorFlow).

A missing, truncated or foreign file becomes one :class:`RuntimeModelError` naming it, instead of
a crash inside LiteRT (1.x releases abort the process on a truncated flatbuffer).
"""

from pathlib import Path

from navseg_keras.lite.core.errors import UserError

TFLITE_MAGIC = b"TFL3"
# OpenVINO's own model format (graph .xml, weights .bin beside it): runs on backend openvino only.
OPENVINO_IR_SUFFIX = ".xml"


class RuntimeModelError(UserError):
    """A .tflite file that is missing, corrupt or not a segmentation model of the expected shape."""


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
    if not flatbuffer_is_whole(data):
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


def flatbuffer_is_whole(data):
    """Whether every table, vector and buffer a TFLite flatbuffer points to lies inside ``data``."""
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
