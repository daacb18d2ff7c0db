"""Converting a Keras model to TFLite bytes (fp32, fp16, dynamic-range, full int8), builtin ops only."""

import contextlib
import re

import numpy as np

from navseg_keras.export.rewrites import delegated_unpooling, subpixel_transposed_convs, unpool_sharpness
from navseg_keras.lite.core.errors import UserError

QUANTIZATIONS = ("fp32", "fp16", "dynamic", "int8")
IO_TYPES = ("uint8", "int8", "float")
# The export's output formats: TFLite files, ONNX (for TensorRT), OpenVINO IR (NNCF's int8).
FORMATS = ("tflite", "onnx", "openvino")


class ExportError(UserError):
    """A model that cannot be exported as asked."""


def _frozen_function(model, subpixel=True, sharpness=None, phase_space=False):
    """A batch-1, fixed-shape, frozen inference function (weights as constants, BN foldable).

    Converting an unfrozen concrete function keeps the weights as variables: ~1,700 ops, batch
    norm not folded, and int8 calibration fails with ``variable != nullptr``.
    """
    from tensorflow.python.framework.convert_to_constants import convert_variables_to_constants_v2

    from navseg_keras.tfkeras import tf

    height, width, channels = model.input_shape[1:]

    @tf.function(input_signature=[tf.TensorSpec((1, height, width, channels), tf.float32, name="image")])
    def serve(image):
        return model(image, training=False)

    with contextlib.ExitStack() as rewrites:
        if subpixel:
            rewrites.enter_context(subpixel_transposed_convs(model))
        if sharpness is not None:
            rewrites.enter_context(delegated_unpooling(model, sharpness, phase_space))
        return convert_variables_to_constants_v2(serve.get_concrete_function())


def builtin_op_problems(tflite_bytes):
    """Names of custom and Flex ops in a TFLite flatbuffer (empty when all ops are builtins)."""
    from tensorflow.lite.python import schema_py_generated as schema

    model = schema.Model.GetRootAsModel(tflite_bytes, 0)
    custom = schema.BuiltinOperator.CUSTOM
    problems = []
    for i in range(model.OperatorCodesLength()):
        code = model.OperatorCodes(i)
        builtin = max(code.BuiltinCode(), code.DeprecatedBuiltinCode())
        if builtin == custom:
            problems.append(code.CustomCode().decode())
    return problems


def _full_range(images):
    """Calibration images whose first one holds a 0 and a 1 pixel, so the int8 input is quantized
    over exactly [0, 1] (scale 1/255): the runtime then feeds uint8 frames without arithmetic."""
    for index, image in enumerate(images):
        image = np.array(image, np.float32, copy=index == 0)
        if index == 0:
            image[0, 0], image[0, 1] = 0.0, 1.0
        yield image


def convert(model, quant, calibration_images=None, io_type="int8", subpixel=True, delegated_unpool=True,
            phase_space=None):
    """Converts a Keras model to TFLite bytes with only builtin ops; raises naming any other op.

    ``subpixel=False`` keeps TRANSPOSE_CONV and ``delegated_unpool=False`` keeps the EQUAL +
    CAST unpooling mask (for experiments/investigations/export_graph.py's comparison, and for ONNX). ``phase_space``
    (default: float quantizations only) unpools in the 2x2 phase layout, which is faster in
    float graphs and slower in int8 ones.
    """
    from navseg_keras.tfkeras import silenced_stderr, tf

    if quant not in QUANTIZATIONS:
        raise ExportError(f"unknown quantization {quant!r}; use {', '.join(QUANTIZATIONS)}")
    if quant == "int8" and (calibration_images is None or len(calibration_images) == 0):
        raise ExportError("int8 export needs calibration images (--calib-data)")
    sharpness = unpool_sharpness(model, quant, calibration_images) if delegated_unpool else None
    if phase_space is None:
        phase_space = quant != "int8"
    frozen = _frozen_function(model, subpixel, sharpness, phase_space)
    converter = tf.lite.TFLiteConverter.from_concrete_functions([frozen])
    converter.target_spec.supported_ops = [tf.lite.OpsSet.TFLITE_BUILTINS]
    if quant == "fp16":
        converter.optimizations = [tf.lite.Optimize.DEFAULT]
        converter.target_spec.supported_types = [tf.float16]
    elif quant == "dynamic":
        converter.optimizations = [tf.lite.Optimize.DEFAULT]
    elif quant == "int8":
        if io_type not in IO_TYPES:
            raise ExportError(f"--io-type must be one of {', '.join(IO_TYPES)}, got {io_type!r}")
        converter.optimizations = [tf.lite.Optimize.DEFAULT]
        converter.target_spec.supported_ops = [tf.lite.OpsSet.TFLITE_BUILTINS_INT8]
        converter.representative_dataset = lambda: ([image[None]] for image in _full_range(calibration_images))
        types = {"uint8": tf.uint8, "int8": tf.int8, "float": tf.float32}
        converter.inference_input_type = types[io_type]
        converter.inference_output_type = types[io_type]
    try:
        with silenced_stderr():
            data = converter.convert()
    except Exception as error:  # the converter raises ConverterError naming the unsupported ops
        message = str(error)
        ops = sorted(set(re.findall(r"'tf\.(\w+)' op is neither", message)))
        named = f" (ops: {', '.join(ops)})" if ops else ""
        raise ExportError(f"model {model.name} cannot be converted to builtin TFLite ops{named}; replace them "
                          f"(LiteRT ships no Flex delegate): {(message.splitlines() or [type(error).__name__])[0][:200]}") from None
    problems = builtin_op_problems(data)
    if problems:
        raise ExportError(f"model {model.name} converts only with non-builtin ops: {', '.join(problems)}; "
                          "replace them (LiteRT ships no Flex delegate)")
    return data
