"""Export: ``.keras`` to TFLite (builtin ops only, XNNPACK-delegated) and ONNX, each verified.

``convert`` (bytes of one quantization), ``export_model`` (files and a report), ``verify``
(agreement with Keras on real images). The graph rewrites the export traces are in
:mod:`navseg_keras.export.rewrites`; the command is ``python -m navseg_keras.export``.
"""

from navseg_keras.export.convert import IO_TYPES, QUANTIZATIONS, ExportError, builtin_op_problems, convert
from navseg_keras.export.exporter import export_model, format_markdown
from navseg_keras.export.onnx import export_onnx, verify_onnx
from navseg_keras.export.verify import load_images, verify

__all__ = ["IO_TYPES", "QUANTIZATIONS", "ExportError", "builtin_op_problems", "convert", "export_model",
           "export_onnx", "format_markdown", "load_images", "verify", "verify_onnx"]
