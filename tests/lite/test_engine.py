"""The frame pipeline (navseg_keras.lite.video.engine): sinks and their policies, the realtime slot, the
reused buffers, the boundary found at the model's resolution, the int8 probability table."""

import threading
import time

import cv2
import numpy as np
import pytest
from conftest import SHIPPED_INT8, VIDEO

from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.masks.freespace import frame_boundary, freespace_boundary
from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.lite.runtime.predictor import Predictor, ground_probability, resize_to
from navseg_keras.lite.video.engine import Engine, Sink
from navseg_keras.lite.video.frames import PostProcess
from navseg_keras.lite.video.runner import StreamError, StreamStats, run_stream
from navseg_keras.lite.video.sinks import VideoSink, video_size
from navseg_keras.lite.video.sources import Frame


class Brightness(Predictor):
    """Ground where a pixel is brighter than mid-grey; each call takes ``seconds``."""

    kind = "brightness"

    def __init__(self, size=(32, 64), seconds=0.0):
        self.input_size, self.seconds = size, seconds

    def to_model_input(self, batch):
        return batch

    def run(self, model_input):
        if self.seconds:
            time.sleep(self.seconds)
        grey = model_input[0].astype(np.float32).mean(-1) / 255.0
        return np.stack([0.5 - grey, grey - 0.5], -1)[None] * 20

    def dequantize(self, raw):
        return raw


class Recording(Sink):
    def __init__(self, name="recording", policy="block", seconds=0.0):
        self.name, self.policy, self.seconds = name, policy, seconds
        self.seen = []

    def write(self, result):
        time.sleep(self.seconds)
        self.seen.append((result.index, float(result.model_rgb.mean()), result.model_rgb))


def frames(count, height=48, width=80):
    """Frames of distinct brightness with ground in their lower part: frame i's top is i."""
    out = []
    for i in range(count):
        image = np.full((height, width, 3), i, np.uint8)
        image[height // 2:] = 220
        out.append(image)
    return out


def test_a_blocking_sink_sees_every_frame_with_its_own_pixels_though_the_buffers_are_reused():
    sink = Recording(seconds=0.01)
    stats = StreamStats()
    engine = Engine(Brightness(), [sink], stats, queue_size=2, sink_queue=3)
    engine.run([Frame(f, f"f{i}") for i, f in enumerate(frames(40))], PostProcess())
    assert [index for index, _, _ in sink.seen] == list(range(40))
    expected = [float(resize_to(cv2.cvtColor(f, cv2.COLOR_BGR2RGB), (32, 64)).mean()) for f in frames(40)]
    # each mean as written: the ring never handed a buffer out while a sink still held it
    assert [mean for _, mean, _ in sink.seen] == pytest.approx(expected)
    held = {id(array) for array in engine.inputs.arrays}
    assert {id(array) for _, _, array in sink.seen} <= held and len(held) < 40  # reused, not one per frame
    assert stats.sinks["recording"]["written"] == 40 and stats.sinks["recording"]["dropped"] == 0


def test_a_slow_dropping_sink_never_holds_the_model_back():
    slow = Recording("viewer", "drop", seconds=0.05)
    keeper = Recording("keeper")
    stats = StreamStats()
    started = time.perf_counter()
    Engine(Brightness(), [slow, keeper], stats, sink_queue=2).run([Frame(f, "f") for f in frames(60)], PostProcess())
    assert len(keeper.seen) == 60
    assert stats.sinks["viewer"]["dropped"] > 0 and len(slow.seen) + stats.sinks["viewer"]["dropped"] == 60
    assert time.perf_counter() - started < 60 * 0.05 / 2  # far less than the slow sink would take for all


def test_realtime_segments_the_newest_frame_and_counts_the_rest():
    release = threading.Event()

    def camera():  # 30 frames at once, then the camera waits: a model slower than its source
        yield from (Frame(f, f"f{i}") for i, f in enumerate(frames(30)))
        release.wait(1)

    sink, stats = Recording(), StreamStats()
    Engine(Brightness(seconds=0.02), [sink], stats, realtime=True).run(camera(), PostProcess())
    release.set()
    indices = [index for index, _, _ in sink.seen]
    assert stats.dropped_frames > 0 and len(indices) + stats.dropped_frames == 30
    assert indices == sorted(indices) and indices[-1] == 29  # the last frame is never the one dropped
    assert stats.latency_ms.percentile(99) < 2 * 20 + 30  # waited for at most the run in progress


def test_the_engine_feeds_the_model_what_predict_feeds_it(tmp_path):
    predictor = SegmentationRuntime(SHIPPED_INT8, 1)
    image = generate_scene(3, 150, 260)[0]
    frame_bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    sink = Recording()
    Engine(predictor, [sink], StreamStats()).run([Frame(frame_bgr, "scene")], PostProcess())
    assert np.array_equal(sink.seen[0][2], predictor.preprocess(image)[0])


def test_the_int8_probability_table_matches_the_float_logits():
    runtime = SegmentationRuntime(SHIPPED_INT8, 1)
    assert runtime._sigmoid_table is not None
    batch = runtime.preprocess(generate_scene(1, 120, 200)[0])
    through_logits = ground_probability(runtime.logits(batch)[0])
    assert np.abs(runtime.ground_probability(batch) - through_logits).max() < 1e-6


@pytest.mark.parametrize("frame_size", [(540, 960), (120, 160), (64, 128)])
def test_the_boundary_at_the_model_size_is_within_a_row_of_the_full_size_masks(frame_size):
    errors = []
    for seed in range(12):
        labels = generate_scene(seed, 64, 128)[1]  # a scene's ground as a model would see it, softened
        probability = cv2.GaussianBlur(labels.astype(np.float32), (7, 7), 2.0)
        model_boundary = freespace_boundary(probability > 0.5)
        truth = freespace_boundary(resize_to(probability, frame_size) > 0.5)
        errors.append(np.abs(frame_boundary(probability, model_boundary, frame_size) - truth))
    errors = np.concatenate(errors)
    assert errors.mean() < 1.0 and np.mean(errors <= 1) > 0.9


def test_frame_boundary_keeps_full_and_empty_columns():
    probability = np.zeros((8, 4), np.float32)
    probability[:, 1] = 1.0  # ground to the top
    probability[5:, 2] = 1.0  # ground from row 5
    boundary = frame_boundary(probability, freespace_boundary(probability > 0.5), (80, 4))
    assert boundary[0] == 80 and boundary[1] == 0 and 45 <= boundary[2] <= 55


def test_the_overlay_video_at_the_model_size_and_at_a_chosen_size(tmp_path):
    for text, expected in (("model", (32, 64)), ("40x24", (24, 40)), ("frame", (48, 80))):
        path = tmp_path / f"{text}.mkv"
        run_stream(Brightness(), frames(5), output=path, video_size=video_size(text))
        capture = cv2.VideoCapture(str(path))
        ok, drawn = capture.read()
        assert ok and drawn.shape[:2] == expected
    with pytest.raises(ValueError, match="--video-size 12: expected frame, model or WIDTHxHEIGHT"):
        video_size("12")
    with pytest.raises(StreamError, match="--video-codec h265: expected one of mp4v, mjpg, xvid"):
        run_stream(Brightness(), frames(2), output=tmp_path / "x.mkv", video_codec="h265")
    with pytest.raises(ValueError, match="--video-codec"):
        VideoSink(tmp_path / "y.mkv", codec="h265")


@pytest.mark.skipif(not VIDEO.exists(), reason="the shared video (../shared/videos) is not here")
def test_the_stream_on_the_real_video_reports_each_sink(tmp_path):
    summary = run_stream(SegmentationRuntime(SHIPPED_INT8, 2), str(VIDEO), freespace=tmp_path / "fs.jsonl",
                         max_frames=30)
    assert summary["frames_processed"] == 30 and summary["sinks"]["freespace"]["written"] == 30
