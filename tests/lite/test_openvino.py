"""The OpenVINO backend: the same .tflite file, the same pre- and post-processing as LiteRT."""

import sys

import numpy as np
import pytest
from conftest import SHIPPED_INT8

from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime
from navseg_keras.lite.synthetic import generate_scene


def test_unknown_or_missing_backend_is_named(monkeypatch):
    with pytest.raises(RuntimeModelError, match="unknown backend 'tvm'; use one of litert, openvino"):
        SegmentationRuntime(SHIPPED_INT8, backend="tvm")
    with pytest.raises(RuntimeModelError, match="fp16 arithmetic is a LiteRT option"):
        SegmentationRuntime(SHIPPED_INT8, fp16=True, backend="openvino")
    monkeypatch.setitem(sys.modules, "openvino", None)  # as where it is not installed
    with pytest.raises(RuntimeModelError, match=r"backend openvino needs OpenVINO: pip install 'navseg-keras\[openvino\]'"):
        SegmentationRuntime(SHIPPED_INT8, backend="openvino")


def test_openvino_runs_the_shipped_int8_file_like_litert():
    pytest.importorskip("openvino", reason="OpenVINO is the optional [openvino] extra")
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
    from navseg_keras.predictors import load_predictor

    runtime, medians = fastest_runtime(SHIPPED_INT8, num_threads=1, trials=3)
    assert set(medians) == set(installed_backends()) and runtime.backend == min(medians, key=medians.get)
    chosen = load_predictor(SHIPPED_INT8, threads=1, backend="auto")
    assert chosen.backend in installed_backends()
    assert "--backend auto:" in capsys.readouterr().err
