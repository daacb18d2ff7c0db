"""Training augmentation for the conditions a site robot meets, on tf.image, stateless and seeded.

Geometric (applied to image and labels alike): random scale and crop (with an aspect-ratio
jitter, since cameras stretch frames differently), horizontal flip, a small camera roll and a
pitch / height change (one projective warp), and a lens's barrel or pincushion distortion
(pixels brought in from outside the frame are void in the labels). Photometric (image only):
brightness, contrast, saturation, hue, grey frames, white balance (colour temperature and a green-magenta tint),
exposure gamma, a low-light draw (gain and gamma down to night), vignetting, sensor noise, blur
and JPEG compression. The camera keys added for the general model (``aspect_jitter``, ``tint``,
``gamma``, ``vignette_*``, ``distortion_*``, ``hue``, ``grayscale_probability``) default to off, so the CamVid recipes are unchanged. Fog, snow, frost, elastic, pixelate, spatter and zoom / glass blur are left out on
purpose: the robustness benchmark reports them as unseen (``navseg_keras.lite.scoring.corruptions.UNSEEN``).

Every draw comes from the element's stateless seed, so an epoch's batches are a function of
``(seed, epoch, position)`` and a resumed run sees the batches an uninterrupted one would.
"""

import math

from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.recipe import AugmentConfig  # noqa: F401  (the schema, TensorFlow-free; read here)
from navseg_keras.tfkeras import tf


def _uniform(seed, low, high):
    return tf.random.stateless_uniform((), seed, low, high)


def _happens(seed, probability):
    return tf.random.stateless_uniform((), seed) < probability


def _warp_matrix(height, width, angle, shift):
    """The output -> input projective map of a roll by ``angle`` (radians) and a pitch moving the
    horizon by ``shift`` pixels, as ImageProjectiveTransformV3's 8 parameters."""
    h, w = float(height), float(width)
    spread = 0.5 * shift * w / h
    # The pitch: the frame's corners go to [(-spread, shift), (w + spread, shift), (w, h), (0, h)].
    # Its inverse maps those back; solved as the 8 unknowns of a homography.
    src = [(-spread, shift), (w + spread, shift), (w, h), (0.0, h)]
    dst = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
    rows, rhs = [], []
    for (x, y), (u, v) in zip(src, dst, strict=True):
        rows.append(tf.stack([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]))
        rows.append(tf.stack([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]))
        rhs += [u, v]
    zero = tf.zeros_like(shift)
    rows = [tf.cast(r + zero, tf.float32) for r in rows]
    solution = tf.linalg.solve(tf.stack(rows), tf.reshape(tf.stack([tf.cast(r + zero, tf.float32) for r in rhs]),
                                                          (8, 1)))
    pitch_inverse = tf.reshape(tf.concat([solution[:, 0], [1.0]], 0), (3, 3))
    cos, sin = tf.cos(angle), tf.sin(angle)
    cx, cy = w / 2, h / 2
    # The roll's inverse about the centre: input = R^-1 (output - c) + c.
    roll_inverse = tf.stack([[cos, sin, cx - cos * cx - sin * cy],
                             [-sin, cos, cy + sin * cx - cos * cy],
                             [0.0, 0.0, 1.0]])
    matrix = tf.matmul(pitch_inverse, roll_inverse)
    matrix = matrix / matrix[2, 2]
    return tf.reshape(matrix, (9,))[:8]


def _warp(image, labels, transform):
    height, width = image.shape[0], image.shape[1]
    transforms = transform[None]
    image = tf.raw_ops.ImageProjectiveTransformV3(
        images=image[None], transforms=transforms, output_shape=[height, width], fill_value=0.0,
        interpolation="BILINEAR", fill_mode="CONSTANT")[0]
    labels = tf.raw_ops.ImageProjectiveTransformV3(
        images=tf.cast(labels, tf.float32)[None, ..., None], transforms=transforms, output_shape=[height, width],
        fill_value=float(VOID), interpolation="NEAREST", fill_mode="CONSTANT")[0, ..., 0]
    return image, tf.cast(labels, tf.uint8)


def _gaussian_blur(image, sigma, radius=3):
    taps = tf.range(-radius, radius + 1, dtype=tf.float32)
    kernel = tf.exp(-0.5 * tf.square(taps / sigma))
    kernel = kernel / tf.reduce_sum(kernel)
    channels = image.shape[-1]
    horizontal = tf.tile(tf.reshape(kernel, (1, -1, 1, 1)), (1, 1, channels, 1))
    vertical = tf.tile(tf.reshape(kernel, (-1, 1, 1, 1)), (1, 1, channels, 1))
    out = tf.nn.depthwise_conv2d(image[None], horizontal, (1, 1, 1, 1), "SAME")
    return tf.nn.depthwise_conv2d(out, vertical, (1, 1, 1, 1), "SAME")[0]


def augment(image, labels, seed, config, keep_clean=False):
    """Augments one ``(image float32 [0, 1] HxWx3, labels uint8 HxW)`` pair; ``seed`` is a stateless [2] seed.

    With ``keep_clean`` it returns ``(image, labels, clean)``: ``clean`` is the frame after the
    geometric steps only, the view a distillation teacher sees (``distill.teacher_sees: clean``).
    """
    seeds = tf.random.experimental.stateless_split(seed, 32)
    image, labels = _geometric(image, labels, seeds, config)
    augmented = _photometric(image, seeds, config)
    return (augmented, labels, image) if keep_clean else (augmented, labels)


def _geometric(image, labels, seeds, config):
    height, width = image.shape[0], image.shape[1]
    if config.scale_max > config.scale_min or config.scale_min != 1.0 or config.aspect_jitter:
        # Zoom in by ``scale``: crop a window 1 / scale of the frame, then resize it to the frame
        # (cheaper than resizing the whole frame up and cropping, and the same view). The aspect
        # jitter stretches one axis against the other; neither window side exceeds the frame.
        scale = _uniform(seeds[0], config.scale_min, config.scale_max)
        scales = tf.stack([scale, scale])
        if config.aspect_jitter:
            stretch = tf.exp(_uniform(seeds[24], -1.0, 1.0) * math.log(1 + config.aspect_jitter))
            scales = tf.maximum(scales * tf.stack([tf.sqrt(stretch), 1 / tf.sqrt(stretch)]), 1.0)
        window = tf.cast(tf.math.floor(tf.constant([height, width], tf.float32) / scales), tf.int32)
        offset = tf.cast(tf.random.stateless_uniform((2,), seeds[1]) * tf.cast(
            tf.constant([height, width]) - window + 1, tf.float32), tf.int32)
        image = tf.image.resize(image[offset[0]:offset[0] + window[0], offset[1]:offset[1] + window[1]],
                                (height, width), method="bilinear")
        labels = tf.image.resize(labels[offset[0]:offset[0] + window[0], offset[1]:offset[1] + window[1], None],
                                 (height, width), method="nearest")[..., 0]
        image.set_shape((height, width, 3))
        labels.set_shape((height, width))
    if config.flip:
        flip = _happens(seeds[2], 0.5)
        image = tf.where(flip, image[:, ::-1], image)
        labels = tf.where(flip, labels[:, ::-1], labels)
    if config.warp_probability and (config.roll_degrees or config.pitch):
        angle = _uniform(seeds[3], -config.roll_degrees, config.roll_degrees) * (math.pi / 180)
        shift = _uniform(seeds[4], -config.pitch, config.pitch) * height
        image, labels = tf.cond(_happens(seeds[5], config.warp_probability),
                                lambda: _warp(image, labels, _warp_matrix(height, width, angle, shift)),
                                lambda: (image, labels))
    if config.distortion_probability and config.distortion:
        k = _uniform(seeds[25], -config.distortion, config.distortion)
        image, labels = tf.cond(_happens(seeds[26], config.distortion_probability),
                                lambda: _lens_distortion(image, labels, k), lambda: (image, labels))
    return image, labels


def _radius_squared(height, width):
    """Each pixel's squared distance from the centre, 1 at the corners."""
    ys = (tf.range(height, dtype=tf.float32) + 0.5) / height * 2 - 1
    xs = (tf.range(width, dtype=tf.float32) + 0.5) / width * 2 - 1
    return (ys[:, None] ** 2 + xs[None, :] ** 2) / 2, ys, xs


def _lens_distortion(image, labels, k):
    """Radial distortion ``source = p (1 + k r^2)``: bilinear for the image, nearest for the labels,
    void where the source falls outside the frame."""
    height, width = image.shape[0], image.shape[1]
    r2, ys, xs = _radius_squared(height, width)
    factor = 1 + k * r2
    sy = ((ys[:, None] * factor + 1) / 2 * height - 0.5)
    sx = ((xs[None, :] * factor + 1) / 2 * width - 0.5)
    inside = (sy >= -0.5) & (sy <= height - 0.5) & (sx >= -0.5) & (sx <= width - 0.5)
    y0, x0 = tf.floor(sy), tf.floor(sx)
    wy, wx = (sy - y0)[..., None], (sx - x0)[..., None]

    def at(y, x):
        y = tf.clip_by_value(tf.cast(y, tf.int32), 0, height - 1)
        x = tf.clip_by_value(tf.cast(x, tf.int32), 0, width - 1)
        return tf.stack([y, x], axis=-1)

    top = tf.gather_nd(image, at(y0, x0)) * (1 - wx) + tf.gather_nd(image, at(y0, x0 + 1)) * wx
    bottom = tf.gather_nd(image, at(y0 + 1, x0)) * (1 - wx) + tf.gather_nd(image, at(y0 + 1, x0 + 1)) * wx
    warped = tf.where(inside[..., None], top * (1 - wy) + bottom * wy, 0.0)
    nearest = tf.gather_nd(labels, at(tf.round(sy), tf.round(sx)))
    warped_labels = tf.where(inside, nearest, tf.constant(VOID, tf.uint8))
    warped.set_shape((height, width, 3))
    warped_labels.set_shape((height, width))
    return warped, warped_labels


def _photometric(image, seeds, config):
    height, width = image.shape[0], image.shape[1]
    if config.brightness:
        image = tf.image.stateless_random_brightness(image, config.brightness, seeds[6])
    if config.contrast:
        image = tf.image.stateless_random_contrast(image, 1 - config.contrast, 1 + config.contrast, seeds[7])
    if config.saturation:
        image = tf.image.stateless_random_saturation(image, 1 - config.saturation, 1 + config.saturation, seeds[8])
    if config.hue:
        image = tf.image.stateless_random_hue(image, config.hue, seeds[20])
    image = tf.clip_by_value(image, 0.0, 1.0)
    if config.grayscale_probability:
        grey = tf.image.grayscale_to_rgb(tf.image.rgb_to_grayscale(image))
        image = tf.cond(_happens(seeds[21], config.grayscale_probability), lambda: grey, lambda: image)
    if config.colour_temperature or config.tint:
        t = _uniform(seeds[9], -config.colour_temperature, config.colour_temperature)
        g = _uniform(seeds[27], -config.tint, config.tint) if config.tint else 0.0
        image = tf.clip_by_value(image * tf.stack([1 + t, 1.0 + g, 1 - t]), 0.0, 1.0)
    if config.gamma:
        gamma = tf.exp(_uniform(seeds[28], -1.0, 1.0) * math.log(1 + config.gamma))
        image = tf.pow(image, gamma)
    if config.dark_probability:
        gain = _uniform(seeds[10], config.dark_gain_min, 0.7)
        gamma = _uniform(seeds[11], 1.2, config.dark_gamma_max)
        image = tf.cond(_happens(seeds[12], config.dark_probability), lambda: gain * tf.pow(image, gamma),
                        lambda: image)  # tf.cond, not tf.where: frames it skips cost nothing
    if config.vignette_probability and config.vignette_strength:
        strength = _uniform(seeds[29], 0.0, config.vignette_strength)
        falloff = 1 - strength * _radius_squared(height, width)[0][..., None]
        image = tf.cond(_happens(seeds[30], config.vignette_probability), lambda: image * falloff, lambda: image)
    if config.blur_probability and config.blur_sigma:
        sigma = _uniform(seeds[13], 0.3, config.blur_sigma)
        image = tf.cond(_happens(seeds[14], config.blur_probability), lambda: _gaussian_blur(image, sigma),
                        lambda: image)
    if config.noise_probability and config.noise_std:
        sigma = _uniform(seeds[15], 0.0, config.noise_std)
        image = tf.cond(_happens(seeds[17], config.noise_probability),
                        lambda: image + tf.random.stateless_normal(tf.shape(image), seeds[16]) * sigma,
                        lambda: image)
    image = tf.clip_by_value(image, 0.0, 1.0)
    if config.jpeg_probability:
        image = tf.cond(_happens(seeds[18], config.jpeg_probability),
                        lambda: tf.image.stateless_random_jpeg_quality(image, config.jpeg_quality_min, 95, seeds[19]),
                        lambda: image)
        image.set_shape((height, width, 3))
    return image
