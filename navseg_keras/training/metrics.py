"""The paper's Table 2 scores and IoU as streaming Keras metrics for ``fit()``.

The formulas are those of :mod:`navseg_keras.lite.scoring.scores` (numpy), so training logs and reports agree.
"""

from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.scoring.scores import SCORES
from navseg_keras.tfkeras import keras
from navseg_keras.training.losses import labels_of

ops = keras.ops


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
