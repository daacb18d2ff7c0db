"""Label-free adaptation's TensorFlow-free half: the teachers' confident pixels, and the guard that
refuses a student that drifted from its parent. Predictors here are stand-ins with known outputs."""

import numpy as np
import pytest

from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.labelling.pseudolabels import (
    PseudoLabelError,
    guard,
    pseudo_label,
    teacher_probability,
    write_pseudo_labels,
)
from navseg_keras.lite.runtime.predictor import Prediction


class Constant:
    """A predictor whose ground probability is a fixed map (mirrored frames see it mirrored)."""

    def __init__(self, probability):
        self.probability = np.asarray(probability, np.float32)

    def predict(self, frame, output_size="frame"):
        flipped = frame[0, 0, 0] == 1  # the test frames mark their left edge to show a mirror
        p = self.probability[:, ::-1] if flipped else self.probability
        return Prediction((p > 0.5).astype(np.uint8), p)


def frame(height=4, width=6):
    image = np.zeros((height, width, 3), np.uint8)
    image[:, -1] = 1  # the mirrored frame has it at column 0
    return image


def test_the_teacher_is_averaged_over_models_and_mirrors_and_labels_only_where_sure():
    left = np.tile(np.linspace(0, 1, 6), (4, 1))
    averaged = teacher_probability([Constant(left), Constant(1 - left)], frame())
    assert np.allclose(averaged, 0.5)  # two teachers that disagree everywhere: unsure everywhere
    labels = pseudo_label(teacher_probability([Constant(left)], frame(), flips=False), threshold=0.8)
    assert (labels[:, 0] == 0).all() and (labels[:, -1] == 1).all() and (labels[:, 2] == VOID).all()


def test_the_guard_refuses_a_student_that_drifted_and_keeps_one_that_did_not():
    sure_ground = np.full((4, 6), 0.95)
    frames = [frame()] * 3
    assert guard(Constant(sure_ground), Constant(sure_ground * 0.99), frames)[0] is None
    verdict, facts = guard(Constant(sure_ground), Constant(1 - sure_ground), frames)
    assert "the ground's share of the site's frames moved from 1.000 to 0.000" in verdict
    assert facts["agreement_with_parent"] == 0.0
    one_column = sure_ground.copy()
    one_column[:, :1] = 0.05  # a sixth of the ground lost: past the share limit of 0.15
    assert "moved from 1.000 to 0.833" in guard(Constant(sure_ground), Constant(one_column), frames)[0]
    left, right = sure_ground.copy(), sure_ground.copy()
    left[:, 3:], right[:, :3] = 0.05, 0.05  # the same share of ground, on the other side
    assert "agrees with its parent on only 0.000 of the pixels" in guard(Constant(left), Constant(right), frames)[0]
    blurred = np.full((4, 6), 0.55)  # the same masks, but unsure everywhere
    assert "its confidence fell" in guard(Constant(sure_ground), Constant(blurred), frames)[0]


def test_pseudo_labels_refuse_impossible_settings(tmp_path):
    with pytest.raises(PseudoLabelError, match=r"--threshold 0.4: give a confidence in \(0.5, 1\)"):
        write_pseudo_labels(tmp_path, [], tmp_path / "out", threshold=0.4)
    with pytest.raises(PseudoLabelError, match="--frames 0: give at least 1"):
        write_pseudo_labels(tmp_path, [], tmp_path / "out", count=0)
