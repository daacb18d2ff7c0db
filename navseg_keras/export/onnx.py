"""ONNX export (for TensorRT on Jetson boards) and its verification with onnxruntime."""

from pathlib import Path

import numpy as np

from navseg_keras.export.convert import ExportError, convert


def export_onnx(model, path, opset=17):
    """Writes an ONNX model (for TensorRT on Jetson boards), converted from the fp32 TFLite graph.

    tf2onnx's Keras and SavedModel front ends do not take Keras 3 models; its TFLite front end
    reads the frozen, batch-norm-folded fp32 graph, which is the same graph the embedded path runs.
    """
    import tempfile

    try:
        import tf2onnx
    except ImportError:
        raise ExportError("ONNX export needs tf2onnx and onnxruntime: pip install 'navseg-keras[onnx]'") from None
    from navseg_keras.tfkeras import silenced_stderr

    with tempfile.TemporaryDirectory() as tmp:
        tflite_path = Path(tmp) / "model.tflite"
        # EQUAL, not 2**64: TensorRT may run the graph in fp16, where that constant overflows.
        tflite_path.write_bytes(convert(model, "fp32", delegated_unpool=False))
        with silenced_stderr():
            tf2onnx.convert.from_tflite(str(tflite_path), opset=opset, output_path=str(path))
    return Path(path)


def verify_onnx(onnx_path, model, images, labels):
    """Agreement of an ONNX file (run with onnxruntime) with the Keras model on ``images``."""
    import onnxruntime

    from navseg_keras.lite.scoring.scores import confusion_matrix, scores

    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    onnx_labels = np.stack([session.run(None, {name: image[None]})[0][0].argmax(-1) for image in images])
    keras_labels = np.asarray(model.predict(images, batch_size=8, verbose=0)).argmax(-1)
    return {"images": int(len(images)), "pixel_agreement": float(np.mean(onnx_labels == keras_labels)),
            "ground_iou_keras": float(scores(confusion_matrix(labels, keras_labels))["ground_iou"]),
            "ground_iou_onnx": float(scores(confusion_matrix(labels, onnx_labels))["ground_iou"])}
