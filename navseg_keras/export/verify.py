"""Checking an exported file against its Keras model on real images."""

from pathlib import Path

import numpy as np


def load_images(spec, split_name, size, count, seed=0):
    """Up to ``count`` (images float [0,1], labels) from a dataset split, evenly spaced."""
    from navseg_keras.data.pipeline import eval_dataset
    from navseg_keras.lite.core.datasets import find_split, validate_split

    split = find_split(spec, split_name, synthetic_count=count, synthetic_size=size, synthetic_seed=seed)
    if len(split.pairs) > count:
        picks = np.linspace(0, len(split.pairs) - 1, count).round().astype(int)
        split.pairs = [split.pairs[i] for i in picks]
    split = validate_split(split, skip_bad=True)
    from navseg_keras.lite.core.progress import progress

    images, labels = [], []
    batches = eval_dataset(split, size, 8, cache=False).as_numpy_iterator()
    for batch_images, batch_labels in progress(batches, f"reading {split.where}", total=-(-len(split.pairs) // 8),
                                               unit="batch"):
        images.extend(batch_images)
        labels.extend(batch_labels)
    return np.stack(images), np.stack(labels)


def verify(tflite_path, model, images, labels, num_threads=2, fp16=False, backend="litert"):
    """Agreement of a .tflite file with the Keras model on ``images`` (argmax pixels, IoU);
    ``fp16`` runs the file with fp16 arithmetic (``SegmentationRuntime(fp16=True)``), ``backend``
    on another runtime (``openvino``)."""
    from navseg_keras.lite.core.progress import progress
    from navseg_keras.lite.runtime import SegmentationRuntime
    from navseg_keras.lite.scoring.scores import confusion_matrix, scores

    runtime = SegmentationRuntime(tflite_path, num_threads=num_threads, fp16=fp16, backend=backend)
    keras_labels = np.concatenate([np.asarray(model(images[i:i + 8], training=False)).argmax(-1)
                                   for i in range(0, len(images), 8)])
    tflite_labels = np.stack([runtime.logits(image[None])[0].argmax(-1)
                              for image in progress(images, f"verifying {Path(tflite_path).name}")])
    keep = labels != 255
    return {
        "images": int(len(images)),
        "pixel_agreement": float(np.mean(keras_labels == tflite_labels)),
        "ground_iou_keras": float(scores(confusion_matrix(labels, keras_labels))["ground_iou"]) if keep.any() else None,
        "ground_iou_tflite": float(scores(confusion_matrix(labels, tflite_labels))["ground_iou"]) if keep.any() else None,
    }
