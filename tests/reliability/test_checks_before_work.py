"""Checks before work, atomic writes, one way to read images, true counts, damaged run state.

The patterns of docs/guides/reliability.md's "Checked before any work": each command refuses an output
it cannot write before it starts, writes through a temporary name, decodes images one way, and
says what it did.
"""

import json
import os
import shutil

import cv2
import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8
from fixtures import folder_dataset, one_line_error, run_module, tiny_train_args, write_png

from navseg_keras.lite.core.datasets import DatasetError, find_split, read_labels, read_rgb, validate_split
from navseg_keras.lite.core.outputs import (
    OutputError,
    atomic_target,
    check_output_dir,
    check_output_file,
    write_text_atomic,
)

# -- 2. every output path is checked before the work starts ------------------------------------

def test_output_checks_name_the_path_and_the_fault(tmp_path):
    a_file = tmp_path / "report.md"
    a_file.write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        check_output_dir(a_file, "--out")
    with pytest.raises(OutputError, match="is a folder; give a file name inside it"):
        check_output_file(tmp_path, "--summary-json", (".json",))
    with pytest.raises(OutputError, match="the folder .*missing does not exist"):
        check_output_file(tmp_path / "missing" / "s.json", "--summary-json")
    with pytest.raises(OutputError, match="expected a .keras file"):
        check_output_file(tmp_path / "pruned.h5", "--out", (".keras",))
    with pytest.raises(OutputError, match="is a file, not a folder"):
        check_output_file(a_file / "inner.json", "--json")
    assert check_output_dir(tmp_path / "new" / "deeper", "--out").is_dir()


@pytest.mark.parametrize("args, fragments", [
    (["navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", "synthetic", "--out", "{file}"],
     ["--out", "is a file, not a folder"]),
    (["navseg_keras.evaluate", "--model", str(SHIPPED_INT8), "--data", "synthetic", "--save-overlays", "{file}"],
     ["--save-overlays", "is a file"]),
    (["navseg_keras.stream", "--model", str(SHIPPED_INT8), "--source", "{tmp}", "--summary-json", "{tmp}"],
     ["--summary-json", "is a folder"]),
    (["navseg_keras.stream", "--model", str(SHIPPED_INT8), "--source", "{tmp}", "--summary-json", "{tmp}/s.txt"],
     ["--summary-json", "expected a .json file"]),
    (["navseg_keras.stream", "--model", str(SHIPPED_INT8), "--source", "{tmp}", "--freespace", "{tmp}/no/f.jsonl"],
     ["--freespace", "does not exist"]),
    (["navseg_keras.summary", "--json", "{tmp}/missing/rows.json"], ["--summary-json", "does not exist"]),
    (["navseg_keras.profile", "--models", str(SHIPPED_INT8), "--runs", "1", "--out", "{file}"],
     ["--out", "is a file"]),
    (["navseg_keras.robustness", "--model", str(SHIPPED_INT8), "--data", "synthetic", "--out", "{file}"],
     ["--out", "is a file"]),
    (["navseg_keras.prune", "apply", "--model", "{tmp}/m.keras", "--output", "{tmp}/pruned.h5"],
     ["--output", "expected a .keras file"]),
    (["navseg_keras.prune", "analyze", "--model", "{tmp}/m.keras", "--out", "{file}"], ["--out", "is a file"]),
])
def test_every_command_refuses_an_unwritable_output_before_working(tmp_path, args, fragments):
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    args = [a.format(file=a_file, tmp=tmp_path) for a in args]
    one_line_error(run_module(*args), *fragments)


def test_export_refuses_an_out_that_is_a_file_before_converting(tmp_path):
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    one_line_error(run_module("navseg_keras.export", "--model", str(REPO / "saved_models" / "navseg_pruned.keras"),
                       "--out", str(a_file), "--quant", "fp32"), "--out", "is a file")


# -- 3. writes are atomic ---------------------------------------------------------------------

def test_a_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "report.json"
    target.write_text('{"good": true}')
    with pytest.raises(RuntimeError), atomic_target(target) as tmp:
        tmp.write_text('{"half')
        raise RuntimeError("killed mid-write")
    assert target.read_text() == '{"good": true}' and os.listdir(tmp_path) == ["report.json"]
    write_text_atomic(target, '{"new": 1}')
    assert json.loads(target.read_text()) == {"new": 1} and os.listdir(tmp_path) == ["report.json"]


@pytest.mark.slow
def test_a_verified_export_is_not_replaced_by_one_that_fails_verification(tmp_path):
    from conftest import random_navseg64

    from navseg_keras.export.convert import ExportError
    from navseg_keras.export.exporter import export_model

    model_path = tmp_path / "m.keras"
    random_navseg64((32, 64)).save(model_path)
    out = tmp_path / "out"
    export_model(model_path, out, ("fp32",), calib_spec=f"synthetic:{tmp_path / 's'}", verify_n=2)
    good = (out / "m_fp32.tflite").read_bytes()
    with pytest.raises(ExportError, match="was not written or replaced"):
        export_model(model_path, out, ("fp32",), calib_spec=f"synthetic:{tmp_path / 's'}", verify_n=2,
                     min_agreement=1.01)
    assert (out / "m_fp32.tflite").read_bytes() == good
    assert not [p for p in os.listdir(out) if ".tmp" in p]


# -- 4. images are read one way everywhere ------------------------------------------------------

def _exif_rotated_jpeg(path, image):
    """A JPEG whose EXIF says 'rotate 90 degrees' (orientation 6)."""
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    data = data.tobytes()
    exif = (b"Exif\x00\x00" + b"II*\x00\x08\x00\x00\x00" + b"\x01\x00"
            + b"\x12\x01\x03\x00\x01\x00\x00\x00\x06\x00\x00\x00" + b"\x00\x00\x00\x00")
    app1 = b"\xff\xe1" + (len(exif) + 2).to_bytes(2, "big") + exif
    path.write_bytes(data[:2] + app1 + data[2:])
    return path


def test_training_decodes_the_pixels_evaluation_and_the_stream_decode(tmp_path):
    """PNG, JPEG (TensorFlow's default DCT differs from OpenCV's by up to 14 levels), BMP, a JPEG
    mask and an EXIF-rotated JPEG: the tf.data loader gives exactly read_rgb / read_labels."""
    from navseg_keras.data.pipeline import make_loader

    rng = np.random.default_rng(0)
    image = (rng.random((24, 40, 3)) * 255).astype(np.uint8)
    image = cv2.GaussianBlur(image, (5, 5), 0)
    mask = np.zeros((24, 40), np.uint8)
    mask[12:] = 1
    root = tmp_path / "site"
    for i, suffix in enumerate((".png", ".jpg", ".bmp")):
        write_png(root / "images" / f"a{i}{suffix}", image)
        write_png(root / "masks" / f"a{i}.png", mask)
    _exif_rotated_jpeg(root / "images" / "rotated.jpg", image)
    write_png(root / "masks" / "rotated.png", mask)
    split = validate_split(find_split(f"folder:{root}", "train"))
    load = make_loader(split, (24, 40))
    for image_path, mask_path in split.pairs:
        expected = read_rgb(image_path)
        assert expected.shape == (24, 40, 3), image_path  # EXIF orientation ignored, as TensorFlow ignores it
        got, labels = (t.numpy() for t in load(image_path, mask_path))
        np.testing.assert_array_equal(np.round(got * 255).astype(np.uint8), expected, err_msg=image_path)
        np.testing.assert_array_equal(labels, read_labels(mask_path, split))
    # a JPEG mask that passes validation loads in training too
    cv2.imwrite(str(root / "masks" / "a0.png"), mask)
    os.replace(root / "masks" / "a0.png", root / "masks" / "a0.jpg")
    cv2.imwrite(str(root / "masks" / "a0.jpg"), mask * 255, [cv2.IMWRITE_JPEG_QUALITY, 100])
    split = validate_split(find_split(f"folder:{root}", "train"), skip_bad=True)
    pair = next(p for p in split.pairs if p[1].endswith("a0.jpg"))
    np.testing.assert_array_equal(load(*pair)[1].numpy(), read_labels(pair[1], split))


def test_two_images_with_one_stem_are_refused(tmp_path):
    root = folder_dataset(tmp_path / "d", count=2, splits=("train",))
    write_png(root / "train" / "images" / "f000.jpg", np.zeros((64, 128, 3), np.uint8))
    with pytest.raises(DatasetError, match="f000.jpg share the stem 'f000'|f000.png share the stem 'f000'"):
        find_split(f"folder:{root}", "train")


# -- 5. counts the user reads are true -----------------------------------------------------------

def test_the_stream_resizes_frames_of_another_size_counts_them_and_replaces_old_outputs(tmp_path):
    from navseg_keras.lite.runtime import SegmentationRuntime
    from navseg_keras.lite.video.runner import StreamError, run_stream

    frames = tmp_path / "frames"
    for i, (h, w) in enumerate([(120, 160), (120, 160), (90, 200)]):
        write_png(frames / f"{i:03d}.png", np.full((h, w, 3), 60 * i, np.uint8))
    freespace = tmp_path / "free.jsonl"
    freespace.write_text("a line of an earlier run\n")
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    video = tmp_path / "out.mkv"
    summary = run_stream(runtime, str(frames), output=str(video), freespace=str(freespace))
    assert summary["frames_written"] == 3 and summary["frames_resized"] == 1
    capture = cv2.VideoCapture(str(video))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    lines = freespace.read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(line)["frame"] == i for i, line in enumerate(lines))
    empty = tmp_path / "empty.mkv"
    cv2.VideoWriter(str(empty), cv2.VideoWriter_fourcc(*"mp4v"), 25, (64, 32)).release()  # opens, holds no frame
    with pytest.raises(StreamError, match="yielded no frames|cannot open it as a video"):
        run_stream(runtime, str(empty))
    with pytest.raises(StreamError, match="--max-frames 0: give at least 1"):
        run_stream(runtime, str(frames), max_frames=0)
    masks = tmp_path / "masks"
    run_stream(runtime, str(frames), masks_dir=str(masks))
    with pytest.raises(StreamError, match="holds 3 masks of an earlier run"):
        run_stream(runtime, str(frames), masks_dir=str(masks))


# -- 7. resume survives damaged run state ---------------------------------------------------------

@pytest.fixture(scope="module")
def one_epoch_run(tmp_path_factory):
    """A finished one-epoch tiny run, trained once and copied by each test that damages it."""
    from navseg_keras.train import main

    root = tmp_path_factory.mktemp("one_epoch")
    assert main(tiny_train_args(root / "run", root / "cache", "train.epochs=1")) == 0
    return root / "run"


@pytest.mark.slow
@pytest.mark.parametrize("content, fragment", [
    ('{"epoch": 2, "pha', "is damaged"),
    ('{"epoch": "two", "phase": "train", "best": null}', "unexpected content"),
    ("", "is damaged"),
])
def test_a_damaged_state_file_says_how_to_recover(one_epoch_run, tmp_path, capsys, content, fragment):
    from navseg_keras.train import main

    run = tmp_path / "run"
    shutil.copytree(one_epoch_run, run)
    args = tiny_train_args(run, one_epoch_run.parent / "cache", "train.epochs=1")
    (run / "state.json").write_text(content)
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and fragment in err and '"phase": "train"' in err and "log.csv records 1" in err


@pytest.mark.slow
def test_a_damaged_log_is_kept_aside_and_the_run_resumes(one_epoch_run, tmp_path, capsys):
    from navseg_keras.train import main

    run = tmp_path / "run"
    shutil.copytree(one_epoch_run, run)
    (run / "log.csv").write_bytes(b"epoch,loss\n\xff\xfe garbage,,\n")
    assert main(tiny_train_args(run, one_epoch_run.parent / "cache", "train.epochs=2")) == 0
    assert (run / "log.csv.damaged").read_bytes().startswith(b"epoch,loss")
    assert "moved it to" in capsys.readouterr().out
    assert json.loads((run / "state.json").read_text())["epoch"] == 2
