"""Reliability: kill and resume, same seed twice, bad run folders, NaN, unsafe and corrupt files."""

import json
import os
import signal
import subprocess
import sys
import time
from collections import namedtuple

import numpy as np
import pytest
from conftest import REPO
from fixtures import tiny_train_args

from navseg_keras.train import main

_args = tiny_train_args
RUN_TO_RUN = 0.002  # two runs of one seed: CPU kernels may sum in another order, not a point of IoU apart


def _val(run):
    return json.loads((run / "metrics.json").read_text())["val"]


@pytest.mark.slow
def test_killed_and_resumed_run_matches_an_uninterrupted_one(tmp_path):
    """Data order and augmentation depend on (seed, epoch, position) only, and last.keras holds
    the weights, the optimizer state and the dropout seed state, so the resumed run continues on
    the same trajectory. CPU kernels may sum in a different order run to run, so the scores are
    compared within RUN_TO_RUN rather than bit for bit."""
    cache = tmp_path / "cache"
    assert main(_args(tmp_path / "straight", cache, "train.epochs=4")) == 0
    command = [sys.executable, "-m", "navseg_keras.train", *_args(tmp_path / "killed", cache, "train.epochs=4")]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = tmp_path / "killed" / "state.json"
    deadline = time.time() + 300
    while time.time() < deadline and not (state.exists() and json.loads(state.read_text())["epoch"] >= 2):
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, timeout=300).returncode == 0
    straight, resumed = _val(tmp_path / "straight"), _val(tmp_path / "killed")
    for key in ("ground_iou", "accuracy"):
        assert abs(straight[key] - resumed[key]) < RUN_TO_RUN, (key, straight[key], resumed[key])


@pytest.mark.slow
def test_same_seed_gives_the_same_metrics(tmp_path):
    cache = tmp_path / "cache"
    assert main(_args(tmp_path / "a", cache, "train.epochs=2")) == 0
    assert main(_args(tmp_path / "b", cache, "train.epochs=2")) == 0
    a, b = _val(tmp_path / "a"), _val(tmp_path / "b")
    for key in a:
        assert abs(a[key] - b[key]) < RUN_TO_RUN, (key, a[key], b[key])


def test_full_disk_is_reported_before_training(tmp_path, capsys, monkeypatch):
    import shutil

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 10**6, 10**6))
    assert main(_args(tmp_path / "run", tmp_path / "cache", "train.epochs=1")) == 2
    err = capsys.readouterr().err
    assert "has only 1 MB free" in err and not (tmp_path / "run" / "last.keras").exists()


@pytest.mark.slow
def test_nan_loss_stops_training_with_a_clear_message(tmp_path, capsys):
    # A learning rate of 1e30 drives the weights to infinity within the first epoch.
    assert main(_args(tmp_path / "run", tmp_path / "cache", "train.epochs=3", "train.learning_rate=1e30",
                      "train.lr_schedule=constant")) == 2
    err = capsys.readouterr().err
    assert "NaN or infinite" in err and err.strip().count("\n") == 0


def test_unsafe_keras_file_is_refused(tmp_path):
    from navseg_keras.lite.cli import UserError
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.tfkeras import keras

    inputs = keras.Input((4, 4, 3))
    model = keras.Model(inputs, keras.layers.Lambda(lambda x: x * 2)(inputs))
    model.save(tmp_path / "lambda.keras")
    with pytest.raises(UserError, match="safe mode refuses"):
        load_keras_model(tmp_path / "lambda.keras")


def test_truncated_files_are_named(tmp_path):
    from navseg_keras.lite.cli import UserError
    from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.model.io import load_keras_model

    build_navseg((64, 128, 3), width=64).save(tmp_path / "m.keras")
    data = (tmp_path / "m.keras").read_bytes()
    (tmp_path / "cut.keras").write_bytes(data[: len(data) // 2])
    with pytest.raises(UserError, match="cut.keras"):
        load_keras_model(tmp_path / "cut.keras")
    (tmp_path / "cut.tflite").write_bytes(b"\x1c\x00\x00\x00TFL3" + bytes(50))
    with pytest.raises(RuntimeModelError, match="cut.tflite"):
        SegmentationRuntime(tmp_path / "cut.tflite")


def test_corrupt_video_frames_are_counted(tmp_path):
    from navseg_keras.export import convert
    from navseg_keras.lite.video.runner import run_stream
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.model_files import load_predictor

    path = tmp_path / "m.tflite"
    path.write_bytes(convert(build_navseg((64, 128, 3), width=64), "fp32"))
    frames = [np.zeros((64, 128, 3), np.uint8), "not a frame", None, np.zeros((64, 128, 3), np.uint8)]
    summary = run_stream(load_predictor(path), frames)
    assert summary["bad_frames_skipped"] == 2 and summary["frames_processed"] == 2
