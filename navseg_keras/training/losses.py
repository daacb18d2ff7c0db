"""Cross-entropy over ground / not-ground logits that ignores void pixels."""

import numpy as np

from navseg_keras.lite.core.labels import VOID
from navseg_keras.tfkeras import keras

ops = keras.ops


def enet_class_weights(frequencies, c=1.02):
    """ENet's class weights ``1 / ln(c + p)`` from per-class pixel frequencies ``p``."""
    frequencies = np.asarray(frequencies, np.float64)
    return (1.0 / np.log(c + frequencies)).tolist()


def labels_of(y_true, num_classes):
    """The label map of a target: itself, or channel 0 of ``[labels, teacher logits]`` (distill)."""
    if len(y_true.shape) == 4 and y_true.shape[-1] == num_classes + 1:
        return y_true[..., 0]
    return y_true


@keras.saving.register_keras_serializable(package="navseg_keras")
class MaskedSparseCrossEntropy(keras.losses.Loss):
    """Sparse categorical cross-entropy from logits, averaged over non-void pixels.

    With ``class_weights`` each pixel counts with its class's weight and the sum is divided by
    the summed weights (a weighted mean), so the loss scale does not depend on the weights.

    Args:
        class_weights: one weight per class, or ``None`` for equal weights.
        ignore_label: the void label (255).
    """

    def __init__(self, class_weights=None, ignore_label=VOID, name="masked_cross_entropy", **kwargs):
        super().__init__(name=name, **kwargs)
        self.class_weights = None if class_weights is None else [float(w) for w in class_weights]
        self.ignore_label = int(ignore_label)

    def call(self, y_true, y_pred):
        y_true = labels_of(y_true, y_pred.shape[-1])
        labels = ops.cast(ops.reshape(y_true, ops.shape(y_pred)[:-1]), "int32")
        valid = ops.not_equal(labels, self.ignore_label)
        safe = ops.where(valid, labels, 0)
        pixel_loss = keras.losses.sparse_categorical_crossentropy(safe, y_pred, from_logits=True)
        weight = ops.cast(valid, pixel_loss.dtype)
        if self.class_weights is not None:
            weight = weight * ops.take(ops.convert_to_tensor(self.class_weights, pixel_loss.dtype), safe)
        return ops.sum(pixel_loss * weight) / ops.maximum(ops.sum(weight), 1e-6)

    def get_config(self):
        return {**super().get_config(), "class_weights": self.class_weights,
                "ignore_label": self.ignore_label}
