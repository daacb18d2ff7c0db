"""Training images per second of navseg-128, navseg-64 and ENet in one run, with ratios.

    python bench/train_speed.py [--size 512x256] [--batch 8] [--steps 6]

Synthetic scenes, Adam, the masked cross-entropy and the Table 2 metrics, as in train.py; the
first steps (graph tracing) are excluded. Prints images/s per model and each model's ratio to ENet.
"""

import argparse
import time

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="512x256")
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--steps", type=int, default=6)
    args = parser.parse_args()
    from navseg_keras.backend import keras, tf
    from navseg_keras.lite.cli import parse_size
    from navseg_keras.lite.synthetic import generate_scene
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.training.losses import MaskedSparseCrossEntropy
    from navseg_keras.training.metrics import fit_metrics

    height, width = parse_size(args.size, "--size")
    scenes = [generate_scene(i, height, width) for i in range(args.batch)]
    images = np.stack([s[0] for s in scenes]).astype(np.float32) / 255.0
    masks = np.stack([s[1] for s in scenes])
    data = tf.data.Dataset.from_tensors((images, masks)).repeat()
    results = {}
    for name, build in (("navseg128", lambda: build_navseg((height, width, 3), width=128)),
                        ("navseg64", lambda: build_navseg((height, width, 3), width=64)),
                        ("enet", lambda: build_enet((height, width, 3)))):
        model = build()
        model.compile(keras.optimizers.Adam(1e-3), MaskedSparseCrossEntropy(), metrics=fit_metrics(),
                      jit_compile=False)
        model.fit(data, steps_per_epoch=2, epochs=1, verbose=0)  # trace and warm up
        start = time.perf_counter()
        model.fit(data, steps_per_epoch=args.steps, epochs=1, verbose=0)
        results[name] = args.steps * args.batch / (time.perf_counter() - start)
    for name, rate in results.items():
        print(f"{name:<10} {rate:7.2f} images/s at {width}x{height}, batch {args.batch}; "
              f"x{rate / results['enet']:.2f} ENet's rate")


if __name__ == "__main__":
    main()
