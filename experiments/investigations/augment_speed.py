"""Augmentation images per second: the project's tf.image path against albumentations 2.x, side by side.

    python experiments/investigations/augment_speed.py [--data camvid:../shared/datasets/camvid] [--size 512x256] [--frames 96] [--rounds 3]

Both run as training runs them, inside a tf.data map with ``num_parallel_calls=AUTOTUNE`` on the
same decoded frames held in memory (decoding is excluded: both share it): the project's
``augment`` with the general model's settings (configs/general_data.yaml: the robustness set and
the camera changes), and an albumentations ``Compose`` of the same kinds of change (random
resized crop with aspect jitter, flip, roll and pitch, lens distortion, colour jitter, colour
temperature, gamma, dusk, vignetting-like illumination, blur, noise, JPEG) through
``tf.numpy_function``. Alternated over ``rounds`` in changing order; prints each path's median
images/s and the ratio. ``pip install albumentations`` first.
"""

import argparse
import time

import numpy as np


def _albumentations(height, width):
    import albumentations as A

    return A.Compose([
        A.RandomResizedCrop(size=(height, width), scale=(1 / 1.5 ** 2, 1.0),
                            ratio=(width / height / 1.15, width / height * 1.15)),
        A.HorizontalFlip(p=0.5),
        A.Affine(rotate=(-5, 5), translate_percent={"y": (-0.08, 0.08)}, p=0.5),
        A.OpticalDistortion(distort_limit=0.15, p=0.3),
        A.ColorJitter(brightness=0.2, contrast=0.25, saturation=0.25, hue=0.0, p=1.0),
        A.PlanckianJitter(p=1.0),
        A.RandomGamma(gamma_limit=(77, 130), p=1.0),
        A.RandomBrightnessContrast(brightness_limit=(-0.85, -0.3), contrast_limit=0.0, p=0.25),
        A.Illumination(mode="corner", p=0.3),
        A.GaussianBlur(sigma_limit=(0.3, 1.5), p=0.2),
        A.GaussNoise(std_range=(0.0, 0.08), p=0.4),
        A.ImageCompression(quality_range=(40, 95), p=0.2),
    ], seed=0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="synthetic")
    parser.add_argument("--size", default="512x256")
    parser.add_argument("--frames", type=int, default=96)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()

    from navseg_keras.data.augment import augment
    from navseg_keras.data.pipeline import eval_dataset
    from navseg_keras.lite.core.datasets import find_split, validate_split
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.recipe import load_config
    from navseg_keras.tfkeras import tf

    height, width = parse_size(args.size)
    config = load_config("configs/general_data.yaml").data.augment
    split = validate_split(find_split(args.data, "train", synthetic_count=args.frames,
                                      synthetic_size=(height, width)))
    split.pairs = split.pairs[:args.frames]
    images, labels = [], []
    for batch in eval_dataset(split, (height, width), 8, cache=False).as_numpy_iterator():
        images.extend(batch[0])
        labels.extend(batch[1])
    images, labels = np.stack(images), np.stack(labels)
    frames = tf.data.Dataset.from_tensor_slices((images, labels, np.arange(len(images), dtype=np.int64)))
    compose = _albumentations(height, width)

    def ours(image, label, index):
        return augment(image, label, tf.stack([tf.constant(0, tf.int64), index]), config)

    def theirs(image, label, index):
        def run(im, lab):
            out = compose(image=(im * 255).astype(np.uint8), mask=lab)
            return out["image"].astype(np.float32) / 255, out["mask"]

        image, label = tf.numpy_function(run, [image, label], [tf.float32, tf.uint8])
        image.set_shape((height, width, 3))
        label.set_shape((height, width))
        return image, label

    paths = {"tf.image (ours)": ours, "albumentations": theirs}
    rates = {name: [] for name in paths}
    for round_index in range(args.rounds):
        order = list(paths) if round_index % 2 == 0 else list(paths)[::-1]
        for name in order:
            stream = frames.map(paths[name], num_parallel_calls=tf.data.AUTOTUNE).prefetch(tf.data.AUTOTUNE)
            for _ in stream.take(4):  # tracing and warm-up
                pass
            started = time.perf_counter()
            count = sum(1 for _ in stream)
            rates[name].append(count / (time.perf_counter() - started))
    print(f"{len(images)} frames of {args.data} at {width}x{height}, {args.rounds} rounds, tf.data AUTOTUNE")
    for name, values in rates.items():
        print(f"{name:<18} {np.median(values):8.1f} images/s (rounds: {', '.join(f'{v:.1f}' for v in values)})")
    ours_rate, theirs_rate = (np.median(rates[n]) for n in paths)
    print(f"ratio tf.image / albumentations: {ours_rate / theirs_rate:.2f}")


if __name__ == "__main__":
    main()
