"""The per-frame confidence and its calibration: the temperature fit recovers a known temperature,
the calibration error tells calibrated from overconfident pixels, the ranking scores are right on
known cases, and `navseg stream` writes a confidence per frame. No TensorFlow."""

import json

import numpy as np
import pytest
from conftest import SHIPPED_INT8

from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.masks.confidence import (
    auroc,
    boundary_confidence,
    calibration_error,
    fit_temperature,
    frame_confidence,
    soften,
    spearman,
)
from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.lite.video.runner import StreamError, run_stream


def pixels_at(temperature, count=200_000, seed=0):
    """Probabilities whose labels were drawn at ``temperature``: calibrated once divided by it."""
    rng = np.random.default_rng(seed)
    logits = rng.normal(0, 4, count)
    labels = (rng.random(count) < 1 / (1 + np.exp(-logits / temperature))).astype(float)
    return 1 / (1 + np.exp(-logits)), labels


def test_the_temperature_fit_recovers_the_temperature_the_labels_were_drawn_at():
    for truth in (0.5, 1.0, 2.5):
        probability, labels = pixels_at(truth)
        assert fit_temperature(probability, labels) == pytest.approx(truth, rel=0.05)


def test_the_calibration_error_tells_calibrated_from_overconfident_pixels():
    probability, labels = pixels_at(2.5)  # overconfident by a factor 2.5 in the logits
    assert calibration_error(probability, labels) > 0.05
    assert calibration_error(probability, labels, fit_temperature(probability, labels)) < 0.01


def test_frame_confidence_is_the_expected_share_of_right_pixels():
    sure = np.where(np.arange(100) % 2, 0.99, 0.01).reshape(10, 10)
    assert frame_confidence(sure) == pytest.approx(0.99)
    assert frame_confidence(np.full((4, 4), 0.5)) == 0.5
    assert 0.5 < frame_confidence(sure, temperature=3.0) < frame_confidence(sure)  # softened, less sure
    assert np.allclose(soften(sure, 1.0), sure)
    with pytest.raises(ValueError, match="temperature must be above 0"):
        soften(sure, 0.0)


def test_ranking_scores_on_known_cases():
    scores = np.array([0.1, 0.2, 0.3, 0.4])
    assert auroc(scores, np.array([False, False, True, True])) == 1.0
    assert auroc(scores, np.array([True, True, False, False])) == 0.0
    assert auroc(np.ones(4), np.array([True, False, True, False])) == 0.5  # ties: chance
    assert auroc(scores, np.zeros(4, bool)) is None
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)


def test_stream_writes_a_confidence_per_frame_and_counts_the_unsure(tmp_path):
    frames = [np.ascontiguousarray(generate_scene(i, 120, 160)[0][..., ::-1]) for i in range(4)]
    frames.append(np.full((120, 160, 3), 128, np.uint8))  # a flat grey frame: the model has little to go on
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    summary = run_stream(runtime, frames, freespace=tmp_path / "fs.jsonl", unsure_below=1.0)
    lines = [json.loads(line) for line in (tmp_path / "fs.jsonl").read_text().splitlines()]
    confidences = [line["confidence"] for line in lines]
    assert len(confidences) == 5 and all(0 <= c <= 1 for c in confidences)
    assert summary["confidence"]["unsure_frames"] == 5 and summary["confidence"]["unsure_share"] == 1.0
    assert summary["confidence"]["min"] == pytest.approx(min(confidences), abs=1e-4)
    expected = boundary_confidence(runtime.predict(frames[0][..., ::-1], output_size="model").ground_probability)
    assert confidences[0] == pytest.approx(expected, abs=1e-3)
    with pytest.raises(StreamError, match="--temperature 0"):
        run_stream(runtime, frames, temperature=0)
