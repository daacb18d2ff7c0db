"""tf.data input pipelines: decode, resize to the model size, augment (:mod:`navseg_keras.data.augment`),
batch, prefetch.

Training order and augmentation are functions of ``(seed, epoch, position)`` only: each epoch
draws its own permutation and every element its own stateless random seed. A resumed run
therefore sees exactly the batches an uninterrupted run would have seen from that epoch on.
"""

import numpy as np

from navseg_keras.data.augment import AugmentConfig, augment
from navseg_keras.lite.core.datasets import DatasetError
from navseg_keras.lite.core.labels import VOID
from navseg_keras.tfkeras import tf

AUTOTUNE = tf.data.AUTOTUNE


def decode_like_opencv(data, channels):
    """Decodes image bytes to the pixels ``navseg_keras.lite.core.datasets.read_rgb`` (OpenCV) gives.

    JPEG through the accurate integer DCT (libjpeg's default, OpenCV's; TensorFlow's default
    differs by up to 14 levels); PNG and BMP are lossless either way; EXIF orientation is ignored
    by both. tests/reliability/test_checks_before_work.py holds the two to equal pixels.
    """
    return tf.cond(tf.io.is_jpeg(data),
                   lambda: tf.io.decode_jpeg(data, channels=channels, dct_method="INTEGER_ACCURATE"),
                   lambda: tf.io.decode_image(data, channels=channels, expand_animations=False))


def _decode_labels(mask_bytes, mask_format, lut):
    if mask_format == "kitti_rgb":
        rgb = tf.io.decode_png(mask_bytes, channels=3)
        red, blue = rgb[..., 0] > 127, rgb[..., 2] > 127
        labels = tf.where(red & blue, 1, tf.where(red, 0, VOID))
        return tf.cast(labels, tf.uint8)[..., None]
    ids = decode_like_opencv(mask_bytes, 1)
    return tf.gather(lut, tf.cast(ids, tf.int32))


def make_loader(split, size):
    """Returns a function ``(image_path, mask_path) -> (image float32 [0, 1], labels uint8 HxW)``."""
    lut = tf.constant(split.label_map.lut(), tf.uint8)
    height, width = size

    def load(image_path, mask_path):
        image = decode_like_opencv(tf.io.read_file(image_path), 3)
        image.set_shape((None, None, 3))
        image = tf.image.resize(tf.image.convert_image_dtype(image, tf.float32), (height, width),
                                method="bilinear")
        labels = _decode_labels(tf.io.read_file(mask_path), split.mask_format, lut)
        labels.set_shape((None, None, 1))
        labels = tf.image.resize(labels, (height, width), method="nearest")
        image.set_shape((height, width, 3))
        return image, tf.reshape(labels, (height, width))

    return load


def epoch_steps(count, batch_size, steps_per_epoch=0):
    """Steps in one epoch: one pass over ``count`` pairs in full batches, or ``steps_per_epoch``."""
    return steps_per_epoch or count // batch_size


def epoch_order(count, seed, first_epoch, epochs, length=None):
    """Indices of the elements for epochs ``first_epoch .. epochs - 1``, ``length`` per epoch.

    Each epoch is a permutation of the ``count`` elements, drawn from its own generator; an epoch
    longer than ``count`` (a few labelled frames with ``train.steps_per_epoch``) continues with
    further permutations from the same generator.
    """
    length = count if length is None else length
    epochs_order = []
    for epoch in range(first_epoch, epochs):
        rng = np.random.default_rng([seed, epoch])
        passes = [rng.permutation(count) for _ in range(-(-length // count))]
        epochs_order.append(np.concatenate(passes)[:length])
    return np.concatenate(epochs_order).astype(np.int64)


def mix_order(counts, shares, seed, first_epoch, epochs, length):
    """``(dataset, index)`` of each element for epochs ``first_epoch .. epochs - 1`` of a mix.

    Each epoch holds ``length`` elements, split over the datasets by ``shares`` (largest
    remainder, so a 420-frame set gets its share however small it is against the others) and
    shuffled; each dataset's elements walk permutations of its pairs, drawn per epoch. Both are
    functions of ``(seed, epoch)``, so a resumed run sees the same stream.
    """
    datasets, indices = [], []
    for epoch in range(first_epoch, epochs):
        exact = np.asarray(shares, np.float64) * length
        quotas = np.floor(exact).astype(np.int64)
        quotas[np.argsort(quotas - exact)[:length - quotas.sum()]] += 1
        rng = np.random.default_rng([seed, epoch])
        chosen = rng.permutation(np.repeat(np.arange(len(counts)), quotas))
        index = np.empty(length, np.int64)
        for dataset, count in enumerate(counts):
            where = np.flatnonzero(chosen == dataset)
            index[where] = epoch_order(count, seed * 1000 + dataset + 1, epoch, epoch + 1, len(where))
        datasets.append(chosen)
        indices.append(index)
    return np.concatenate(datasets).astype(np.int64), np.concatenate(indices)


def train_dataset(splits, size, batch_size, seed, epochs, first_epoch=0, augment_config=None, steps_per_epoch=0,
                  keep_clean=False, shares=None):
    """The training stream for epochs ``first_epoch .. epochs - 1`` (use with steps_per_epoch).

    ``splits`` is one split or a list of them (one per dataset of a mix, each decoded with its own
    label grouping, drawn by ``shares``: equal by default). Each epoch holds as many full batches
    as the splits' pairs fill together (the remainder is dropped, so every step has the same batch
    size and the stream is the same whatever the resume point), or ``steps_per_epoch`` batches
    when that is set. With ``keep_clean`` each batch is ``(images, labels, clean images)``, the last
    without the photometric augmentation.
    """
    augment_config = AugmentConfig() if augment_config is None else augment_config
    splits = splits if isinstance(splits, (list, tuple)) else [splits]
    counts = [len(split.pairs) for split in splits]
    steps = epoch_steps(sum(counts), batch_size, steps_per_epoch)
    if steps == 0:
        raise DatasetError(f"train.batch_size={batch_size} exceeds the {sum(counts)} training pairs of "
                         f"{', '.join(split.where for split in splits)}; lower train.batch_size or set "
                         "train.steps_per_epoch")
    length = steps * batch_size
    if len(splits) == 1:
        datasets, order = np.zeros((epochs - first_epoch) * length, np.int64), \
            epoch_order(counts[0], seed, first_epoch, epochs, length)
    else:
        shares = shares or [1 / len(splits)] * len(splits)
        datasets, order = mix_order(counts, shares, seed, first_epoch, epochs, length)
    offsets = np.cumsum([0, *counts[:-1]])
    positions = np.arange(first_epoch * length, epochs * length, dtype=np.int64)
    image_paths = tf.constant([p[0] for split in splits for p in split.pairs])
    mask_paths = tf.constant([p[1] for split in splits for p in split.pairs])
    loaders = [make_loader(split, size) for split in splits]

    def load(dataset, index):
        image_path, mask_path = tf.gather(image_paths, index), tf.gather(mask_paths, index)
        if len(loaders) == 1:
            return loaders[0](image_path, mask_path)
        return tf.switch_case(tf.cast(dataset, tf.int32),
                              [lambda loader=loader: loader(image_path, mask_path) for loader in loaders])

    def element(dataset, index, position):
        image, labels = load(dataset, index)
        if not augment_config.enabled:
            return (image, labels, image) if keep_clean else (image, labels)
        element_seed = tf.stack([tf.constant(seed, tf.int64), position])
        return augment(image, labels, element_seed, augment_config, keep_clean)

    ds = tf.data.Dataset.from_tensor_slices((datasets, order + offsets[datasets], positions))
    ds = ds.map(element, num_parallel_calls=AUTOTUNE, deterministic=True)
    return ds.batch(batch_size, drop_remainder=True).prefetch(AUTOTUNE), steps


def eval_dataset(split, size, batch_size, cache=True):
    """Validation pairs in file order, decoded once and cached in memory."""
    paths = tf.data.Dataset.from_tensor_slices(([p[0] for p in split.pairs], [p[1] for p in split.pairs]))
    ds = paths.map(make_loader(split, size), num_parallel_calls=AUTOTUNE, deterministic=True)
    if cache:
        ds = ds.cache()
    return ds.batch(batch_size).prefetch(AUTOTUNE)
