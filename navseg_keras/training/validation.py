"""Validation scores during training: batched through tf.data at the model's input size.

The evaluate command scores at each label's own resolution (:mod:`navseg_keras.lite.scoring.scores`);
training compares its epochs at the model size, which is faster and the same for every epoch.
"""

import numpy as np

from navseg_keras.lite.scoring.scores import confusion_matrix, ground_iou, summarize


def evaluate_keras(model, split, batch_size=8):
    """Table 2 scores of a Keras model on a validated split, at the model's input size."""
    from navseg_keras.data.pipeline import eval_dataset
    from navseg_keras.tfkeras import tf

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


def mean_scores(by_dataset):
    """Each score averaged over the datasets (every dataset counts once, whatever its size)."""
    reports = list(by_dataset.values())
    return {key: float(np.mean([r[key] for r in reports])) for key in reports[0]}


def evaluate_datasets(model, splits, batch_size=8):
    """Table 2 scores on each dataset's split and their mean over datasets, at the model's input size.

    Returns ``{"scores": mean over datasets, "datasets": {name: scores}}``; for one dataset the
    mean is its own scores.
    """
    by_dataset = {split.dataset or split.name: evaluate_keras(model, split, batch_size)["scores"] for split in splits}
    return {"scores": mean_scores(by_dataset), "datasets": by_dataset}


def make_dataset_validation_callback(val_sets):
    """A Keras callback that scores each dataset's val split on its own at the end of every epoch.

    ``val_sets`` maps a dataset name to its eval ``tf.data`` stream. It adds ``val_<name>_<score>``
    for each dataset and ``val_<score>``, the mean over datasets, to the epoch's logs, which the
    callbacks after it read (log.csv, TensorBoard, the progress line, the best checkpoint). Put
    it first in ``callbacks`` and give ``fit`` no ``validation_data``.
    """
    from navseg_keras.tfkeras import keras

    class DatasetValidation(keras.callbacks.Callback):
        def on_epoch_end(self, epoch, logs=None):
            if logs is None:
                return
            by_dataset = {name: self.model.evaluate(ds, verbose=0, return_dict=True) for name, ds in val_sets.items()}
            for name, scores in by_dataset.items():
                logs.update({f"val_{name}_{key}": float(value) for key, value in scores.items()})
            logs.update({f"val_{key}": value for key, value in mean_scores(by_dataset).items()})

    return DatasetValidation()
