"""Dataset layouts, label groupings, validation errors and the tf.data pipeline."""

import cv2
import numpy as np
import pytest
from conftest import CAMVID, require
from fixtures import camvid_dataset, cityscapes_dataset, folder_dataset, kitti_dataset, write_png

from navseg_keras.data.augment import AugmentConfig, augment
from navseg_keras.data.pipeline import eval_dataset, train_dataset
from navseg_keras.lite.core import labels as L
from navseg_keras.lite.core.datasets import (
    DatasetError,
    class_frequencies,
    find_split,
    read_labels,
    validate_split,
)
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.core.synthetic import generate_scene


def test_synthetic_scenes_are_deterministic_and_exact():
    a_image, a_mask = generate_scene(7, 96, 160)
    b_image, b_mask = generate_scene(7, 96, 160)
    np.testing.assert_array_equal(a_image, b_image)
    np.testing.assert_array_equal(a_mask, b_mask)
    assert a_image.shape == (96, 160, 3) and a_image.dtype == np.uint8
    assert set(np.unique(a_mask)) <= {0, 1}
    other_image, _ = generate_scene(8, 96, 160)
    assert not np.array_equal(a_image, other_image)
    # Ground is below the horizon and present in every scene; the sky row is never ground.
    masks = [generate_scene(s, 64, 128)[1] for s in range(20)]
    assert all(m[0].sum() == 0 and 0.01 < m.mean() < 0.8 for m in masks)
    assert 0.1 < np.mean([m.mean() for m in masks]) < 0.5


def test_folder_layout_binary_masks(tmp_path):
    folder_dataset(tmp_path, count=3)
    split = validate_split(find_split(f"folder:{tmp_path}", "train"))
    assert len(split.pairs) == 3
    labels = read_labels(split.pairs[0][1], split)
    assert set(np.unique(labels)) <= {0, 1}


def test_folder_without_splits_and_with_label_ids(tmp_path):
    write_png(tmp_path / "images" / "a.png", np.zeros((8, 8, 3), np.uint8))
    write_png(tmp_path / "masks" / "a.png", np.array([[0, 5, 9, 7]] * 8, np.uint8).repeat(2, axis=1))
    split = validate_split(find_split(f"folder:{tmp_path}", "val", ground_ids=[5], void_ids=[9]))
    assert read_labels(split.pairs[0][1], split)[0, :8].tolist() == [0, 0, 1, 1, 255, 255, 0, 0]


def test_camvid_grouping(tmp_path):
    camvid_dataset(tmp_path)
    split = validate_split(find_split(f"camvid:{tmp_path}", "train"))
    ids = cv2.imread(split.pairs[0][1], cv2.IMREAD_UNCHANGED)
    labels = read_labels(split.pairs[0][1], split)
    assert np.all(labels[np.isin(ids, [3, 4])] == 1)
    assert np.all(labels[ids == 11] == 255)
    assert np.all(labels[~np.isin(ids, [3, 4, 11])] == 0)


def test_cityscapes_grouping(tmp_path):
    root, ids = cityscapes_dataset(tmp_path)
    split = validate_split(find_split(f"cityscapes:{root}", "train"))
    labels = read_labels(split.pairs[0][1], split)
    for label_id, expected in ((7, 1), (8, 1), (9, 1), (10, 1), (6, 1), (22, 1), (0, 255), (5, 255),
                               (14, 255), (26, 0), (11, 0), (21, 0)):
        if np.any(ids == label_id):
            assert np.all(labels[ids == label_id] == expected), label_id


def test_kitti_road_colours(tmp_path):
    root, mask = kitti_dataset(tmp_path)
    split = validate_split(find_split(f"kitti_road:{root}", "train"))
    assert len(split.pairs) == 1 and "um_road_000000" in split.pairs[0][1]
    labels = read_labels(split.pairs[0][1], split)
    assert np.all(labels[:4] == 255)
    np.testing.assert_array_equal(labels[4:], mask[4:])
    ds = eval_dataset(split, (32, 64), 1, cache=False)
    _, tf_labels = next(iter(ds.as_numpy_iterator()))
    np.testing.assert_array_equal(tf_labels[0], labels)


@pytest.mark.parametrize("damage, message", [
    ("missing_mask", "without a mask"),
    ("truncated", "unreadable or truncated image"),
    ("size", "differs from image size"),
    ("labels", "outside the mapping"),
    ("gray", "grayscale image"),
    ("rgba", "RGBA image"),
])
def test_bad_pairs_are_named_and_counted(tmp_path, damage, message):
    folder_dataset(tmp_path, count=3, splits=("train",))
    images, masks = tmp_path / "train" / "images", tmp_path / "train" / "masks"
    target = images / "f001.png"
    if damage == "missing_mask":
        (masks / "f001.png").unlink()
    elif damage == "truncated":
        data = target.read_bytes()
        target.write_bytes(data[: len(data) // 3])
    elif damage == "size":
        write_png(masks / "f001.png", np.zeros((10, 10), np.uint8))
    elif damage == "labels":
        write_png(masks / "f001.png", np.full((64, 128), 7, np.uint8))
    elif damage == "gray":
        write_png(target, np.zeros((64, 128), np.uint8))
    else:
        write_png(target, np.zeros((64, 128, 4), np.uint8))
    split = find_split(f"folder:{tmp_path}", "train")
    with pytest.raises(DatasetError, match=message) as info:
        validate_split(split)
    assert "1 bad pair(s)" in str(info.value) and "f001.png" in str(info.value)
    split = validate_split(find_split(f"folder:{tmp_path}", "train"), skip_bad=True)
    assert len(split.pairs) == 2 and len(split.skipped) == 1


def test_unknown_kind_and_missing_path(tmp_path):
    with pytest.raises(DatasetError, match="unknown kind 'camvd'"):
        find_split("camvd:/x", "train")
    with pytest.raises(DatasetError, match="not found"):
        find_split(f"camvid:{tmp_path / 'nope'}", "train")


def test_shared_camvid_validates_and_maps():
    root = require(CAMVID)
    split = validate_split(find_split(f"camvid:{root}", "val"))
    assert len(split.pairs) == 101
    frequencies = class_frequencies(split)
    assert 0.3 < frequencies[1] < 0.6  # road + pavement are a large part of urban frames


def _split(tmp_path, count=5):
    folder_dataset(tmp_path, count=count, splits=("train",))
    return validate_split(find_split(f"folder:{tmp_path}", "train"))


def test_training_stream_is_deterministic_and_resumable(tmp_path):
    split = _split(tmp_path)
    first, steps = train_dataset(split, (64, 128), 2, seed=3, epochs=3)
    second, _ = train_dataset(split, (64, 128), 2, seed=3, epochs=3)
    a, b = list(first.as_numpy_iterator()), list(second.as_numpy_iterator())
    assert steps == 2 and len(a) == 6
    for (xa, ya), (xb, yb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(ya, yb)
    resumed, _ = train_dataset(split, (64, 128), 2, seed=3, epochs=3, first_epoch=1)
    for (xa, ya), (xr, yr) in zip(a[steps:], resumed.as_numpy_iterator(), strict=True):
        np.testing.assert_array_equal(xa, xr)
        np.testing.assert_array_equal(ya, yr)
    other, _ = train_dataset(split, (64, 128), 2, seed=4, epochs=1)
    assert not np.array_equal(next(iter(other.as_numpy_iterator()))[0], a[0][0])


def test_epoch_order_is_a_permutation_and_long_epochs_cycle_every_pair():
    from navseg_keras.data.pipeline import epoch_order

    one_pass = epoch_order(5, seed=0, first_epoch=0, epochs=2)
    assert [sorted(epoch) for epoch in one_pass.reshape(2, 5)] == [list(range(5))] * 2
    long = epoch_order(5, seed=0, first_epoch=0, epochs=2, length=12).reshape(2, 12)
    np.testing.assert_array_equal(long[:, :5], one_pass.reshape(2, 5))  # one pass is where a long epoch starts
    for epoch in long:
        assert sorted(epoch[:10]) == sorted(list(range(5)) * 2)  # every pair once per pass
    resumed = epoch_order(5, seed=0, first_epoch=1, epochs=2, length=12)
    np.testing.assert_array_equal(resumed, long[1])


def test_steps_per_epoch_fixes_the_epoch_length(tmp_path):
    split = _split(tmp_path)
    stream, steps = train_dataset(split, (64, 128), 2, seed=3, epochs=2, steps_per_epoch=5)
    assert steps == 5 and len(list(stream.as_numpy_iterator())) == 10


GEOMETRY_ONLY = dict(brightness=0, contrast=0, saturation=0, colour_temperature=0, dark_probability=0,
                     noise_probability=0, blur_probability=0, jpeg_probability=0)


@pytest.mark.parametrize("warp", [0.0, 1.0])
def test_augmentation_moves_image_and_mask_together(warp):
    _, mask = generate_scene(3, 64, 128)
    image = np.repeat(mask[..., None].astype(np.float32), 3, axis=-1)  # the image shows the mask
    config = AugmentConfig(scale_min=1.2, scale_max=1.5, warp_probability=warp, roll_degrees=10, pitch=0.15,
                           **GEOMETRY_ONLY)
    voided = 0
    for seed in range(5):
        out_image, out_labels = augment(image, mask, np.array([seed, 1], np.int64), config)
        out_image, out_labels = out_image.numpy(), out_labels.numpy()
        known = out_labels != VOID
        agree = np.mean((out_image[..., 0][known] > 0.5) == (out_labels[known] == 1))
        assert agree > 0.98, (seed, agree)
        voided += (~known).sum()
    # A warp brings in pixels from outside the frame: void in the labels, never ground or not ground.
    assert (voided > 0) == (warp > 0)


def test_augmentation_is_a_function_of_the_seed_and_darkens_some_frames():
    image, mask = generate_scene(4, 64, 128)
    image = image.astype(np.float32) / 255.0
    config = AugmentConfig(dark_probability=1.0, noise_probability=1.0, blur_probability=1.0, jpeg_probability=1.0)
    a = augment(image, mask, np.array([7, 3], np.int64), config)
    b = augment(image, mask, np.array([7, 3], np.int64), config)
    c = augment(image, mask, np.array([7, 4], np.int64), config)
    assert np.array_equal(a[0].numpy(), b[0].numpy()) and np.array_equal(a[1].numpy(), b[1].numpy())
    assert not np.array_equal(a[0].numpy(), c[0].numpy())
    assert a[0].numpy().mean() < image.mean()  # dark_probability=1: every frame darkened
    assert a[0].shape == image.shape and 0.0 <= a[0].numpy().min() and a[0].numpy().max() <= 1.0


def test_hue_turns_colours_and_grey_frames_lose_them():
    image, mask = generate_scene(4, 64, 128)
    image = image.astype(np.float32) / 255.0
    off = dict(GEOMETRY_ONLY, brightness=0, contrast=0, saturation=0, colour_temperature=0, dark_probability=0,
               scale_max=1.0, flip=False, warp_probability=0)
    grey = augment(image, mask, np.array([1, 2], np.int64), AugmentConfig(grayscale_probability=1.0, **off))[0].numpy()
    assert np.abs(grey[..., 0] - grey[..., 2]).max() < 1e-6 and np.abs(image[..., 0] - image[..., 2]).max() > 0.1
    turned = augment(image, mask, np.array([1, 2], np.int64), AugmentConfig(hue=0.5, **off))[0].numpy()
    # A hue turn keeps each pixel's grey level roughly and changes which channel leads.
    assert np.abs(turned - image).max() > 0.1
    assert np.array_equal(augment(image, mask, np.array([1, 2], np.int64), AugmentConfig(**off))[0].numpy(), image)


def test_augmentation_settings_out_of_range_are_named():
    from navseg_keras.lite.recipe import ConfigError, load_config

    with pytest.raises(ConfigError, match=r"data.augment.dark_probability must be in \[0, 1\], got 1.5"):
        load_config(None, ["data.augment.dark_probability=1.5"])
    with pytest.raises(ConfigError, match="unknown config key data.augment.'nois_std'; did you mean"):
        load_config(None, ["data.augment.nois_std=0.1"])


def test_eval_pipeline_resizes_image_and_mask(tmp_path):
    split = _split(tmp_path, 2)
    images, labels = next(iter(eval_dataset(split, (32, 48), 2).as_numpy_iterator()))
    assert images.shape == (2, 32, 48, 3) and labels.shape == (2, 32, 48)
    assert images.dtype == np.float32 and 0 <= images.min() and images.max() <= 1
    assert set(np.unique(labels)) <= {0, 1}


def test_label_map_lut():
    lut = L.CAMVID.lut()
    assert lut[3] == 1 and lut[4] == 1 and lut[11] == 255 and lut[0] == 0 and lut[12] == L.UNKNOWN


def test_clean_copy_is_the_frame_before_the_photometric_steps(tmp_path):
    """train_dataset(keep_clean=True), the teacher's view for distill.teacher_sees=clean: the
    student's images and labels are those of the plain stream, and the clean copy shares their
    geometry but none of the photometric draws."""
    from dataclasses import replace

    split = _split(tmp_path, count=4)
    config = AugmentConfig(brightness=0.5, dark_probability=1.0, noise_probability=1.0)
    plain, _ = train_dataset(split, (64, 128), 2, seed=3, epochs=1, augment_config=config)
    with_clean, _ = train_dataset(split, (64, 128), 2, seed=3, epochs=1, augment_config=config, keep_clean=True)
    geometry_only = replace(config, brightness=0, contrast=0, saturation=0, colour_temperature=0,
                            dark_probability=0, noise_probability=0, blur_probability=0, jpeg_probability=0)
    reference, _ = train_dataset(split, (64, 128), 2, seed=3, epochs=1, augment_config=geometry_only)
    for (x, y), (xc, yc, clean), (xg, _) in zip(plain.as_numpy_iterator(), with_clean.as_numpy_iterator(),
                                                reference.as_numpy_iterator(), strict=True):
        np.testing.assert_array_equal(x, xc)
        np.testing.assert_array_equal(y, yc)
        np.testing.assert_allclose(clean, xg, atol=1e-6)
        assert np.abs(clean - x).mean() > 0.05  # darkened and noisy in every frame
