"""Loss and metric numerics against plain numpy references."""

import numpy as np
import pytest

from navseg_keras.lite.scoring.scores import SCORES, confusion_matrix, scores
from navseg_keras.training.losses import MaskedSparseCrossEntropy, enet_class_weights
from navseg_keras.training.metrics import SegmentationScore


def _random_case(seed, shape=(3, 16, 24)):
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 2, shape).astype(np.uint8)
    labels[rng.uniform(size=shape) < 0.2] = 255
    logits = rng.normal(size=(*shape, 2)).astype(np.float32)
    return labels, logits


def numpy_reference(labels, predicted):
    keep = labels != 255
    t, p = labels[keep] == 1, predicted[keep] == 1
    tp, fp, fn, tn = np.sum(t & p), np.sum(~t & p), np.sum(t & ~p), np.sum(~t & ~p)
    iou1, iou0 = tp / (tp + fp + fn), tn / (tn + fn + fp)
    precision, recall = tp / (tp + fp), tp / (tp + fn)
    return {"recall": recall, "precision": precision, "accuracy": (tp + tn) / keep.sum(),
            "ground_iou": iou1, "mean_iou": (iou0 + iou1) / 2,
            "f1": 2 * precision * recall / (precision + recall)}


@pytest.mark.parametrize("seed", [0, 1])
def test_scores_match_numpy_reference(seed):
    labels, logits = _random_case(seed)
    predicted = logits.argmax(-1)
    expected = numpy_reference(labels, predicted)
    got = scores(confusion_matrix(labels, predicted))
    for name in SCORES:
        assert got[name] == pytest.approx(expected[name], rel=1e-12), name


def test_streaming_keras_metrics_equal_numpy_over_batches():
    labels, logits = _random_case(5, (4, 16, 24))
    expected = numpy_reference(labels, logits.argmax(-1))
    for name in SCORES:
        metric = SegmentationScore(name)
        metric.update_state(labels[:2], logits[:2])
        metric.update_state(labels[2:], logits[2:])
        assert float(metric.result()) == pytest.approx(expected[name], rel=1e-5), name
        metric.reset_state()
        assert float(metric.result()) == 0.0


def test_loss_ignores_void_pixels():
    labels, logits = _random_case(2)
    loss = float(MaskedSparseCrossEntropy()(labels, logits))
    keep = labels != 255
    log_probs = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
    picked = np.take_along_axis(log_probs, np.where(keep, labels, 0)[..., None].astype(int), -1)[..., 0]
    assert loss == pytest.approx(-picked[keep].mean(), rel=1e-5)
    changed = logits.copy()
    changed[~keep] = 50.0  # anything at void pixels must not matter
    assert float(MaskedSparseCrossEntropy()(labels, changed)) == pytest.approx(loss, rel=1e-6)


def test_class_weighted_loss_is_a_weighted_mean():
    labels, logits = _random_case(3)
    weights = [0.5, 2.0]
    loss = float(MaskedSparseCrossEntropy(weights)(labels, logits))
    keep = labels != 255
    log_probs = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
    safe = np.where(keep, labels, 0).astype(int)
    pixel = -np.take_along_axis(log_probs, safe[..., None], -1)[..., 0]
    w = np.where(keep, np.take(weights, safe), 0.0)
    assert loss == pytest.approx((pixel * w).sum() / w.sum(), rel=1e-5)


def test_enet_class_weights():
    weights = enet_class_weights([0.7, 0.3])
    assert weights == pytest.approx([1 / np.log(1.72), 1 / np.log(1.32)])
    assert weights[1] > weights[0]  # the rarer class weighs more
