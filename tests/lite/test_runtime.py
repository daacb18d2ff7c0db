"""The base install's runtime and predictor interface, on a shipped int8 model, without TensorFlow."""

import numpy as np
import pytest
from conftest import SHIPPED_INT8

from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.runtime import RuntimeModelError, SegmentationRuntime, litert_version
from navseg_keras.lite.runtime.predictor import Predictor, check_frame


@pytest.fixture(scope="module")
def runtime():
    return SegmentationRuntime(SHIPPED_INT8, num_threads=1)


def test_uint8_frames_of_any_size_give_masks_at_their_size(runtime):
    frame, _ = generate_scene(3, 90, 160)
    result = runtime.predict(frame)
    assert result.mask.shape == (90, 160) and result.mask.dtype == np.uint8
    assert runtime.predict(frame, output_size="model").mask.shape == runtime.input_size
    assert runtime.predict(frame, output_size=(45, 80)).mask.shape == (45, 80)
    assert isinstance(runtime, Predictor)


def test_float_and_uint16_frames_need_an_explicit_scale(runtime):
    frame, _ = generate_scene(4, 88, 120)
    expected = runtime.predict(frame).mask
    as_float = frame.astype(np.float32) / 255.0
    with pytest.raises(ValueError, match=r"float32 frame; pass uint8 RGB.*scale=255\.0"):
        runtime.predict(as_float)
    assert np.array_equal(runtime.predict(as_float, scale=255.0).mask, expected)
    as_uint16 = frame.astype(np.uint16) * 257
    with pytest.raises(ValueError, match="uint16 frame.*scale=255 / 65535"):
        runtime.predict(as_uint16)
    assert np.array_equal(runtime.predict(as_uint16, scale=1 / 257).mask, expected)
    with pytest.raises(ValueError, match=r"spans \[0, 6.55e\+04\], outside \[0, 255\]"):
        runtime.predict(as_uint16, scale=1.0)


@pytest.mark.parametrize("frame, message", [
    (np.full((8, 8, 3), np.nan, np.float32), "NaN or infinite"),
    (np.full((8, 8, 3), np.inf, np.float64), "NaN or infinite"),
    (np.zeros((0, 0, 3), np.uint8), r"shape \(H, W, 3\) with H, W > 0, got shape \(0, 0, 3\)"),
    (np.zeros((8, 8), np.uint8), r"got shape \(8, 8\)"),
    (np.zeros((8, 8, 4), np.uint8), r"got shape \(8, 8, 4\)"),
    (np.zeros((8, 8, 3), bool), "a bool frame cannot be an image"),
    ([[[0, 0, 0]]], "got list; pass np.asarray"),
])
def test_bad_frames_are_refused_in_one_line(runtime, frame, message):
    with pytest.raises(ValueError, match=message) as raised:
        runtime.predict(frame, scale=255.0 if isinstance(frame, np.ndarray) and frame.dtype.kind == "f" else None)
    assert "\n" not in str(raised.value)


def test_check_frame_passes_uint8_unchanged():
    frame = np.zeros((4, 4, 3), np.uint8)
    assert check_frame(frame) is frame
    with pytest.raises(ValueError, match="used as it is"):
        check_frame(frame, scale=1.0)


def test_files_that_are_not_models_are_named(tmp_path):
    with pytest.raises(RuntimeModelError, match="is a folder"):
        SegmentationRuntime(tmp_path)
    (tmp_path / "random.tflite").write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(RuntimeModelError, match="random.tflite is not a TFLite model"):
        SegmentationRuntime(tmp_path / "random.tflite")
    (tmp_path / "cut.tflite").write_bytes(SHIPPED_INT8.read_bytes()[:5000])
    with pytest.raises(RuntimeModelError, match="cut.tflite could not be loaded by LiteRT"):
        SegmentationRuntime(tmp_path / "cut.tflite")


def test_fp16_arithmetic_says_what_it_needs():
    """On a LiteRT without CompiledModel options (ai-edge-litert 1.x) the message names the upgrade;
    on a newer one, that this int8 file is no fp16 export."""
    try:
        import ai_edge_litert.options  # noqa: F401
        expected = "needs an fp16 export"
    except ImportError:
        expected = f"ai-edge-litert \\({litert_version()}\\) lacks: pip install"
    with pytest.raises(RuntimeModelError, match=expected):
        SegmentationRuntime(SHIPPED_INT8, fp16=True)


def test_thread_counts_are_whole_numbers_capped_at_the_cores():
    from navseg_keras.lite.runtime import available_cores

    huge = SegmentationRuntime(SHIPPED_INT8, num_threads=10**9)  # must not exhaust the interpreter
    assert huge.num_threads == available_cores()
    for bad in (0, -2, 1.5, "2", True, None):
        with pytest.raises(ValueError, match="num_threads must be"):
            SegmentationRuntime(SHIPPED_INT8, num_threads=bad)


@pytest.mark.parametrize("output_size", ["label", (0, 10), (10,), (10.5, 20), (True, 5), "", None, (-1, 4)])
def test_output_size_is_checked(runtime, output_size):
    frame = generate_scene(3, 60, 80)[0]
    with pytest.raises(ValueError, match="output_size must be"):
        runtime.predict(frame, output_size=output_size)


def test_predict_from_several_threads_gives_what_one_thread_gives(runtime):
    """Calls on one runtime from several threads run one at a time: each gets its own frame's mask."""
    from concurrent.futures import ThreadPoolExecutor

    frames = [generate_scene(seed, 120, 160)[0] for seed in range(12)]
    alone = [runtime.predict(frame).mask for frame in frames]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda frame: runtime.predict(frame).mask, frames))
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a, b)


def test_mask_functions_refuse_a_probability_map(runtime):
    from navseg_keras.lite.masks.freespace import flicker, freespace_boundary

    result = runtime.predict(generate_scene(3, 60, 80)[0])
    assert freespace_boundary(result.mask).shape == (80,)
    with pytest.raises(ValueError, match="a probability map, not a mask"):
        freespace_boundary(result.ground_probability)
    with pytest.raises(ValueError, match="must be 2-D"):
        freespace_boundary(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="holds values 0..255"):
        freespace_boundary(result.mask * 255)
    with pytest.raises(ValueError, match="differ in shape"):
        flicker(result.mask, result.mask[:10])
