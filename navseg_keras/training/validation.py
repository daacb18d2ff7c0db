"""Validation scores during training: batched through tf.data at the model's input size.

The evaluate command scores at each label's own resolution (:mod:`navseg_keras.lite.evaluation`);
training compares its epochs at the model size, which is faster and the same for every epoch.
"""

import numpy as np

from navseg_keras.lite.scores import confusion_matrix, ground_iou, summarize


def evaluate_keras(model, split, batch_size=8):
    """Table 2 scores of a Keras model on a validated split, at the model's input size."""
    from navseg_keras.backend import tf
    from navseg_keras.data.pipeline import eval_dataset

    size = tuple(model.input_shape[1:3])
    predict = tf.function(lambda x: tf.argmax(model(x, training=False), axis=-1))
    cm, per_image = np.zeros((2, 2), np.int64), []
    for images, labels in eval_dataset(split, size, batch_size, cache=False).as_numpy_iterator():
        for label, predicted in zip(labels, predict(images).numpy(), strict=True):
            image_cm = confusion_matrix(label, predicted)
            cm += image_cm
            per_image.append(ground_iou(image_cm))
    report = summarize(cm, per_image)
    report["resolution"] = "model input"
    return report
