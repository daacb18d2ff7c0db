"""Video-stream inference: free-space boundary, bad frames, outputs, soak, the shared video."""

import json
import shutil

import cv2
import numpy as np
import pytest
from conftest import VIDEO, extra, require

from navseg_keras.lite.cli import UserError
from navseg_keras.lite.masks.freespace import flicker, freespace_boundary
from navseg_keras.lite.video.runner import StreamError, open_source, run_stream
from navseg_keras.model_files import load_predictor


@pytest.fixture(scope="module")
def tflite_model(tmp_path_factory):
    from navseg_keras.export import convert
    from navseg_keras.model.builders import build_navseg

    path = tmp_path_factory.mktemp("model") / "tiny.tflite"
    path.write_bytes(convert(build_navseg((64, 128, 3), width=64), "fp32"))
    return path


def test_freespace_boundary_on_known_masks():
    mask = np.zeros((10, 4), np.uint8)
    mask[6:, 0] = 1  # ground from row 6 down
    mask[:, 1] = 1  # all ground
    mask[3:5, 2] = 1  # ground not touching the bottom: no free space
    mask[8:, 3] = 1
    mask[2:5, 3] = 1  # an island above the free space does not count
    assert freespace_boundary(mask).tolist() == [6, 0, 10, 8]


def test_freespace_boundary_on_synthetic_scene():
    from navseg_keras.lite.core.synthetic import generate_scene

    _, mask = generate_scene(4, 64, 128)
    boundary = freespace_boundary(mask)
    for column in range(128):
        rows = mask[:, column]
        assert np.all(rows[boundary[column]:] == 1)
        if boundary[column] > 0 and boundary[column] < 64:
            assert rows[boundary[column] - 1] == 0


def test_flicker():
    a = np.zeros((4, 4), np.uint8)
    b = a.copy()
    b[0, :2] = 1
    assert flicker(a, b) == 2 / 16


def test_bad_frames_are_counted_and_outputs_written(tflite_model, tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (72, 128, 3), dtype=np.uint8) for _ in range(8)]
    frames[2] = None
    frames[5] = np.zeros((0, 10, 3), np.uint8)
    frames[6] = np.zeros((72, 128), np.uint8)
    summary = run_stream(load_predictor(tflite_model), frames, output=tmp_path / "out.mkv",
                         masks_dir=tmp_path / "masks", freespace=tmp_path / "fs.jsonl")
    assert summary["frames_read"] == 8 and summary["bad_frames_skipped"] == 3
    assert summary["frames_processed"] == 5 and summary["frames_written"] == 5
    assert [name.split(":")[0] for name in summary["bad_frames"]] == ["frame 2", "frame 5", "frame 6"]
    lines = [json.loads(line) for line in (tmp_path / "fs.jsonl").read_text().splitlines()]
    assert [line["frame"] for line in lines] == [0, 1, 3, 4, 7]
    assert len(lines[0]["boundary"]) == 128
    assert len(list((tmp_path / "masks").glob("*.png"))) == 5
    capture = cv2.VideoCapture(str(tmp_path / "out.mkv"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 5


def test_writer_failure_stops_the_stream_and_keeps_what_was_written(tflite_model, tmp_path):
    frames = [np.full((64, 128, 3), 100, np.uint8)] * 6
    masks = tmp_path / "masks"

    def remove_masks_folder(index, *_):
        while index == 2 and masks.is_dir():  # as if the disk were unmounted mid-stream
            shutil.rmtree(masks, ignore_errors=True)

    with pytest.raises(StreamError, match="writing frame .* failed.*frames before it are kept") as raised:
        run_stream(load_predictor(tflite_model), frames, masks_dir=masks, freespace=tmp_path / "fs.jsonl",
                   on_frame=remove_masks_folder, queue_size=1)
    assert raised.value.summary["frames_written"] >= 1
    assert len((tmp_path / "fs.jsonl").read_text().splitlines()) >= raised.value.summary["frames_written"]


def test_image_folder_with_a_corrupt_file(tflite_model, tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((64, 128, 3), 50 * i, np.uint8))
    (tmp_path / "1.png").write_bytes(b"\x89PNG broken")
    summary = run_stream(load_predictor(tflite_model), str(tmp_path))
    assert summary["frames_processed"] == 2 and summary["bad_frames_skipped"] == 1


def test_missing_sources_and_models_give_clear_errors(tflite_model, tmp_path):
    with pytest.raises(StreamError, match="no such file, folder or camera"):
        open_source(str(tmp_path / "nope.mp4"))
    (tmp_path / "fake.mp4").write_bytes(b"not a video")
    with pytest.raises(StreamError, match="cannot open"):
        open_source(str(tmp_path / "fake.mp4"))
    with pytest.raises(UserError, match="not a TFLite model"):
        load_predictor(_fake_tflite(tmp_path))
    with pytest.raises(StreamError, match="smooth"):
        run_stream(load_predictor(tflite_model), [], smooth=1.5)


def _fake_tflite(tmp_path):
    path = tmp_path / "fake.tflite"
    path.write_bytes(b"garbage")
    return path


def test_smoothing_reduces_flicker(tflite_model):
    rng = np.random.default_rng(1)
    base = rng.integers(0, 255, (64, 128, 3)).astype(np.int16)
    frames = [np.clip(base + rng.normal(0, 40, base.shape), 0, 255).astype(np.uint8) for _ in range(12)]
    predictor = load_predictor(tflite_model)
    raw = run_stream(predictor, frames)["mean_flicker"]
    smooth = run_stream(predictor, frames, smooth=0.7)["mean_flicker"]
    assert smooth < raw


def test_soak_1000_frames_with_bad_frames_memory_stable(tflite_model):
    psutil = extra("psutil", "pip install 'navseg-keras[dev]'")
    process = psutil.Process()
    rng = np.random.default_rng(2)
    frame = rng.integers(0, 255, (64, 128, 3), dtype=np.uint8)
    rss = {}

    def frames():
        for i in range(1200):
            if i % 37 == 0:
                yield None
            elif i % 53 == 0:
                yield np.zeros((64, 128, 4), np.uint8)
            else:
                yield frame
            if i in (200, 1199):
                rss[i] = process.memory_info().rss

    summary = run_stream(load_predictor(tflite_model), frames())
    bad = sum(1 for i in range(1200) if i % 37 == 0 or i % 53 == 0)
    assert summary["frames_read"] == 1200 and summary["bad_frames_skipped"] == bad
    assert summary["frames_processed"] == 1200 - bad
    assert rss[1199] <= rss[200] * 1.10


def test_shared_video_end_to_end(tflite_model, tmp_path):
    video = require(VIDEO)
    summary = run_stream(load_predictor(tflite_model), str(video), output=tmp_path / "o.mkv", max_frames=40)
    assert summary["frames_processed"] == 40 and summary["bad_frames_skipped"] == 0
    assert summary["end_to_end_fps"] > 0 and summary["stages"]["inference"]["mean_ms"] > 0


def test_stream_cli(tflite_model, tmp_path, capsys):
    from navseg_keras.stream import main

    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((64, 128, 3), 80, np.uint8))
    assert main(["--model", str(tflite_model), "--source", str(tmp_path / "*.png"),
                 "--summary-json", str(tmp_path / "s.json")]) == 0
    assert "processed 3" in capsys.readouterr().out
    assert main(["--model", str(tflite_model), "--source", str(tmp_path / "none.mp4")]) == 2
    assert "no such file" in capsys.readouterr().err
