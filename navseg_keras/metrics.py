"""Confusion-matrix metrics for ground segmentation: the paper's Table 2 and IoU.

Ground is the positive class. The same formulas serve ``fit()`` (streaming Keras metrics) and
numpy arrays (``confusion_matrix`` + ``scores``), so training logs and reports agree.
"""

import numpy as np

from navseg_keras._backend import keras
from navseg_keras.data.labels import VOID
from navseg_keras.losses import labels_of

ops = keras.ops
SCORES = ("recall", "precision", "accuracy", "ground_iou", "mean_iou", "f1")


def confusion_matrix(labels, predictions, num_classes=2, ignore_label=VOID):
    """``cm[true, predicted]`` pixel counts, void pixels excluded (numpy)."""
    labels = np.asarray(labels).ravel().astype(np.int64)
    predictions = np.asarray(predictions).ravel().astype(np.int64)
    keep = labels != ignore_label
    return np.bincount(labels[keep] * num_classes + predictions[keep],
                       minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def _safe_div(a, b):
    return a / b if b else 0.0


def scores(cm, positive=1):
    """Recall, precision, accuracy, ground IoU, mean IoU and F1 from a confusion matrix."""
    cm = np.asarray(cm, np.float64)
    tp = cm[positive, positive]
    fn = cm[positive].sum() - tp
    fp = cm[:, positive].sum() - tp
    ious = [_safe_div(cm[c, c], cm[c].sum() + cm[:, c].sum() - cm[c, c]) for c in range(len(cm))]
    recall, precision = _safe_div(tp, tp + fn), _safe_div(tp, tp + fp)
    return {
        "recall": recall,
        "precision": precision,
        "accuracy": _safe_div(np.trace(cm), cm.sum()),
        "ground_iou": ious[positive],
        "mean_iou": float(np.mean(ious)),
        "f1": _safe_div(2 * precision * recall, precision + recall),
    }


@keras.saving.register_keras_serializable(package="navseg_keras")
class SegmentationScore(keras.metrics.Metric):
    """One Table 2 score, streamed over batches of logits and labels (void ignored).

    Args:
        score: one of ``SCORES``.
        num_classes: classes of the logits.
        positive: the positive class (ground = 1).
    """

    def __init__(self, score="ground_iou", num_classes=2, positive=1, ignore_label=VOID, name=None,
                 **kwargs):
        if score not in SCORES:
            raise ValueError(f"Expected score in {SCORES}. Received: score={score!r}")
        super().__init__(name=name or score, **kwargs)
        self.score = score
        self.num_classes = num_classes
        self.positive = positive
        self.ignore_label = ignore_label
        self.cm = self.add_variable((num_classes, num_classes), initializer="zeros", dtype="float32",
                                    name="confusion_matrix")

    def update_state(self, y_true, y_pred, sample_weight=None):
        labels = ops.reshape(ops.cast(labels_of(y_true, self.num_classes), "int32"), (-1,))
        predicted = ops.reshape(ops.cast(ops.argmax(y_pred, axis=-1), "int32"), (-1,))
        valid = ops.cast(ops.not_equal(labels, self.ignore_label), "float32")[:, None]
        # one_hot(true)^T @ one_hot(predicted): XLA-compilable, unlike bincount.
        true_hot = ops.one_hot(ops.where(valid[:, 0] > 0, labels, 0), self.num_classes) * valid
        pred_hot = ops.one_hot(predicted, self.num_classes)
        self.cm.assign_add(ops.matmul(ops.transpose(true_hot), pred_hot))

    def result(self):
        cm, p = self.cm, self.positive
        eps = 1e-12
        tp = cm[p, p]
        fn = ops.sum(cm[p]) - tp
        fp = ops.sum(cm[:, p]) - tp
        diag = ops.diagonal(cm)
        union = ops.sum(cm, axis=0) + ops.sum(cm, axis=1) - diag
        ious = diag / ops.maximum(union, eps)
        recall = tp / ops.maximum(tp + fn, eps)
        precision = tp / ops.maximum(tp + fp, eps)
        values = {
            "recall": recall,
            "precision": precision,
            "accuracy": ops.sum(diag) / ops.maximum(ops.sum(cm), eps),
            "ground_iou": ious[p],
            "mean_iou": ops.mean(ious),
            "f1": 2 * precision * recall / ops.maximum(precision + recall, eps),
        }
        return values[self.score]

    def reset_state(self):
        self.cm.assign(ops.zeros_like(self.cm))

    def get_config(self):
        return {**super().get_config(), "score": self.score, "num_classes": self.num_classes,
                "positive": self.positive, "ignore_label": self.ignore_label}


def fit_metrics(num_classes=2):
    return [SegmentationScore(s, num_classes=num_classes) for s in SCORES]
