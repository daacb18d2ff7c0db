"""Bad input, round four: the five patterns that recurred, each tested the way a user meets it.

1. a write that fails loses no finished work and prints no traceback;
2. a reader accepts only what the next reader takes (masks, text encodings, JSON shapes);
3. nothing to do is an error, not a success;
4. two inputs never collapse into one;
5. a value past a physical limit is refused at parse time, the limit in the message.
"""

import errno
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import SHIPPED_INT8
from fixtures import folder_dataset, write_png

from navseg_keras.lite.core.datasets import (
    IMAGE_SUFFIXES,
    MASK_SUFFIXES,
    DatasetError,
    find_split,
    validate_split,
)
from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.runtime.backends import available_cores


def write_image(path, array_bgr):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), array_bgr)


def one_error_line(capsys, code):
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = [line for line in captured.err.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return captured.out, lines[0]


def disk_full_for(suffix, monkeypatch):
    """Path.write_bytes fails with ENOSPC for files ending in ``suffix``, as on a full disk."""
    real = Path.write_bytes

    def write_bytes(self, data):
        if self.name.endswith(suffix):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", write_bytes)


# 1. a failed write

def test_evaluate_on_a_full_disk_prints_the_scores_then_one_line(tmp_path, monkeypatch, capsys):
    from navseg_keras.evaluate import main

    folder_dataset(tmp_path / "data", count=2)
    disk_full_for(".json", monkeypatch)
    code = main(["--model", str(SHIPPED_INT8), "--data", f"folder:{tmp_path / 'data'}", "--out", str(tmp_path / "out"),
                 "--threads", "1"])
    out, line = one_error_line(capsys, code)
    assert "| data | recall | precision |" in out  # the scores, printed before the failed write
    assert "the disk is full" in line and "free there" in line and "scores are printed above" in line
    assert not list((tmp_path / "out").glob("*.json"))


def test_export_on_a_full_disk_is_one_line_and_replaces_nothing(tmp_path, monkeypatch, capsys):
    from navseg_keras.export.__main__ import main
    from navseg_keras.model.builders import build_navseg

    model = build_navseg((32, 64, 3), width=64)
    model.save(tmp_path / "m.keras")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "m_fp32.tflite").write_text("the good file of an earlier export")
    disk_full_for(".tflite", monkeypatch)
    code = main(["--model", str(tmp_path / "m.keras"), "--out", str(tmp_path / "out"), "--quant", "fp32",
                 "--verify-n", "2"])
    _, line = one_error_line(capsys, code)
    assert f"cannot write {tmp_path / 'out' / 'm_fp32.tflite'}: the disk is full" in line
    assert (tmp_path / "out" / "m_fp32.tflite").read_text() == "the good file of an earlier export"


# 2. a reader that accepts what the next one refuses

@pytest.mark.parametrize("image_suffix", IMAGE_SUFFIXES)
def test_every_pair_validation_accepts_is_read_by_the_training_pipeline(tmp_path, image_suffix):
    from navseg_keras.data.pipeline import eval_dataset

    for i in range(2):
        image, mask = generate_scene(40 + i, 32, 48)
        write_image(tmp_path / "train" / "images" / f"f{i}{image_suffix}", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        write_png(tmp_path / "train" / "masks" / f"f{i}{MASK_SUFFIXES[0]}", mask * 255)
    split = validate_split(find_split(f"folder:{tmp_path}", "train"))
    images, labels = next(iter(eval_dataset(split, (32, 48), 2, cache=False).as_numpy_iterator()))
    assert images.shape == (2, 32, 48, 3) and set(np.unique(labels)) <= {0, 1}


@pytest.mark.parametrize("mask_suffix", [s for s in IMAGE_SUFFIXES if s not in MASK_SUFFIXES])
def test_a_mask_format_training_cannot_decode_is_refused_by_validation(tmp_path, mask_suffix):
    image, mask = generate_scene(3, 32, 48)
    write_png(tmp_path / "train" / "images" / "f0.png", image)
    write_image(tmp_path / "train" / "masks" / f"f0{mask_suffix}", mask * 255)
    with pytest.raises(DatasetError, match=rf"f0\{mask_suffix}: a \{mask_suffix} mask, which training cannot decode"):
        validate_split(find_split(f"folder:{tmp_path}", "train"))


def test_a_latin1_config_is_one_line_with_the_byte(tmp_path, capsys):
    from navseg_keras.train import main

    config = tmp_path / "latin1.yaml"
    config.write_bytes("# réglages du chantier\ntrain: {epochs: 1}\n".encode("latin-1"))
    code = main(["--config", str(config)])
    _, line = one_error_line(capsys, code)
    assert f"{config}: not UTF-8 text (byte 3 is 0xe9); save it as UTF-8" in line


@pytest.mark.parametrize("document, fragment", [
    ([1, 2], "expected an object {...} at the top, got list"),
    ({"severities": [1], "results": {"m": {"clean": {"ground_iou": 0.9}, "corruptions": {"fog": {"1": {
        "ground_iou": 0.8}}}}}}, "(no 'command')"),
    ({"command": "x", "severities": [1], "results": {"m": {"clean": {"ground_iou": 2}, "corruptions": {}}}},
     "ground_iou 2 is not a score"),
])
def test_robustness_from_a_json_it_did_not_write_is_one_line(tmp_path, capsys, document, fragment):
    from navseg_keras.robustness import main

    path = tmp_path / "robustness.json"
    path.write_text(json.dumps(document))
    code = main(["--from-json", str(path), "--out", str(tmp_path / "out")])
    _, line = one_error_line(capsys, code)
    assert f"--from-json {path}" in line and fragment in line


# 3. nothing to do

def test_a_video_with_no_decodable_frame_is_an_error(tmp_path, capsys):
    from navseg_keras.stream import main

    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(3):
        (frames / f"{i}.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    code = main(["--model", str(SHIPPED_INT8), "--source", str(frames), "--threads", "1", "--backend", "litert"])
    out, line = one_error_line(capsys, code)
    assert "none of its 3 frames decoded" in line and "unreadable image" in line


def test_an_empty_run_dir_is_refused(tmp_path, monkeypatch, capsys):
    from navseg_keras.train import main

    monkeypatch.chdir(tmp_path)
    code = main(["--set", "train.run_dir=", "--set", "train.epochs=1"])
    _, line = one_error_line(capsys, code)
    assert "train.run_dir is empty" in line
    assert not list(tmp_path.iterdir())


# 4. two inputs, one name

def test_robustness_keeps_two_models_of_one_file_name(tmp_path):
    from navseg_keras.robustness import _names

    a, b = tmp_path / "a" / "x" / "m.tflite", tmp_path / "b" / "x" / "m.tflite"
    assert _names([str(a), str(b), str(tmp_path / "n.tflite")]) == ["a/x/m", "b/x/m", "n"]
    from navseg_keras.lite.core.errors import UserError

    with pytest.raises(UserError, match="given twice"):
        _names([str(a), str(tmp_path / "a" / "x" / ".." / "x" / "m.tflite")])


# 5. a value past its physical limit

@pytest.mark.parametrize("command", ["evaluate", "stream"])
def test_threads_past_the_cores_are_refused_before_any_work(tmp_path, capsys, command):
    import importlib

    main = importlib.import_module(f"navseg_keras.{command}").main
    where = ["--data", f"folder:{tmp_path}"] if command == "evaluate" else ["--source", str(tmp_path)]
    code = main(["--model", str(SHIPPED_INT8), *where, "--threads", "100000"])
    _, line = one_error_line(capsys, code)
    cores = available_cores()
    assert f"--threads 100000: this process may use {cores} cores; give 1 to {cores}" in line


def test_an_input_size_past_memory_is_refused_with_the_limit():
    from navseg_keras.lite.core.errors import UserError
    from navseg_keras.lite.core.sizes import MAX_SIDE, parse_size

    assert parse_size(f"{MAX_SIDE}x256") == (256, MAX_SIDE)
    with pytest.raises(UserError, match=f"--input-size 80000x80000: at most {MAX_SIDE} pixels a side"):
        parse_size("80000x80000")


def test_a_bag_whose_output_disk_fills_is_one_line_and_keeps_its_segments(tmp_path, monkeypatch):
    from navseg_keras.lite.ros import rosbag
    from navseg_keras.lite.ros.bagrun import run_bag
    from navseg_keras.lite.ros.rosbag import BagError, write_image_bag
    from navseg_keras.lite.runtime import SegmentationRuntime

    frames = [cv2.cvtColor(generate_scene(i, 60, 80)[0], cv2.COLOR_RGB2BGR) for i in range(6)]
    write_image_bag(tmp_path / "in", frames)
    real = rosbag.SegmentedBagWriter.end_segment
    ended = []

    def end_segment(self):
        if ended:
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path / "x.mcap"))
        ended.append(1)
        return real(self)

    monkeypatch.setattr(rosbag.SegmentedBagWriter, "end_segment", end_segment)
    with pytest.raises(BagError, match=r"the disk is full .* holds every segment finished before it"):
        run_bag(SegmentationRuntime(SHIPPED_INT8, num_threads=1), tmp_path / "in", "/camera/image_raw",
                tmp_path / "out", segment_frames=2)
    assert (tmp_path / "out" / "metadata.yaml").is_file()
