"""Bad input and faults that once gave tracebacks or went wrong silently: each a one-line error now."""

import errno
import json
import subprocess
import sys
import time

import pytest
from conftest import REPO
from fixtures import tiny_train_args

from navseg_keras.lite.recipe import ConfigError, load_config
from navseg_keras.train import main as train_main


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.mark.slow
def test_a_second_run_into_a_locked_run_dir_fails_at_once_naming_the_holder(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from navseg_keras.training.run_dir import RunLock\n"
        f"with RunLock({str(run)!r}):\n    print('locked', flush=True); time.sleep(60)")],
        cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        started = time.time()
        assert train_main(tiny_train_args(run, tmp_path / "cache", "train.epochs=1")) == 2
        line = _one_line(capsys.readouterr().err)
        assert f"in use by a running training (process {holder.pid} on" in line and time.time() - started < 30
        assert not (run / "log.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    # The holder was killed: its lock is stale, and the next run takes it over.
    assert train_main(tiny_train_args(run, tmp_path / "cache", "train.epochs=1")) == 0
    assert f"taking over the lock left by a run that is no longer running (process {holder.pid}" in \
        capsys.readouterr().out


@pytest.mark.slow
def test_a_full_disk_mid_run_is_one_line_and_the_rerun_resumes(tmp_path, capsys, monkeypatch):
    from navseg_keras.tfkeras import keras

    run, cache = tmp_path / "run", tmp_path / "cache"
    real_save, saves = keras.Model.save, []

    def save(model, path, *args, **kwargs):
        saves.append(path)
        if len(saves) > 1:  # epoch 1 saves last.keras (best.keras is a copy of it); the disk fills in epoch 2
            open(path, "wb").write(b"partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(model, path, *args, **kwargs)

    monkeypatch.setattr(keras.Model, "save", save)
    assert train_main(tiny_train_args(run, cache, "train.epochs=2")) == 2
    line = _one_line(capsys.readouterr().err)
    assert "No space left on device" in line and "run the same command again" in line
    assert not list(run.glob(".*.tmp*")) and json.loads((run / "state.json").read_text())["epoch"] == 1
    monkeypatch.setattr(keras.Model, "save", real_save)
    assert train_main(tiny_train_args(run, cache, "train.epochs=2")) == 0
    assert "resuming" in capsys.readouterr().out


def test_an_empty_config_file_is_refused(tmp_path):
    (tmp_path / "empty.yaml").write_text("# nothing yet\n")
    with pytest.raises(ConfigError, match="empty.yaml is empty"):
        load_config(tmp_path / "empty.yaml")


@pytest.mark.parametrize("value", ["0x0", "0x40"])
def test_sizes_that_yaml_reads_as_hexadecimal_are_named(value):
    with pytest.raises(ConfigError, match=r"data.input_size expects text.*hexadecimal.*quote the value"):
        load_config(None, [f"data.input_size={value}"])


def test_zero_size_is_refused():
    with pytest.raises(ConfigError, match="positive multiples of 8"):
        load_config(None, ["data.input_size=16x0"])


def test_export_refuses_int8_without_calibration_data_and_an_unwritable_out(tmp_path, capsys):
    from navseg_keras.export.__main__ import main as export_main
    from navseg_keras.model.builders import build_navseg

    build_navseg((64, 128, 3), width=64).save(tmp_path / "m.keras")
    assert export_main(["--model", str(tmp_path / "m.keras"), "--out", str(tmp_path / "x"), "--quant", "int8"]) == 2
    assert "int8 export needs --calib-data" in _one_line(capsys.readouterr().err)
    assert export_main(["--model", str(tmp_path / "m.keras"), "--out", "/proc/x", "--quant", "fp32"]) == 2
    assert "--out /proc/x: cannot create the folder" in _one_line(capsys.readouterr().err)


def test_loading_a_folder_as_a_keras_model_is_named(tmp_path):
    from navseg_keras.lite.cli import UserError
    from navseg_keras.model.io import load_keras_model

    with pytest.raises(UserError, match="is a folder; give the .keras file inside it"):
        load_keras_model(tmp_path)
