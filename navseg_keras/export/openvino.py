"""OpenVINO's own int8: NNCF post-training quantization of the fp32 export, saved as an OpenVINO IR.

OpenVINO runs the TFLite int8 file too, but with the TFLite converter's quantization (per-tensor
activations, every op quantized); NNCF quantizes the fp32 graph for OpenVINO's CPU plugin (it
leaves out ops whose int8 form is slower there, and corrects the biases the rounding shifts), from
the same calibration frames. The result is an IR (``.xml`` graph and ``.bin`` weights, float
input and output) that :class:`~navseg_keras.lite.runtime.SegmentationRuntime` runs on OpenVINO.
"""

from pathlib import Path

from navseg_keras.export.convert import ExportError


def quantize_with_nncf(fp32_tflite, calibration_images, out_path):
    """Quantizes an fp32 ``.tflite`` file with NNCF from ``calibration_images`` (float [0, 1], model
    size); writes ``out_path`` (``.xml``) and its ``.bin``; returns the ``.xml`` path."""
    try:
        import nncf
        import openvino
    except ImportError as error:
        raise ExportError(f"--format openvino needs OpenVINO and NNCF ({error.name} is not installed): "
                          "pip install 'navseg-keras[openvino]' nncf") from None
    from navseg_keras.lite.core.quiet import stderr_silenced

    model = openvino.Core().read_model(str(fp32_tflite))
    dataset = nncf.Dataset([image[None] for image in calibration_images])
    with stderr_silenced():
        nncf.set_log_level(40)  # errors only: its progress bars would fill the export's log
        quantized = nncf.quantize(model, dataset, subset_size=len(calibration_images))
    out_path = Path(out_path)
    # The int8 weights stay int8; compress_to_fp16 would only round the remaining float constants.
    openvino.save_model(quantized, str(out_path), compress_to_fp16=False)
    return out_path
