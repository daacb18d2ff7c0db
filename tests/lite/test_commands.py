"""evaluate, profile and stream on a .tflite file, as a board runs them: no TensorFlow, clear errors."""

import json
import os
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8
from fixtures import command_flags, flag_kind, one_line_error, run_module

from navseg_keras.lite.core.datasets import find_split, validate_split
from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.lite.scoring.scores import evaluate_predictor
from navseg_keras.lite.video.runner import StreamError, open_source, run_stream


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A folder dataset of 4 synthetic scenes at 320x240, another size than the model's 240x176."""
    root = tmp_path_factory.mktemp("synthetic")
    split = find_split(f"synthetic:{root}", "val", synthetic_count=4, synthetic_size=(240, 320))
    return f"folder:{os.path.dirname(os.path.dirname(split.pairs[0][0]))}"






def test_evaluate_scores_at_the_labels_resolution_by_default(synthetic):
    split = validate_split(find_split(synthetic, "val"))
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    at_labels = evaluate_predictor(runtime, split)
    at_input = evaluate_predictor(runtime, split, resolution="input")
    total = np.asarray(at_labels["confusion_matrix"]).sum()
    height, width = runtime.input_size
    assert total == 4 * 240 * 320 and np.asarray(at_input["confusion_matrix"]).sum() == 4 * height * width
    assert at_labels["resolution"] == "each label's own resolution"
    assert 0.0 <= at_labels["scores"]["ground_iou"] <= 1.0


def test_evaluate_command_without_tensorflow(synthetic, tmp_path):
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", synthetic, "--split", "val",
                      "--out", str(tmp_path / "eval"), "--threads", "1")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    assert report["images"] == 4 and "label's own resolution" in (tmp_path / "eval" / "report.md").read_text()


def test_evaluate_command_refuses_broken_models_and_options(synthetic, tmp_path):
    random_bytes = tmp_path / "random.tflite"
    random_bytes.write_bytes(np.random.default_rng(1).bytes(2048))
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(random_bytes), "--data", synthetic),
                    "random.tflite is not a TFLite model")
    cut = tmp_path / "cut.tflite"
    cut.write_bytes(SHIPPED_INT8.read_bytes()[:4000])
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(cut), "--data", synthetic),
                    "cut.tflite could not be loaded by LiteRT")
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", synthetic,
                             "--threads", "0"), "--threads 0")


def test_profile_command_refuses_zero_runs_and_runs_without_tensorflow(tmp_path):
    one_line_error(run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--runs", "0"), "--runs 0")
    result = run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--runs", "3", "--warmup", "1",
                      "--threads", "1", "--no-memory", "--out", str(tmp_path / "p"))
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "p" / "profile.json").read_text())[0]["kind"] == "int8"


def test_profile_times_every_installed_backend_under_load(tmp_path):
    one_line_error(run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--backends", "tvm"),
                    "unknown backend 'tvm'")
    one_line_error(run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--load", "-1"), "--load -1")
    result = run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--runs", "2", "--warmup", "1",
                      "--threads", "1", "--no-memory", "--backends", "installed", "--load", "1",
                      "--out", str(tmp_path / "p"))
    assert result.returncode == 0, result.stderr
    rows = json.loads((tmp_path / "p" / "profile.json").read_text())
    assert rows[0]["kind"] == "int8" and all(r["busy_cores"] == 1 for r in rows)
    try:
        import openvino  # noqa: F401
        assert [r["kind"] for r in rows] == ["int8", "int8 on openvino"]
    except ImportError:
        assert len(rows) == 1


def test_stream_refuses_a_missing_camera_and_unwritable_outputs(tmp_path):
    with pytest.raises(StreamError, match="no camera with index 7"):
        open_source("7")
    one_line_error(run_module("navseg_keras.stream", "--model", str(SHIPPED_INT8), "--source", "7"), "camera")
    frames = [np.zeros((48, 64, 3), np.uint8)]
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    with pytest.raises(StreamError, match="does not exist"):
        run_stream(runtime, frames, output=tmp_path / "no" / "such" / "dir" / "o.mkv")
    with pytest.raises(StreamError, match=r"o\.mp4: write Matroska \(.*o\.mkv\)"):
        run_stream(runtime, frames, output=tmp_path / "o.mp4")
    with pytest.raises(StreamError, match="--freespace .*not writable|does not exist"):
        run_stream(runtime, frames, freespace="/proc/x/fs.jsonl")


def test_bad_frames_of_a_folder_are_named(tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((48, 64, 3), 60 * i, np.uint8))
    (tmp_path / "1.png").write_bytes(b"\x89PNG broken")
    summary = run_stream(SegmentationRuntime(SHIPPED_INT8, num_threads=1), str(tmp_path))
    assert summary["frames_processed"] == 2 and summary["bad_frames"] == [f"{tmp_path / '1.png'}: unreadable image"]


def test_a_killed_stream_leaves_a_playable_video(tmp_path):
    """SIGKILL mid-stream: the Matroska overlay still decodes, up to what the encoder had flushed."""
    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for i in range(400):
        cv2.imwrite(str(frames / f"{i:04d}.png"), rng.integers(0, 255, (176, 240, 3), dtype=np.uint8))
    video, lines = tmp_path / "overlay.mkv", tmp_path / "fs.jsonl"
    process = subprocess.Popen([sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8),
                                "--source", str(frames), "--output", str(video), "--freespace", str(lines),
                                "--threads", "1"], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.time() + 120
    while time.time() < deadline and (not video.exists() or video.stat().st_size < 600_000):
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    written = len(lines.read_text().splitlines())
    assert 0 < written < 400, "the stream finished before it was killed; give it more frames"
    capture = cv2.VideoCapture(str(video))
    decoded = 0
    while capture.read()[0]:
        decoded += 1
    assert decoded > 0 and decoded <= written


def test_ctrl_c_ends_with_the_summary_and_every_processed_frame_written(tmp_path):
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(2000):
        cv2.imwrite(str(frames / f"{i:04d}.png"), np.full((64, 96, 3), i % 255, np.uint8))
    lines = tmp_path / "fs.jsonl"
    process = subprocess.Popen([sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8),
                                "--source", str(frames), "--freespace", str(lines), "--threads", "1",
                                "--summary-json", str(tmp_path / "summary.json")],
                               cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and (not lines.exists() or len(lines.read_text().splitlines()) < 20):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=60)
    assert process.returncode == 130
    processed = int(out.split("processed ")[1].split(",")[0])
    assert 20 <= processed < 2000 and processed == len(lines.read_text().splitlines())


def test_bad_masks_are_named_by_the_mask_and_evaluate_names_its_own_option(tmp_path):
    root = tmp_path / "camvid"
    (root / "val").mkdir(parents=True)
    (root / "valannot").mkdir()
    for i, value in enumerate((3, 20)):  # 20 is no CamVid label
        cv2.imwrite(str(root / "val" / f"f{i}.png"), np.zeros((36, 48, 3), np.uint8))
        cv2.imwrite(str(root / "valannot" / f"f{i}.png"), np.full((36, 48), value, np.uint8))
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", f"camvid:{root}")
    one_line_error(result, f"{root / 'valannot' / 'f1.png'}: label values [20] outside the mapping",
                    "set --skip-bad to skip")
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", f"camvid:{root}",
                      "--skip-bad", "--out", str(tmp_path / "eval"))
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "eval" / "report.json").read_text())["skipped_pairs"] == 1


def test_evaluate_on_several_datasets_prints_a_row_each_and_their_mean(synthetic, tmp_path):
    """Two datasets, the second read with its grouping from a run config: one row each and the mean."""
    second = tmp_path / "indoor"
    for sub in ("images", "masks"):
        (second / "val" / sub).mkdir(parents=True)
    image = np.full((48, 64, 3), 90, np.uint8)
    mask = np.zeros((48, 64), np.uint8)
    mask[30:] = 1
    mask[:, :4] = 255  # void under its grouping; ground under the folder default
    for i in range(3):
        cv2.imwrite(str(second / "val" / "images" / f"s{i}.png"), image)
        cv2.imwrite(str(second / "val" / "masks" / f"s{i}.png"), mask)
    config = tmp_path / "run.yaml"
    config.write_text(f"data:\n  dataset:\n    - spec: folder:{second}\n      name: indoor\n      void_ids: [255]\n")
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", synthetic,
                      "--datasets-from", str(config), "--out", str(tmp_path / "eval"), "--threads", "1")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    assert list(report["datasets"]) == ["folder_320x240_seed1_n4", "indoor"]
    assert report["datasets"]["indoor"]["images"] == 3
    # void pixels are excluded: 3 frames of 48x64 less the 4 void columns
    assert np.asarray(report["datasets"]["indoor"]["confusion_matrix"]).sum() == 3 * 48 * 60
    scores = [r["scores"]["ground_iou"] for r in report["datasets"].values()]
    assert report["mean"]["ground_iou"] == pytest.approx(np.mean(scores))
    assert "mean over datasets" in result.stdout
    # --config reads a recipe over its base: (the loader train uses): the datasets of the base's data
    # section, the split of the recipe's eval: section, each --set applied last
    (tmp_path / "recipe.yaml").write_text("base: run.yaml\neval:\n  split: train\n")
    (second / "train" / "images").mkdir(parents=True)
    (second / "train" / "masks").mkdir()
    for i in range(2):
        cv2.imwrite(str(second / "train" / "images" / f"t{i}.png"), image)
        cv2.imwrite(str(second / "train" / "masks" / f"t{i}.png"), mask)
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--config", str(tmp_path / "recipe.yaml"),
                      "--out", str(tmp_path / "eval2"), "--threads", "1")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "eval2" / "report.json").read_text())
    assert report["split"] == "train" and report["images"] == 2 and report["dataset"] == "indoor"
    result = run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--config", str(tmp_path / "recipe.yaml"),
                      "--set", "eval.split=val", "--split", "train", "--out", str(tmp_path / "eval3"), "--threads", "1")
    assert json.loads((tmp_path / "eval3" / "report.json").read_text())["split"] == "train"  # the flag wins
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", synthetic,
                             "--set", "eval.split=val"), "--set overrides a recipe's keys: give --config NAME too")
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--config",
                             str(tmp_path / "recipe.yaml"), "--set", "eval.resolution=full"),
                    "eval.resolution must be one of label, input, got 'full'")

    one_line_error(run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8)), "give --data")
    one_line_error(run_module("navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", synthetic,
                             "--data", synthetic), "both named 'folder_320x240_seed1_n4'")


def test_one_entry_point_runs_every_command():
    tomllib = pytest.importorskip("tomllib", reason="tomllib is Python 3.11's")
    from navseg_keras.__main__ import COMMANDS

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts.pop("navseg") == "navseg_keras.__main__:main"
    assert {f"navseg-{name}": f"{module}:main" for name, (module, _) in COMMANDS.items()} == scripts
    listed = run_module("navseg_keras", "--help")
    assert listed.returncode == 0 and all(f"  {name} " in listed.stdout for name in COMMANDS)
    one_line_error(run_module("navseg_keras", "streem"), "unknown command 'streem'", "stream")
    one_line_error(run_module("navseg_keras", "stream", "--model", str(SHIPPED_INT8), "--source", "7"),
                    "no camera with index 7")


def test_one_flag_grammar_for_several_models():
    """--model repeated, several after one --model, and --models are the same flag on every command that compares."""
    from navseg_keras.lite.cli import ArgumentParser, add_models_flag

    parser = ArgumentParser(prog="p")
    add_models_flag(parser)
    for argv in (["--model", "a", "--model", "b"], ["--model", "a", "b"], ["--models", "a", "b"]):
        assert parser.parse_args(argv).models == ["a", "b"]
    for module in ("navseg_keras.profile", "navseg_keras.robustness"):
        shown = run_module(module, "--help")
        assert shown.returncode == 0 and "--model MODEL [MODEL ...]" in shown.stdout, shown.stdout


def test_stream_takes_one_source_a_video_or_a_live_topic():
    for extra in ([], ["--source", "x.mkv", "--ros2", "zenoh"]):
        one_line_error(run_module("navseg_keras.stream", "--model", str(SHIPPED_INT8), *extra),
                        "give one of --source", "or --ros2 zenoh")


def test_every_command_names_itself_as_navseg_command_in_its_usage_and_errors(capsys):
    import importlib

    from navseg_keras.__main__ import COMMANDS

    for name, (module, _) in COMMANDS.items():
        try:
            importlib.import_module(module)
        except ImportError:  # a command of the TensorFlow half, in the TensorFlow-free venv
            continue
        with pytest.raises(SystemExit):
            importlib.import_module(module).main(["--no-such-flag"])
        err = capsys.readouterr().err
        assert f"(see navseg {name}" in err and "python -m" not in err, (name, err[-300:])


# A flag that may differ from its meaning elsewhere, and why; anything else with two types fails below.
FLAG_EXCEPTIONS = {}  # none left: profile takes --threads N like every command, and --thread-counts 1,2


def test_every_flag_has_help_and_one_type_across_commands():
    types = {}
    for where, action in command_flags():
        assert action.help, f"navseg {where} {'/'.join(action.option_strings)} has no help"
        flag = action.option_strings[0]  # its name: an old name kept as an alias is not checked
        if (flag, where.split()[0]) not in FLAG_EXCEPTIONS:
            types.setdefault(flag, {}).setdefault(flag_kind(action), []).append(where)
    twice = {flag: kinds for flag, kinds in types.items() if len(kinds) > 1}
    assert not twice, f"flags with two types: {twice}"


def test_out_names_a_folder_and_output_a_file_on_every_command():
    """One meaning each: --out is a folder wherever it is a flag's name (its help says so), --output a file
    (an old name kept as an alias is not checked)."""
    for where, action in command_flags():
        name = action.option_strings[0] if action.option_strings else None
        if name == "--out":
            assert "folder" in action.help, f"navseg {where} --out: {action.help!r} (--out names folders; a file "
            "is --output)"
        if name == "--output":
            assert "folder" not in action.help.split("(")[0], f"navseg {where} --output: {action.help!r}"


def test_stream_config_streams_the_file_the_recipes_export_wrote(tmp_path):
    """``navseg stream --config RECIPE``: the recipe's run's int8 export, by the recipe's name alone."""
    recipe = tmp_path / "recipe.yaml"
    run = tmp_path / "run"
    recipe.write_text(f"base: camvid_navseg\ntrain:\n  run_dir: {run}\n")
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(3):
        cv2.imwrite(str(frames / f"{i}.png"), np.full((64, 96, 3), 40 * i, np.uint8))
    missing = run_module("navseg_keras.stream", "--config", str(recipe), "--source", str(frames))
    one_line_error(missing, f"{run / 'tflite' / 'best_int8.tflite'} does not exist")
    assert f"navseg export --config {recipe}" in missing.stderr
    (run / "tflite").mkdir(parents=True)
    (run / "tflite" / "best_int8.tflite").write_bytes(SHIPPED_INT8.read_bytes())
    summary = tmp_path / "summary.json"
    result = run_module("navseg_keras.stream", "--config", str(recipe), "--source", str(frames), "--threads", "1",
                        "--summary-json", str(summary))
    assert result.returncode == 0, result.stderr
    assert json.loads(summary.read_text())["frames_processed"] == 3
    one_line_error(run_module("navseg_keras.stream", "--source", str(frames)), "--model is required")


def test_profile_takes_one_thread_count_or_several_by_their_own_flags(tmp_path):
    """--threads is one count on every command; profile's sweep is --thread-counts, and the old list form
    is refused in one line that names the new flag."""
    one_line_error(run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--threads", "1,2"),
                   "--threads", "--thread-counts 1,2")
    out = tmp_path / "p"
    result = run_module("navseg_keras.profile", "--models", str(SHIPPED_INT8), "--threads", "1", "--runs", "2",
                        "--warmup", "0", "--no-memory", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert {row["threads"] for row in json.loads((out / "profile.json").read_text())} == {1}
