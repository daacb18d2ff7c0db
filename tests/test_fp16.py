"""fp16 arithmetic: the fp16 export, the runtime's fp16 mode, and where it is refused."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, random_navseg64

from navseg_keras.evaluate import evaluate_path
from navseg_keras.export import convert
from navseg_keras.lite.cli import UserError
from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime
from navseg_keras.lite.runtime.delegation import delegation_report
from navseg_keras.model.io import load_keras_model
from navseg_keras.model_files import load_predictor
from navseg_keras.timing import profile_models

SIZE = (64, 128)


@pytest.fixture(scope="module")
def model_and_scenes():
    model = random_navseg64(SIZE)
    scenes = np.stack([generate_scene(i, *SIZE)[0] for i in range(12)]).astype(np.float32) / 255.0
    return model, scenes


def test_fp16_export_is_delegated_and_agrees_in_fp16_arithmetic(tmp_path):
    # The shipped CamVid model: its logits are decisive, unlike a random network's.
    model = load_keras_model(REPO / "saved_models" / "navseg_pruned.keras", compile=False)
    height, width = model.input_shape[1:3]
    scenes = np.stack([generate_scene(i, height, width)[0] for i in range(6)]).astype(np.float32) / 255.0
    path = tmp_path / "fp16.tflite"
    path.write_bytes(convert(model, "fp16"))
    assert delegation_report(path)["not_delegated"] == 0  # the unpooling has no EQUAL + CAST left
    keras_labels = np.asarray(model(scenes, training=False)).argmax(-1)
    agreement = {}
    for fp16 in (False, True):
        runtime = SegmentationRuntime(path, num_threads=1, fp16=fp16)
        assert runtime.fp16 == fp16
        agreement[fp16] = np.mean(np.stack([runtime.logits(s[None])[0].argmax(-1) for s in scenes]) == keras_labels)
    assert agreement[False] >= 0.999 and agreement[True] >= 0.998, agreement


def test_fp16_runtime_stays_free_of_tensorflow(model_and_scenes, tmp_path):
    model, scenes = model_and_scenes
    path = tmp_path / "m.tflite"
    path.write_bytes(convert(model, "fp16"))
    code = ("import sys, numpy as np; from navseg_keras.lite.runtime import SegmentationRuntime\n"
            f"r = SegmentationRuntime({str(path)!r}, fp16=True)\n"
            "mask = r.predict(np.zeros((50, 70, 3), np.uint8)).mask\n"
            "assert mask.shape == (50, 70), mask.shape\n"
            "print([m for m in ('tensorflow', 'keras') if m in sys.modules])")
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip().splitlines()[-1] == "[]", result.stdout + result.stderr


@pytest.mark.slow
def test_profile_adds_fp16_runs_of_fp16_exports_only(model_and_scenes, tmp_path):
    model, scenes = model_and_scenes
    paths = {quant: tmp_path / f"m_{quant}.tflite" for quant in ("fp32", "fp16", "int8")}
    for quant, path in paths.items():
        path.write_bytes(convert(model, quant, scenes[:4]))
    rows = profile_models(list(paths.values()), threads=(1,), runs=3, warmup=1, measure_memory=False, fp16=True)
    assert [(r.model, r.kind) for r in rows] == [(str(paths["fp32"]), "float32"), (str(paths["fp16"]), "float32"),
                                                 (str(paths["int8"]), "int8"), (str(paths["fp16"]), "fp16 run")]


def test_fp16_arithmetic_refuses_an_fp32_export(model_and_scenes, tmp_path):
    # Its unpooling scale, 2**64, is inf in half precision: the masks would be wrong, silently.
    model, _ = model_and_scenes
    path = tmp_path / "m_fp32.tflite"
    path.write_bytes(convert(model, "fp32"))
    with pytest.raises(RuntimeModelError, match="needs an fp16 export"):
        SegmentationRuntime(path, fp16=True)


def test_fp16_is_refused_for_keras_models(tmp_path):
    path = tmp_path / "m.keras"
    with pytest.raises(UserError, match="--fp16 runs a .tflite file"):
        evaluate_path(path, "synthetic", "val", fp16=True)
    with pytest.raises(UserError, match="--fp16 runs a .tflite file"):
        load_predictor(path, fp16=True)
