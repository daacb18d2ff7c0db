"""Training images per second of navseg-128, navseg-128 masked by L1FilterPruning (the callback's
fine-tuning), navseg-64 (the training command's structural fine-tuning) and ENet in one run,
with ratios; and
navseg-128 through the tf.data pipeline with the training augmentation off and on.

    python bench/train_speed.py [--size 512x256] [--batch 8] [--steps 6] [--rounds 2]
    python bench/train_speed.py --variants [--rounds 4]    # ways to train faster, side by side
    python bench/train_speed.py --skip-models              # only the augmentation comparison

``--variants`` trains navseg-128 on one fixed batch in five ways, alternated over ``rounds``:
Keras's own BatchNormalization and 1x1 Conv2D training paths; the fused batch norm and the
matrix-product 1x1 convolution the blocks use (the default); that with
``steps_per_execution=4``; with XLA (``jit_compile=True``); and Keras's ``mixed_bfloat16``
policy. Prints each one's median and best round and its ratio to Keras's layers, and the loss
after the same steps from the same weights (a check that each variant trains the same way).

Synthetic scenes, Adam, the masked cross-entropy and the Table 2 metrics, as in training; the
first steps (graph tracing) are excluded. Prints images/s per model and each model's ratio to ENet;
then the pipeline's images/s without augmentation, with the paper's (scale and crop, flip, colour
jitter) and with all of ``data.augment`` (the default), alternated over ``rounds`` in changing
order, the median of each and their ratios.
"""

import argparse
import contextlib
import time

import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="512x256", help="WIDTHxHEIGHT of the model and its batches")
    parser.add_argument("--batch", type=int, default=8, help="images a training step")
    parser.add_argument("--steps", type=int, default=6, help="timed steps of each variant and round")
    parser.add_argument("--rounds", type=int, default=2, help="alternations of augmentation off and on")
    parser.add_argument("--skip-models", action="store_true", help="only the augmentation comparison")
    parser.add_argument("--variants", action="store_true", help="only the ways to train faster")
    args = parser.parse_args()
    if args.variants:
        return training_variants(*parse_size_arg(args.size), args)
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.core.synthetic import generate_scene
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.tfkeras import keras, tf
    from navseg_keras.training.losses import MaskedSparseCrossEntropy
    from navseg_keras.training.metrics import fit_metrics

    height, width = parse_size(args.size, "--size")
    scenes = [generate_scene(i, height, width) for i in range(args.batch)]
    images = np.stack([s[0] for s in scenes]).astype(np.float32) / 255.0
    masks = np.stack([s[1] for s in scenes])
    data = tf.data.Dataset.from_tensors((images, masks)).repeat()
    from navseg_keras.training.prune_callback import L1FilterPruning

    results = {}
    for name, build in () if args.skip_models else (
            ("navseg128", lambda: build_navseg((height, width, 3), width=128)),
            # navseg-128 with stage 3 halved by the callback: the masked fine-tuning of a plain model.fit
            ("navseg128 masked", lambda: build_navseg((height, width, 3), width=128)),
            ("navseg64", lambda: build_navseg((height, width, 3), width=64)),
            ("enet", lambda: build_enet((height, width, 3)))):
        model = build()
        model.compile(keras.optimizers.Adam(1e-3), MaskedSparseCrossEntropy(), metrics=fit_metrics(),
                      jit_compile=False)
        callbacks = [L1FilterPruning(at_epoch=0)] if name == "navseg128 masked" else []
        model.fit(data, steps_per_epoch=2, epochs=1, verbose=0, callbacks=callbacks)  # trace and warm up
        start = time.perf_counter()
        model.fit(data, steps_per_epoch=args.steps, epochs=1, verbose=0)
        results[name] = args.steps * args.batch / (time.perf_counter() - start)
    for name, rate in results.items():
        print(f"{name:<17} {rate:7.2f} images/s at {width}x{height}, batch {args.batch}; "
              f"x{rate / results['enet']:.2f} ENet's rate")
    augmentation_rates(height, width, args)


def parse_size_arg(text):
    from navseg_keras.lite.core.sizes import parse_size

    return parse_size(text, "--size")


@contextlib.contextmanager
def keras_training_paths():
    """Builds and traces with Keras's own BatchNormalization and Conv2D training steps."""
    from navseg_keras.model.layers.common import FusedBatchNormalization, PointwiseConv2D
    from navseg_keras.tfkeras import keras

    saved = FusedBatchNormalization.call, PointwiseConv2D.call
    FusedBatchNormalization.call = keras.layers.BatchNormalization.call
    PointwiseConv2D.call = lambda self, inputs, training=None: keras.layers.Conv2D.call(self, inputs)
    try:
        yield
    finally:
        FusedBatchNormalization.call, PointwiseConv2D.call = saved


@contextlib.contextmanager
def dtype_policy(name):
    from navseg_keras.tfkeras import keras

    keras.mixed_precision.set_global_policy(name)
    try:
        yield
    finally:
        keras.mixed_precision.set_global_policy("float32")


def training_variants(height, width, args):
    """navseg-128 trained in several ways on one batch, alternated; medians, best rounds, ratios."""
    from navseg_keras.lite.core.synthetic import generate_scene
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.tfkeras import keras, tf
    from navseg_keras.training.losses import MaskedSparseCrossEntropy
    from navseg_keras.training.metrics import fit_metrics

    scenes = [generate_scene(i, height, width) for i in range(args.batch)]
    images = np.stack([s[0] for s in scenes]).astype(np.float32) / 255.0
    masks = np.stack([s[1] for s in scenes])
    data = tf.data.Dataset.from_tensors((images, masks)).repeat()
    variants = {  # name: (context to build and trace in, compile arguments)
        "keras layers": (keras_training_paths, {}),
        "fused BN + matmul 1x1 (default)": (contextlib.nullcontext, {}),
        "default + steps_per_execution=4": (contextlib.nullcontext, {"steps_per_execution": 4}),
        "default + XLA": (contextlib.nullcontext, {"jit_compile": True}),
        "mixed_bfloat16": (lambda: dtype_policy("mixed_bfloat16"), {}),
    }
    models, losses = {}, {}
    for name, (context, compile_args) in variants.items():
        with context():
            keras.utils.set_random_seed(0)
            model = build_navseg((height, width, 3), width=128)
            model.compile(keras.optimizers.Adam(1e-3), MaskedSparseCrossEntropy(), metrics=fit_metrics(),
                          **{"jit_compile": False, **compile_args})
            history = model.fit(data, steps_per_epoch=4, epochs=1, verbose=0)  # trace; the loss after 4 steps
        models[name], losses[name] = model, history.history["loss"][-1]
    rates = {name: [] for name in models}
    order = list(models)
    for round_index in range(args.rounds):
        for name in order if round_index % 2 == 0 else order[::-1]:
            start = time.perf_counter()
            models[name].fit(data, steps_per_epoch=args.steps, epochs=1, verbose=0)
            rates[name].append(args.steps * args.batch / (time.perf_counter() - start))
    base = float(np.median(rates["keras layers"]))
    print(f"navseg128 training at {width}x{height}, batch {args.batch}, {args.steps} steps per round, "
          f"{args.rounds} rounds in alternating order")
    for name, values in rates.items():
        median = float(np.median(values))
        print(f"{name:<34} median {median:6.2f} images/s (best {max(values):6.2f}); x{median / base:.2f} "
              f"Keras's layers; loss after 4 steps {losses[name]:.4f}; rounds " +
              " ".join(f"{v:.2f}" for v in values))


def augmentation_rates(height, width, args):
    """navseg-128 fit on the tf.data stream of a synthetic split, augmentation off and on, alternated."""
    import tempfile

    from navseg_keras.data.augment import AugmentConfig
    from navseg_keras.data.pipeline import train_dataset
    from navseg_keras.lite.core.datasets import find_split, validate_split
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.tfkeras import keras
    from navseg_keras.training.losses import MaskedSparseCrossEntropy
    from navseg_keras.training.metrics import fit_metrics

    count = args.batch * (args.steps + 2)
    with tempfile.TemporaryDirectory() as cache:
        split = validate_split(find_split(f"synthetic:{cache}", "train", synthetic_count=count,
                                          synthetic_size=(height, width)))
        model = build_navseg((height, width, 3), width=128)
        model.compile(keras.optimizers.Adam(1e-3), MaskedSparseCrossEntropy(), metrics=fit_metrics(),
                      jit_compile=False)
        # "paper": the journal version's augmentation alone (scale and crop, flip, colour jitter).
        paper_only = dict(colour_temperature=0, dark_probability=0, noise_probability=0, blur_probability=0,
                          jpeg_probability=0, warp_probability=0)
        settings = {"off": AugmentConfig(enabled=False), "paper": AugmentConfig(**paper_only), "on": AugmentConfig()}
        streams = {key: train_dataset(split, (height, width), args.batch, 0, 1000, 0, config)[0].repeat()
                   for key, config in settings.items()}
        for stream in streams.values():
            model.fit(stream, steps_per_epoch=2, epochs=1, verbose=0)  # trace, and fill the prefetch
        rates = {key: [] for key in streams}
        order = list(streams)
        for round_index in range(args.rounds):
            # Every other round in reverse order, so no setting always runs first or last.
            for key in order if round_index % 2 == 0 else order[::-1]:
                start = time.perf_counter()
                model.fit(streams[key], steps_per_epoch=args.steps, epochs=1, verbose=0)
                rates[key].append(args.steps * args.batch / (time.perf_counter() - start))
    rate = {key: float(np.median(values)) for key, values in rates.items()}
    print("per round, images/s: " + "; ".join(f"{key} " + " ".join(f"{v:.2f}" for v in values)
                                            for key, values in rates.items()))
    print(f"navseg128 through tf.data at {width}x{height}, batch {args.batch}, median of {args.rounds} rounds: "
          f"augmentation off {rate['off']:.2f} images/s, the paper's only {rate['paper']:.2f}, all (the default) "
          f"{rate['on']:.2f}; all / off = {rate['on'] / rate['off']:.3f}, all / paper's = {rate['on'] / rate['paper']:.3f}")


if __name__ == "__main__":
    main()
