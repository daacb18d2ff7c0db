"""What one 1x1 convolution costs in fp32 and int8 on LiteRT, by width, with and without Intel AMX.

    python experiments/investigations/int8_kernels.py [--runs 30] [--threads 2] [--no-amx]

For each shape (the resolutions and widths navseg's layers have at 512x256) it exports a chain
of 1 and of 21 identical 1x1 convolutions, fp32 and int8, times all of them interleaved, and
prints the cost of one convolution, (t21 - t1) / 20, so that the graph's input and output do not
count. On a CPU with AMX it then reruns itself in a child process that keeps XNNPACK off AMX
(``--no-amx``; XNNPACK chooses its kernels once per process), and prints each int8 cost against
that process's own fp32 cost.
"""

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

# (height, width, channels): stage 5 and the initial block's resolution, stage 2 and 4's, stage 3's.
SHAPES = ((128, 256, 16), (128, 256, 32), (128, 256, 64), (64, 128, 16), (64, 128, 64), (32, 64, 64),
          (32, 64, 128))
CHAIN = 21


def export_chains(folder):
    from navseg_keras.export import convert
    from navseg_keras.tfkeras import keras

    keras.utils.set_random_seed(0)
    for shape in SHAPES:
        calibration = np.random.default_rng(0).uniform(size=(4, *shape)).astype(np.float32)
        for length in (1, CHAIN):
            inputs = keras.Input(shape)
            x = inputs
            for _ in range(length):
                x = keras.layers.Conv2D(shape[-1], 1, activation="relu")(x)
            model = keras.Model(inputs, x)
            for quant in ("fp32", "int8"):
                data = convert(model, quant, calibration if quant == "int8" else None)
                (Path(folder) / f"{'x'.join(map(str, shape))}_{length}_{quant}.tflite").write_bytes(data)


def report(median_us):
    from navseg_keras.lite.runtime import amx

    print(f"XNNPACK on Intel AMX: {amx.amx_state()}; one 1x1 convolution, relu fused, p50")
    print(f"{'H x W x C':<14} {'fp32 us':>8} {'GMAC/s':>7} {'int8 us':>8} {'GMAC/s':>7} {'int8/fp32':>9}")
    for shape in SHAPES:
        key = "x".join(map(str, shape))
        cost = {q: (median_us[f"{key}_{CHAIN}_{q}"] - median_us[f"{key}_1_{q}"]) / (CHAIN - 1) for q in ("fp32", "int8")}
        macs = shape[0] * shape[1] * shape[2] * shape[2]
        print(f"{key:<14} {cost['fp32']:>8.1f} {macs / cost['fp32'] / 1e3:>7.1f} {cost['int8']:>8.1f} "
              f"{macs / cost['int8'] / 1e3:>7.1f} {cost['int8'] / cost['fp32']:>9.2f}")


def main():
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag
    from navseg_keras.lite.runtime.interleaved import time_all

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--threads", type=int, default=2)
    add_no_amx_flag(parser)
    parser.add_argument("--folder", help=argparse.SUPPRESS)  # the child reuses the parent's files
    args = parser.parse_args()
    from navseg_keras.lite.runtime import amx

    apply_no_amx_flag(args)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.folder or tmp
        if not args.folder:
            export_chains(folder)
        report(time_all(folder, args.threads, args.runs))
        if amx.amx_state() == "used":
            print("\nthe same files, XNNPACK kept off AMX (--no-amx, a child process):", flush=True)
            subprocess.run([sys.executable, __file__, "--runs", str(args.runs), "--threads", str(args.threads),
                            "--folder", folder, "--no-amx"], check=True)


if __name__ == "__main__":
    main()
