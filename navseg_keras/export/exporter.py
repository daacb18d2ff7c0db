"""Exporting a ``.keras`` file to every asked format, each verified, with a report beside them."""

import json
import tempfile
from pathlib import Path

from navseg_keras.export.convert import ExportError, convert
from navseg_keras.export.onnx import export_onnx, verify_onnx
from navseg_keras.export.openvino import quantize_with_nncf
from navseg_keras.export.verify import load_images, verify
from navseg_keras.lite.core.outputs import atomic_target, check_output_dir, write_text_atomic

# Below this share of pixels agreeing with Keras an export is not put in place: a catastrophe check
# (a trained int8 model agrees on about 0.99; a random test model's int8 on about 0.9). Raise it
# with --min-agreement for a release.
MIN_AGREEMENT = 0.5


def _load_mixed(specs, split, size, count):
    """``count`` frames spread evenly over one or several dataset specs (a general model's mix)."""
    import numpy as np

    specs = [specs] if isinstance(specs, str) else list(specs)
    parts = [load_images(spec, split, size, max(1, count // len(specs))) for spec in specs]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def export_model(model_path, out_dir, quants=("fp32", "int8"), calib_spec=None, calib_n=200,
                 verify_spec=None, verify_split="val", verify_n=50, io_type="int8", formats=("tflite",),
                 min_agreement=MIN_AGREEMENT):
    """Exports and verifies every quantization; returns the report dict.

    int8 needs ``calib_spec``, a dataset like the model's training data (the calibration sets the
    int8 ranges: frames of another kind give a model that is wrong on the real ones); a list of
    specs spreads the frames over them. Verification uses ``verify_spec``, else the calibration
    data, else the synthetic scenes. Each file is written and verified under a temporary name and
    renamed into place only when it agrees with Keras on at least ``min_agreement`` of the pixels,
    so a verified export is never replaced by one that failed.
    """
    from navseg_keras.lite.runtime.backends import openvino_version
    from navseg_keras.lite.runtime.delegation import delegation_report
    from navseg_keras.model.io import load_keras_model

    if "int8" in quants and not calib_spec:
        raise ExportError("int8 export needs --calib-data: frames like those the model was trained on, e.g. "
                          "camvid:PATH (--calib-data synthetic for a model trained on the built-in scenes)")
    if "openvino" in formats and not calib_spec:
        raise ExportError("--format openvino quantizes with NNCF and needs --calib-data: frames like those the "
                          "model was trained on, e.g. camvid:PATH")
    model = load_keras_model(model_path, compile=False)
    size = tuple(model.input_shape[1:3])
    out_dir = check_output_dir(out_dir, "--out")
    calib = None
    if "int8" in quants or "openvino" in formats:
        calib, _ = _load_mixed(calib_spec, "train", size, calib_n)
    verify_spec = verify_spec or calib_spec or "synthetic"
    verify_images, verify_labels = _load_mixed(verify_spec, verify_split, size, verify_n)
    report = {"model": str(model_path), "input_size": f"{size[1]}x{size[0]}", "calibration":
              {"data": calib_spec, "images": 0 if calib is None else int(len(calib))},
              "verification": {"data": verify_spec, "split": verify_split, "images": int(len(verify_images))},
              "files": {}}
    if "onnx" in formats:
        path = export_onnx(model, out_dir / f"{Path(model_path).stem}.onnx")
        entry = {"path": str(path), "size_kb": round(path.stat().st_size / 1024, 1)}
        entry.update(verify_onnx(path, model, verify_images, verify_labels))
        report["onnx"] = entry
        print(f"    onnx: {path} {entry['size_kb']} KiB, agreement {entry['pixel_agreement']:.5f}")
    openvino = openvino_version()
    for quant in (quants if "tflite" in formats else ()):
        data = convert(model, quant, calib, io_type)
        path = out_dir / f"{Path(model_path).stem}_{quant}.tflite"
        with atomic_target(path) as candidate:
            candidate.write_bytes(data)
            entry = {"path": str(path), "size_kb": round(len(data) / 1024, 1), "builtin_ops_only": True,
                     "xnnpack": delegation_report(candidate)}
            entry.update(verify(candidate, model, verify_images, verify_labels))
            if entry["pixel_agreement"] < min_agreement:
                raise ExportError(f"{quant} export agrees with the Keras model on only {entry['pixel_agreement']:.4f} "
                                  f"of the pixels (at least {min_agreement} wanted); {path} was not written or "
                                  "replaced. For int8, calibrate on frames like the training data (--calib-data)")
        report["files"][quant] = entry
        print(f"{quant:>8}: {path} {entry['size_kb']} KiB, agreement {entry['pixel_agreement']:.5f}, "
              f"XNNPACK takes {entry['xnnpack']['delegated']}/{entry['xnnpack']['nodes']} nodes")
        if openvino:  # the same file on the other runtime a board may use
            entry["openvino_run"] = verify(path, model, verify_images, verify_labels, backend="openvino")
            print(f"{'':>8}  on OpenVINO {openvino}: agreement "
                  f"{entry['openvino_run']['pixel_agreement']:.5f}")
        if quant == "fp16":  # what it was made for: fp16 arithmetic on the target
            entry["fp16_run"] = verify(path, model, verify_images, verify_labels, fp16=True)
            print(f"{'':>8}  run with fp16 arithmetic: agreement {entry['fp16_run']['pixel_agreement']:.5f}")
    if "openvino" in formats:
        report["openvino_int8"] = _export_openvino_int8(model, model_path, out_dir, report, calib,
                                                        verify_images, verify_labels)
    write_text_atomic(out_dir / "export_report.json", json.dumps(report, indent=2))
    write_text_atomic(out_dir / "export_report.md", format_markdown(report))
    return report


def _export_openvino_int8(model, model_path, out_dir, report, calib, verify_images, verify_labels):
    """NNCF's int8 of the fp32 export (the one just written, else a temporary one), verified on OpenVINO."""
    from navseg_keras.lite.runtime.modelfile import model_file_kb

    path = out_dir / f"{Path(model_path).stem}_openvino_int8.xml"
    with tempfile.TemporaryDirectory() as tmp:
        fp32 = report["files"].get("fp32", {}).get("path")
        if fp32 is None:
            fp32 = Path(tmp) / "fp32.tflite"
            fp32.write_bytes(convert(model, "fp32"))
        quantize_with_nncf(fp32, calib, path)
    entry = {"path": str(path), "size_kb": model_file_kb(path)}
    entry.update(verify(path, model, verify_images, verify_labels, backend="openvino"))
    print(f"openvino int8 (NNCF): {path} {entry['size_kb']} KiB, agreement {entry['pixel_agreement']:.5f}")
    return entry


def _iou(value):
    return "n/a" if value is None else f"{value:.4f}"


def format_markdown(report):
    lines = [f"# Export of {report['model']}", "",
             f"Input {report['input_size']}; calibration: {report['calibration']['images']} images of "
             f"`{report['calibration']['data']}`; verification: `{report['verification']['data']}` "
             f"split {report['verification']['split']}.", "",
             "| quant | size KiB | pixel agreement | ground IoU keras | ground IoU tflite | XNNPACK nodes | not delegated |",
             "|---|---|---|---|---|---|---|"]
    for quant, e in report["files"].items():
        x = e["xnnpack"]
        iou_k = _iou(e["ground_iou_keras"])
        iou_t = _iou(e["ground_iou_tflite"])
        lines.append(f"| {quant} | {e['size_kb']} | {e['pixel_agreement']:.5f} | {iou_k} | {iou_t} | "
                     f"{x['delegated']}/{x['nodes']} | {', '.join(x['not_delegated_ops']) or 'none'} |")
        for key, what in (("openvino_run", "run on OpenVINO"), ("fp16_run", "run with fp16 arithmetic")):
            if key in e:
                r = e[key]
                iou_r = _iou(r["ground_iou_tflite"])
                lines.append(f"| {quant}, {what} | | {r['pixel_agreement']:.5f} | {iou_k} | {iou_r} | | |")
    if "openvino_int8" in report:
        e = report["openvino_int8"]
        iou_k = _iou(e["ground_iou_keras"])
        iou_t = _iou(e["ground_iou_tflite"])
        lines.append(f"| int8 by NNCF, OpenVINO IR | {e['size_kb']} | {e['pixel_agreement']:.5f} | {iou_k} | {iou_t} | | |")
    if "onnx" in report:
        e = report["onnx"]
        lines += ["", f"ONNX (onnxruntime): {e['size_kb']} KiB, pixel agreement {e['pixel_agreement']:.5f}, "
                  f"ground IoU keras {e['ground_iou_keras']:.4f}, onnx {e['ground_iou_onnx']:.4f}."]
    return "\n".join(lines) + "\n"
