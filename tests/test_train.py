"""The training entry point end to end: run files, resume after SIGKILL, transfer, errors."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import REPO
from fixtures import tiny_train_args

from navseg_keras.train import main

_args = tiny_train_args


def _csv_epochs(path):
    with open(path, newline="") as handle:
        return [int(row["epoch"]) for row in csv.DictReader(handle)]


def test_training_writes_the_run_folder(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(_args(run, tmp_path / "cache", "train.epochs=2")) == 0
    for name in ("config.yaml", "best.keras", "last.keras", "log.csv", "metrics.json", "state.json"):
        assert (run / name).exists(), name
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["val"]) >= {"recall", "precision", "accuracy", "ground_iou", "mean_iou"}
    assert metrics["epochs"] == 2 and _csv_epochs(run / "log.csv") == [0, 1]
    # Running the finished command again trains nothing and keeps the log.
    assert main(_args(run, tmp_path / "cache", "train.epochs=2")) == 0
    assert _csv_epochs(run / "log.csv") == [0, 1]


@pytest.mark.slow
def test_more_epochs_extend_a_finished_run_and_stretch_its_schedule(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(_args(run, tmp_path / "cache", "train.epochs=2")) == 0
    # Extending the epochs continues the same run, its cosine schedule stretched to the new
    # length (16 pairs / batch 4 = 4 steps an epoch) instead of staying at its floor.
    capsys.readouterr()
    assert main(_args(run, tmp_path / "cache", "train.epochs=3")) == 0
    assert _csv_epochs(run / "log.csv") == [0, 1, 2]
    assert "learning-rate schedule stretched from 8 to 12 steps" in capsys.readouterr().out
    from navseg_keras.training.run_dir import load_checkpoint

    saved = load_checkpoint(run / "last.keras").optimizer.get_config()["learning_rate"]
    assert saved["config"]["decay_steps"] == 12


@pytest.mark.slow
def test_resume_after_sigkill(tmp_path):
    run, cache = tmp_path / "run", tmp_path / "cache"
    command = [sys.executable, "-m", "navseg_keras.train", *_args(run, cache, "train.epochs=6")]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline:
        state = run / "state.json"
        if state.exists() and json.loads(state.read_text())["epoch"] >= 2:
            break
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed_at = json.loads((run / "state.json").read_text())["epoch"]
    assert 2 <= killed_at < 6, "the run must be killed mid-training"
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"resuming {run} after epoch {killed_at}" in result.stdout
    assert _csv_epochs(run / "log.csv") == list(range(6))


def test_transfer_learning_reports_mismatches(tmp_path):
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.training.transfer import transfer_weights

    source = build_navseg((64, 128, 3), width=64, num_classes=3)
    source.save(tmp_path / "source.keras")
    target = build_navseg((64, 128, 3), width=64)
    copied, mismatched, missing = transfer_weights(target, tmp_path / "source.keras")
    assert mismatched == ["fullconv"] and not missing
    assert "stage3_block05" in copied
    np.testing.assert_array_equal(target.get_layer("stage3_block05").get_weights()[0],
                                  source.get_layer("stage3_block05").get_weights()[0])


@pytest.mark.slow
def test_finetune_from_keeps_a_pruned_layout_at_another_size(tmp_path, capsys):
    """A pruned model's channel map is layout, not weights: init_from into model.* would lose it."""
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.training.filter_pruning import apply_plan, make_plan
    from navseg_keras.training.transfer import model_at_size, transfer_weights

    wide = build_navseg((64, 128, 3), width=128)
    plan = make_plan(wide, method="random", seed=1)  # kept stream channels are not 0..63: a channel map
    pruned = apply_plan(wide, plan)
    assert pruned.get_layer("stage3_block00").shortcut_map is not None
    pruned.save(tmp_path / "pruned.keras")
    resized = model_at_size(tmp_path / "pruned.keras", (32, 64))
    assert resized.input_shape == (None, 32, 64, 3)
    assert resized.get_layer("stage3_block00").shortcut_map == pruned.get_layer("stage3_block00").shortcut_map
    for got, want in zip(resized.get_weights(), pruned.get_weights(), strict=True):
        np.testing.assert_array_equal(got, want)
    target = build_navseg((64, 128, 3), width=64)
    _, mismatched, _ = transfer_weights(target, tmp_path / "pruned.keras")
    assert "stage3_block00" in mismatched  # init_from names what it cannot carry over
    run = tmp_path / "run"
    assert main(_args(run, tmp_path / "cache", "data.input_size=64x32", f"train.finetune_from={tmp_path / 'pruned.keras'}",
                      "model.width=128")) == 0
    assert "fine-tuning" in capsys.readouterr().out
    tuned = load_keras_model(run / "best.keras")
    assert tuned.count_params() == pruned.count_params()
    assert tuned.get_layer("stage3_block00").shortcut_map == pruned.get_layer("stage3_block00").shortcut_map


def test_nan_epoch_keeps_the_last_good_checkpoint(tmp_path):
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.training.run_dir import make_run_state_callback

    model = build_navseg((64, 128, 3), width=64)
    callback = make_run_state_callback(tmp_path, "train", None)
    callback.set_model(model)
    callback.on_epoch_end(0, {"loss": 0.5, "val_ground_iou": 0.4})
    before = (tmp_path / "last.keras").stat().st_mtime_ns
    callback.on_epoch_end(1, {"loss": float("nan"), "val_ground_iou": 0.0})
    assert model.stop_training and callback.nan_epoch == 1
    assert (tmp_path / "last.keras").stat().st_mtime_ns == before
    assert json.loads((tmp_path / "state.json").read_text())["epoch"] == 1


def test_user_errors_are_one_line(tmp_path, capsys):
    assert main(["--set", "train.epochz=3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean train.'epochs'" in err
    assert main(["--config", str(tmp_path / "missing.yaml")]) == 2
    assert "config file not found" in capsys.readouterr().err
    assert main(_args(tmp_path / "r", tmp_path / "c", "data.dataset=camvid:/nonexistent")) == 2
    assert "not found: /nonexistent" in capsys.readouterr().err


def test_unwritable_run_dir_is_reported_before_training(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(_args(blocker / "run", tmp_path / "c", "train.epochs=1")) == 2
    assert "cannot be written" in capsys.readouterr().err


def test_freeze_fixes_the_named_layers_and_refuses_a_prefix_that_names_none():
    from navseg_keras.lite.core.errors import UserError
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.training.fit import freeze_layers

    model = build_navseg((64, 128, 3), width=64)
    trainable_before = sum(int(np.prod(w.shape)) for w in model.trainable_weights)
    frozen = freeze_layers(model, ["initial", "stage2"])
    assert frozen[0] == "initial" and all(n == "initial" or n.startswith("stage2") for n in frozen) and len(frozen) == 6
    assert all(not model.get_layer(n).trainable for n in frozen) and model.get_layer("stage3_block00").trainable
    assert 0 < sum(int(np.prod(w.shape)) for w in model.trainable_weights) < trainable_before
    with pytest.raises(UserError, match="stage9 names no layer of .*its layers: image, initial, stage2_block00"):
        freeze_layers(model, ["stage9"])
