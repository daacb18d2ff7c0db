"""Export a ``.keras`` model to TFLite (fp32, fp16, dynamic-range, full int8), verified.

``python -m navseg_keras.export --model M.keras --out DIR --quant fp32,fp16,int8
[--calib-data camvid:PATH --calib-n 200] [--verify-data camvid:PATH --verify-split val]
[--io-type uint8|int8|float] [--format tflite,onnx]`` writes one ``.tflite`` per quantization and ``export_report.json``
and ``.md`` beside them: builtin-op check, XNNPACK delegation, and the agreement of every file
with the Keras model on validation images (argmax pixel agreement, ground IoU of each).
"""

import argparse
import contextlib
import json
import re
from pathlib import Path

import numpy as np

from navseg_keras.cli import UserError, run_main
from navseg_keras.export_rewrites import delegated_unpooling, subpixel_transposed_convs, unpool_sharpness

QUANTIZATIONS = ("fp32", "fp16", "dynamic", "int8")
IO_TYPES = ("uint8", "int8", "float")


class ExportError(UserError):
    """A model that cannot be exported as asked."""


def _frozen_function(model, subpixel=True, sharpness=None, phase_space=False):
    """A batch-1, fixed-shape, frozen inference function (weights as constants, BN foldable).

    Converting an unfrozen concrete function keeps the weights as variables: ~1,700 ops, batch
    norm not folded, and int8 calibration fails with ``variable != nullptr``.
    """
    from tensorflow.python.framework.convert_to_constants import convert_variables_to_constants_v2

    from navseg_keras._backend import tf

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
    CAST unpooling mask (for bench/export_graph.py's comparison, and for ONNX). ``phase_space``
    (default: float quantizations only) unpools in the 2x2 phase layout, which is faster in
    float graphs and slower in int8 ones.
    """
    from navseg_keras._backend import silenced_stderr, tf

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
                          f"(LiteRT ships no Flex delegate): {message.splitlines()[0][:200]}") from None
    problems = builtin_op_problems(data)
    if problems:
        raise ExportError(f"model {model.name} converts only with non-builtin ops: {', '.join(problems)}; "
                          "replace them (LiteRT ships no Flex delegate)")
    return data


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
    from navseg_keras._backend import silenced_stderr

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

    from navseg_keras.metrics import confusion_matrix, scores

    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    onnx_labels = np.stack([session.run(None, {name: image[None]})[0][0].argmax(-1) for image in images])
    keras_labels = np.asarray(model.predict(images, batch_size=8, verbose=0)).argmax(-1)
    return {"images": int(len(images)), "pixel_agreement": float(np.mean(onnx_labels == keras_labels)),
            "ground_iou_keras": float(scores(confusion_matrix(labels, keras_labels))["ground_iou"]),
            "ground_iou_onnx": float(scores(confusion_matrix(labels, onnx_labels))["ground_iou"])}


def load_images(spec, split_name, size, count, seed=0):
    """Up to ``count`` (images float [0,1], labels) from a dataset split, evenly spaced."""
    from navseg_keras.data.pipeline import eval_dataset
    from navseg_keras.data.sources import find_split, validate_split

    split = find_split(spec, split_name, synthetic_count=count, synthetic_size=size, synthetic_seed=seed)
    if len(split.pairs) > count:
        picks = np.linspace(0, len(split.pairs) - 1, count).round().astype(int)
        split.pairs = [split.pairs[i] for i in picks]
    split = validate_split(split, skip_bad=True)
    images, labels = [], []
    for batch_images, batch_labels in eval_dataset(split, size, 8, cache=False).as_numpy_iterator():
        images.extend(batch_images)
        labels.extend(batch_labels)
    return np.stack(images), np.stack(labels)


def verify(tflite_path, model, images, labels, num_threads=2, fp16=False):
    """Agreement of a .tflite file with the Keras model on ``images`` (argmax pixels, IoU);
    ``fp16`` runs the file with fp16 arithmetic (``SegmentationRuntime(fp16=True)``)."""
    from navseg_keras.metrics import confusion_matrix, scores
    from navseg_keras.runtime import SegmentationRuntime

    runtime = SegmentationRuntime(tflite_path, num_threads=num_threads, fp16=fp16)
    keras_labels = np.concatenate([np.asarray(model(images[i:i + 8], training=False)).argmax(-1)
                                   for i in range(0, len(images), 8)])
    tflite_labels = runtime.predict_labels_float(images)
    keep = labels != 255
    return {
        "images": int(len(images)),
        "pixel_agreement": float(np.mean(keras_labels == tflite_labels)),
        "ground_iou_keras": float(scores(confusion_matrix(labels, keras_labels))["ground_iou"]) if keep.any() else None,
        "ground_iou_tflite": float(scores(confusion_matrix(labels, tflite_labels))["ground_iou"]) if keep.any() else None,
    }


def export_model(model_path, out_dir, quants=("fp32", "int8"), calib_spec="synthetic", calib_n=200,
                 verify_spec=None, verify_split="val", verify_n=50, io_type="int8", formats=("tflite",)):
    """Exports and verifies every quantization; returns the report dict."""
    from navseg_keras.io import load_keras_model
    from navseg_keras.runtime import delegation_report

    model = load_keras_model(model_path, compile=False)
    size = tuple(model.input_shape[1:3])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    calib = None
    if "int8" in quants:
        calib, _ = load_images(calib_spec, "train", size, calib_n)
    verify_images, verify_labels = load_images(verify_spec or calib_spec, verify_split, size, verify_n)
    report = {"model": str(model_path), "input_size": f"{size[1]}x{size[0]}", "calibration":
              {"data": calib_spec, "images": 0 if calib is None else int(len(calib))},
              "verification": {"data": verify_spec or calib_spec, "split": verify_split}, "files": {}}
    if "onnx" in formats:
        path = export_onnx(model, out_dir / f"{Path(model_path).stem}.onnx")
        entry = {"path": str(path), "size_kb": round(path.stat().st_size / 1024, 1)}
        entry.update(verify_onnx(path, model, verify_images, verify_labels))
        report["onnx"] = entry
        print(f"    onnx: {path} {entry['size_kb']} KiB, agreement {entry['pixel_agreement']:.5f}")
    for quant in (quants if "tflite" in formats else ()):
        data = convert(model, quant, calib, io_type)
        path = out_dir / f"{Path(model_path).stem}_{quant}.tflite"
        path.write_bytes(data)
        entry = {"path": str(path), "size_kb": round(len(data) / 1024, 1), "builtin_ops_only": True,
                 "xnnpack": delegation_report(path)}
        entry.update(verify(path, model, verify_images, verify_labels))
        report["files"][quant] = entry
        print(f"{quant:>8}: {path} {entry['size_kb']} KiB, agreement {entry['pixel_agreement']:.5f}, "
              f"XNNPACK takes {entry['xnnpack']['delegated']}/{entry['xnnpack']['nodes']} nodes")
        if quant == "fp16":  # what it was made for: fp16 arithmetic on the target
            entry["fp16_run"] = verify(path, model, verify_images, verify_labels, fp16=True)
            print(f"{'':>8}  run with fp16 arithmetic: agreement {entry['fp16_run']['pixel_agreement']:.5f}")
    (out_dir / "export_report.json").write_text(json.dumps(report, indent=2))
    (out_dir / "export_report.md").write_text(format_markdown(report))
    return report


def format_markdown(report):
    lines = [f"# Export of {report['model']}", "",
             f"Input {report['input_size']}; calibration: {report['calibration']['images']} images of "
             f"`{report['calibration']['data']}`; verification: `{report['verification']['data']}` "
             f"split {report['verification']['split']}.", "",
             "| quant | size KiB | pixel agreement | ground IoU keras | ground IoU tflite | XNNPACK nodes | not delegated |",
             "|---|---|---|---|---|---|---|"]
    for quant, e in report["files"].items():
        x = e["xnnpack"]
        iou_k = "n/a" if e["ground_iou_keras"] is None else f"{e['ground_iou_keras']:.4f}"
        iou_t = "n/a" if e["ground_iou_tflite"] is None else f"{e['ground_iou_tflite']:.4f}"
        lines.append(f"| {quant} | {e['size_kb']} | {e['pixel_agreement']:.5f} | {iou_k} | {iou_t} | "
                     f"{x['delegated']}/{x['nodes']} | {', '.join(x['not_delegated_ops']) or 'none'} |")
        if "fp16_run" in e:
            r = e["fp16_run"]
            iou_r = "n/a" if r["ground_iou_tflite"] is None else f"{r['ground_iou_tflite']:.4f}"
            lines.append(f"| {quant}, run with fp16 arithmetic | | {r['pixel_agreement']:.5f} | {iou_k} | {iou_r} | | |")
    if "onnx" in report:
        e = report["onnx"]
        lines += ["", f"ONNX (onnxruntime): {e['size_kb']} KiB, pixel agreement {e['pixel_agreement']:.5f}, "
                  f"ground IoU keras {e['ground_iou_keras']:.4f}, onnx {e['ground_iou_onnx']:.4f}."]
    return "\n".join(lines) + "\n"


def _main(argv):
    parser = argparse.ArgumentParser(prog="python -m navseg_keras.export", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".keras model")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quant", default="fp32,int8", help=f"comma-separated: {', '.join(QUANTIZATIONS)}")
    parser.add_argument("--calib-data", default="synthetic", help="dataset spec for int8 calibration (train split)")
    parser.add_argument("--calib-n", type=int, default=200)
    parser.add_argument("--verify-data", help="dataset spec for verification (default: the calibration data)")
    parser.add_argument("--verify-split", default="val")
    parser.add_argument("--verify-n", type=int, default=50)
    parser.add_argument("--io-type", default="int8", choices=IO_TYPES,
                        help="int8 model input/output type (int8: XNNPACK takes the whole graph and the runtime "
                             "feeds uint8 frames by flipping the top bit; uint8 adds two undelegated QUANTIZE ops)")
    parser.add_argument("--format", default="tflite", help="comma-separated: tflite, onnx (ONNX for TensorRT)")
    args = parser.parse_args(argv)
    formats = tuple(f.strip() for f in args.format.split(","))
    for f in formats:
        if f not in ("tflite", "onnx"):
            raise ExportError(f"--format {f}: unknown; use tflite and/or onnx")
    quants = [q.strip() for q in args.quant.split(",") if q.strip()]
    for q in quants:
        if q not in QUANTIZATIONS:
            raise ExportError(f"--quant {q}: unknown; use {', '.join(QUANTIZATIONS)}")
    report = export_model(args.model, args.out, quants, args.calib_data, args.calib_n, args.verify_data,
                          args.verify_split, args.verify_n, args.io_type, formats)
    print(format_markdown(report))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
