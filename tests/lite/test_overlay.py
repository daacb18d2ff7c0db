"""Overlays: the tint lands on the masked pixels only, in either colour order, on uint8 or [0, 1] floats."""

import numpy as np

from navseg_keras.lite.masks.overlay import FALSE_RGB, GROUND_RGB, MISSED_RGB, draw_overlay, overlay


def _float_blend(image, where, colour, alpha=0.45):
    out = image.astype(np.float32)
    out[where] = out[where] * (1 - alpha) + np.asarray(colour, np.float32) * alpha
    return out


def test_overlay_tints_the_mask_alone_within_one_level_of_the_float_blend():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    mask = rng.random((48, 64)) > 0.5
    out = overlay(image, mask.astype(np.uint8))
    assert out.dtype == np.uint8 and np.array_equal(out[~mask], image[~mask])
    assert np.abs(out.astype(np.float32) - _float_blend(image, mask, GROUND_RGB)).max() <= 1
    assert np.array_equal(overlay(image.astype(np.float32) / 255, mask), out)  # floats in [0, 1] alike


def test_errors_against_labels_get_their_own_colours():
    image = np.full((2, 3, 3), 100, np.uint8)
    predicted = np.array([[1, 1, 0], [0, 0, 0]])
    labels = np.array([[1, 0, 1], [0, 0, 0]])
    out = overlay(image, predicted, labels).astype(np.float32)
    for (row, col), colour in (((0, 0), GROUND_RGB), ((0, 1), FALSE_RGB), ((0, 2), MISSED_RGB)):
        assert np.abs(out[row, col] - (100 * 0.55 + 0.45 * np.asarray(colour))).max() <= 1, (row, col)
    assert np.array_equal(out[1], image[1])


def test_draw_overlay_works_in_bgr_and_draws_the_boundary_in_red():
    rng = np.random.default_rng(1)
    frame_bgr = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    mask = np.zeros((40, 50), np.uint8)
    mask[20:] = 1
    out = draw_overlay(frame_bgr, mask, np.full(50, 20))
    rgb = overlay(frame_bgr[..., ::-1], mask)
    assert np.array_equal(out[25:, :, ::-1], rgb[25:]) and np.array_equal(out[:15], frame_bgr[:15])
    assert (out[20, 10] == (0, 0, 255)).all()
