"""Image corruptions at five severities, for the robustness benchmark: ImageNet-C's and a site robot's.

The 15 + 4 corruptions of ImageNet-C / Cityscapes-C (Hendrycks and Dietterich 2019; Kamann and
Rother 2020) come from ``imagecorruptions`` (the maintained ``imagecorruptions-imaug`` fork: the
original 1.1.2 fails on numpy 2 and scikit-image 0.19+). Added here, for what a ground robot meets
and those omit: low light and night (gamma, gain, sensor noise, colour cast), glare and
over-exposure, camera roll and pitch (a warp applied to the label too, its new border void), and
water drops on the lens. Every corruption is deterministic per (seed, image, corruption, severity).

A corruption maps ``(image uint8 RGB, labels uint8, severity 1-5, rng)`` to a corrupted pair.
"""

import zlib

import cv2
import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.labels import VOID

SEVERITIES = (1, 2, 3, 4, 5)
IMAGENET_C = ("gaussian_noise", "shot_noise", "impulse_noise", "defocus_blur", "glass_blur", "motion_blur",
              "zoom_blur", "snow", "frost", "fog", "brightness", "contrast", "elastic_transform", "pixelate",
              "jpeg_compression")
IMAGENET_C_EXTRA = ("speckle_noise", "gaussian_blur", "spatter", "saturate")
# Families kept out of training augmentation, reported as unseen.
UNSEEN = ("fog", "snow", "frost", "elastic_transform", "pixelate", "spatter", "zoom_blur", "glass_blur")


class CorruptionError(UserError, ValueError):
    """An unknown corruption name or a severity outside 1-5."""


SEEDED = ("glass_blur", "impulse_noise")  # these take a seed; the others draw from numpy's global generator


def _imagecorruptions(name):
    def apply(image, labels, severity, rng):
        try:
            from imagecorruptions import corrupt
        except ImportError:
            raise CorruptionError("the ImageNet-C corruptions need imagecorruptions: pip install "
                                  "'navseg-keras[robustness]' (or imagecorruptions-imaug)") from None
        seed = int(rng.integers(2**31))
        np.random.seed(seed)
        out = corrupt(image, corruption_name=name, severity=severity, **({"seed": seed} if name in SEEDED else {}))
        return np.ascontiguousarray(np.asarray(out)[: image.shape[0], : image.shape[1], :3], np.uint8), labels
    return apply


def _sensor_noise(image, sigma, rng):
    noisy = image.astype(np.float32) + rng.normal(0.0, sigma, image.shape).astype(np.float32)
    return np.clip(noisy, 0, 255)


def low_light(image, labels, severity, rng):
    """Dusk: a darker exposure (gain, gamma) with the sensor noise a raised gain brings."""
    gain = (0.6, 0.45, 0.35, 0.25, 0.18)[severity - 1]
    gamma = (1.3, 1.6, 1.9, 2.2, 2.5)[severity - 1]
    sigma = (2.0, 3.0, 4.0, 5.0, 6.0)[severity - 1]
    dark = 255.0 * gain * (image.astype(np.float32) / 255.0) ** gamma
    return _sensor_noise(dark, sigma, rng).astype(np.uint8), labels


def night(image, labels, severity, rng):
    """Night under artificial light: very dark, strong noise, and a warm (sodium) or cold (LED) cast."""
    gain = (0.35, 0.25, 0.18, 0.12, 0.08)[severity - 1]
    sigma = (3.0, 4.5, 6.0, 7.5, 9.0)[severity - 1]
    cast = np.array((1.25, 1.0, 0.7) if rng.random() < 0.5 else (0.8, 0.95, 1.25), np.float32)  # RGB
    dark = 255.0 * gain * (image.astype(np.float32) / 255.0) ** 2.2 * cast
    return _sensor_noise(dark, sigma, rng).astype(np.uint8), labels


def overexposure(image, labels, severity, rng):
    """Too much gain (a camera facing a bright sky): highlights clip to white."""
    gain = (1.4, 1.7, 2.0, 2.5, 3.0)[severity - 1]
    return np.clip(image.astype(np.float32) * gain, 0, 255).astype(np.uint8), labels


def glare(image, labels, severity, rng):
    """A low sun in the upper half: a bright bloom, and veiling glare that lifts the whole frame."""
    height, width = image.shape[:2]
    strength = (0.35, 0.5, 0.65, 0.8, 0.95)[severity - 1]
    cy, cx = rng.uniform(0.05, 0.45) * height, rng.uniform(0.1, 0.9) * width
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    radius = (0.25 + 0.1 * severity) * max(height, width)
    bloom = np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * (radius / 2.5) ** 2))
    veil = 0.15 * strength
    lit = image.astype(np.float32) / 255.0
    lit = lit * (1 - veil) + veil + strength * bloom[..., None] * np.array((1.0, 0.95, 0.8), np.float32)
    return (np.clip(lit, 0, 1) * 255).astype(np.uint8), labels


def _warp(image, labels, matrix):
    height, width = image.shape[:2]
    warped = cv2.warpPerspective(image, matrix, (width, height), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    warped_labels = cv2.warpPerspective(labels, matrix, (width, height), flags=cv2.INTER_NEAREST,
                                        borderMode=cv2.BORDER_CONSTANT, borderValue=VOID)
    return warped, warped_labels


def camera_roll(image, labels, severity, rng):
    """The camera rolled by 3 to 15 degrees either way; pixels from outside the frame are void."""
    height, width = image.shape[:2]
    angle = (3, 6, 9, 12, 15)[severity - 1] * (1 if rng.random() < 0.5 else -1)
    matrix = np.vstack([cv2.getRotationMatrix2D((width / 2, height / 2), angle, 1.0), [0, 0, 1]])
    return _warp(image, labels, matrix)


def camera_pitch(image, labels, severity, rng):
    """The camera pitched or mounted at another height: the horizon moves up or down by 4% to 20% of
    the frame, with the perspective of the ground plane changing with it."""
    height, width = image.shape[:2]
    shift = (0.04, 0.08, 0.12, 0.16, 0.2)[severity - 1] * height * (1 if rng.random() < 0.5 else -1)
    spread = 0.5 * shift * width / height  # the far edge narrows or widens as the view tilts
    source = np.float32([[0, 0], [width, 0], [width, height], [0, height]])
    target = np.float32([[-spread, shift], [width + spread, shift], [width, height], [0, height]])
    return _warp(image, labels, cv2.getPerspectiveTransform(source, target))


def lens_drops(image, labels, severity, rng):
    """Water drops on the lens: round patches that show a blurred, shifted and brightened view."""
    height, width = image.shape[:2]
    count = (4, 8, 12, 18, 25)[severity - 1]
    blurred = cv2.GaussianBlur(image, (0, 0), sigmaX=max(3.0, width / 40))
    mask = np.zeros((height, width), np.float32)
    shifted = blurred.copy()
    for _ in range(count):
        radius = int(rng.uniform(0.04, 0.09) * width)
        cx, cy = int(rng.uniform(0, width)), int(rng.uniform(0, height))
        cv2.circle(mask, (cx, cy), radius, 1.0, -1)
        # A drop is a small lens: it shows the scene flipped and shifted, here from above it.
        top, bottom = max(0, cy - 2 * radius), max(1, cy)
        patch = cv2.resize(blurred[top:bottom, max(0, cx - radius):cx + radius + 1][::-1], (2 * radius + 1, 2 * radius + 1))
        y0, x0 = cy - radius, cx - radius
        ys, xs = slice(max(0, y0), min(height, y0 + 2 * radius + 1)), slice(max(0, x0), min(width, x0 + 2 * radius + 1))
        shifted[ys, xs] = patch[ys.start - y0: ys.stop - y0, xs.start - x0: xs.stop - x0]
    mask = cv2.GaussianBlur(mask, (0, 0), sigmaX=2.0)[..., None]
    drops = np.clip(shifted.astype(np.float32) * 1.1 + 12, 0, 255)
    return (image * (1 - mask) + drops * mask).astype(np.uint8), labels


ROBOT = {"low_light": low_light, "night": night, "glare": glare, "overexposure": overexposure,
         "camera_roll": camera_roll, "camera_pitch": camera_pitch, "lens_drops": lens_drops}
# Every corruption the benchmark can apply, by name, listed once.
CORRUPTIONS = {**{name: _imagecorruptions(name) for name in IMAGENET_C + IMAGENET_C_EXTRA}, **ROBOT}
GROUPS = {"imagenet-c": IMAGENET_C, "imagenet-c-extra": IMAGENET_C_EXTRA, "robot": tuple(ROBOT),
          "all": tuple(CORRUPTIONS)}


def resolve_corruptions(names):
    """Corruption names from a comma-separated list of names and groups (``all``, ``robot``, ...)."""
    chosen = []
    for name in (n.strip() for n in names.split(",") if n.strip()):
        if name in GROUPS:
            chosen += [n for n in GROUPS[name] if n not in chosen]
        elif name in CORRUPTIONS:
            chosen += [name] if name not in chosen else []
        else:
            raise CorruptionError(f"--corruptions: unknown corruption {name!r}; valid: {', '.join(GROUPS)} "
                                  f"(groups) or {', '.join(CORRUPTIONS)}")
    if not chosen:
        raise CorruptionError("--corruptions: give at least one corruption or group")
    return chosen


def resolve_severities(text):
    """Severities from ``1,2,3`` or ``1-5``; each must be in 1-5."""
    try:
        if "-" in text:
            low, high = (int(part) for part in text.split("-"))
            values = list(range(low, high + 1))
        else:
            values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise CorruptionError(f"--severities expects numbers such as 1,2,3 or 1-5; got {text!r}") from None
    bad = [v for v in values if v not in SEVERITIES]
    if bad or not values:
        raise CorruptionError(f"--severities {text}: each severity must be one of 1, 2, 3, 4, 5 (got {bad or 'none'})")
    return values


def apply_corruption(name, image, labels, severity, seed, index):
    """``name`` at ``severity`` on one image and its labels; deterministic per (seed, index, name, severity)."""
    if name not in CORRUPTIONS:
        raise CorruptionError(f"unknown corruption {name!r}; valid: {', '.join(CORRUPTIONS)}")
    if severity not in SEVERITIES:
        raise CorruptionError(f"severity {severity!r}: must be one of 1, 2, 3, 4, 5")
    rng = np.random.default_rng([seed, index, zlib.crc32(name.encode()), severity])
    return CORRUPTIONS[name](image, labels, severity, rng)
