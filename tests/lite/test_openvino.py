"""The OpenVINO backend: the same .tflite file, the same pre- and post-processing as LiteRT."""

import sys

import numpy as np
import pytest
from conftest import SHIPPED_INT8, extra

from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime


def test_unknown_or_missing_backend_is_named(monkeypatch):
    with pytest.raises(RuntimeModelError, match="unknown backend 'tvm'; use one of litert, openvino"):
        SegmentationRuntime(SHIPPED_INT8, backend="tvm")
    with pytest.raises(RuntimeModelError, match="fp16 arithmetic is a LiteRT option"):
        SegmentationRuntime(SHIPPED_INT8, fp16=True, backend="openvino")
    monkeypatch.setitem(sys.modules, "openvino", None)  # as where it is not installed
    with pytest.raises(RuntimeModelError, match=r"backend openvino needs OpenVINO: pip install 'navseg-keras\[openvino\]'"):
        SegmentationRuntime(SHIPPED_INT8, backend="openvino")


def test_openvino_runs_the_shipped_int8_file_like_litert():
    extra("openvino", "OpenVINO is the optional [openvino] extra")
    litert = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    openvino = SegmentationRuntime(SHIPPED_INT8, num_threads=1, backend="openvino")
    assert openvino.kind == "int8 on openvino" and openvino.input_size == litert.input_size
    agreement = []
    for seed in range(3):
        frame = generate_scene(seed, 360, 480)[0]
        a, b = litert.predict(frame), openvino.predict(frame)
        assert b.mask.shape == frame.shape[:2] and b.mask.dtype == np.uint8
        agreement.append(np.mean(a.mask == b.mask))
    # Both run the file's int8 arithmetic; they round requantizations differently.
    assert min(agreement) > 0.97, agreement


def test_auto_backend_picks_an_installed_runtime_and_says_which(capsys):
    from navseg_keras.lite.runtime import fastest_runtime, installed_backends
    from navseg_keras.model_files import load_predictor

    runtime, medians = fastest_runtime(SHIPPED_INT8, num_threads=1, trials=3)
    assert set(medians) == set(installed_backends()) and runtime.backend == min(medians, key=medians.get)
    chosen = load_predictor(SHIPPED_INT8, threads=1, backend="auto")
    assert chosen.backend in installed_backends()
    assert "--backend auto:" in capsys.readouterr().err


def _float_ir(folder, size=(32, 48)):
    """A tiny OpenVINO IR built with OpenVINO's own ops (no TensorFlow): ground logit = red - 0.5,
    not-ground logit 0, so red pixels are ground."""
    import openvino
    from openvino import opset13 as ops

    image = ops.parameter([1, *size, 3], np.float32, name="image")
    red = ops.split(image, 3, 3).output(0)
    ground = ops.subtract(red, ops.constant(np.float32(0.5)))
    logits = ops.concat([ops.multiply(ground, ops.constant(np.float32(0.0))), ground], 3)
    path = folder / "red_is_ground.xml"
    openvino.save_model(openvino.Model([logits], [image], "red_is_ground"), str(path))
    return path


def test_openvino_ir_runs_through_the_shared_pre_and_post_processing(tmp_path):
    extra("openvino", "OpenVINO is the optional [openvino] extra")
    from navseg_keras.model_files import load_predictor

    path = _float_ir(tmp_path)
    runtime = load_predictor(path, threads=1)  # the default --backend (litert) names .tflite runtimes
    assert (runtime.backend, runtime.kind, runtime.input_size) == ("openvino", "OpenVINO IR", (32, 48))
    frame = np.zeros((64, 100, 3), np.uint8)
    frame[:, :40, 0] = 255
    mask = runtime.predict(frame).mask
    assert mask.shape == (64, 100) and mask[:, :38].all() and not mask[:, 42:].any()


def test_openvino_ir_refusals_name_the_file(tmp_path):
    extra("openvino", "OpenVINO is the optional [openvino] extra")
    import openvino

    path = _float_ir(tmp_path)
    with pytest.raises(RuntimeModelError, match="is an OpenVINO IR: it runs on backend openvino, not litert"):
        SegmentationRuntime(path, backend="litert")
    int8_ir = tmp_path / "int8.xml"  # converted from the int8 .tflite: int8 input, its scale lost
    openvino.save_model(openvino.Core().read_model(str(SHIPPED_INT8)), str(int8_ir))
    with pytest.raises(RuntimeModelError, match="int8.xml: its input is int8; an OpenVINO IR must take float32"):
        SegmentationRuntime(int8_ir)
    path.with_suffix(".bin").unlink()
    with pytest.raises(RuntimeModelError, match=r"red_is_ground.xml: its weights red_is_ground.bin are missing"):
        SegmentationRuntime(path)
