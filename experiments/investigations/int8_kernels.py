"""What one 1x1 convolution costs in fp32 and int8 on LiteRT, by width, with and without Intel AMX.

    python experiments/investigations/int8_kernels.py [--runs 30] [--threads 2] [--no-amx]
                                                      [--publish docs/reports/latency.md#int8_kernels]
    python experiments/investigations/int8_kernels.py --render-from docs/reports/data/int8_kernels.json

For each shape (the resolutions and widths navseg's layers have at 512x256) it exports a chain
of 1 and of 21 identical 1x1 convolutions, fp32 and int8, times all of them interleaved, and
prints the cost of one convolution, (t21 - t1) / 20, so that the graph's input and output do not
count. On a CPU with AMX it then reruns itself in a child process that keeps XNNPACK off AMX
(``--no-amx``; XNNPACK chooses its kernels once per process), and prints each int8 cost against
that process's own fp32 cost. ``--publish DOC#NAME`` writes every process's int8 / fp32 ratios as a table
into DOC's generated block NAME and keeps them in docs/reports/data/NAME.json.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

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


def costs(median_us):
    """Each shape's cost of one convolution, fp32 and int8, in microseconds."""
    out = {}
    for shape in SHAPES:
        key = "x".join(map(str, shape))
        out[key] = {q: round((median_us[f"{key}_{CHAIN}_{q}"] - median_us[f"{key}_1_{q}"]) / (CHAIN - 1), 3)
                    for q in ("fp32", "int8")}
    return out


def render(data):
    """The int8 / fp32 table of every process of a run's kept data, Markdown."""
    processes = data["processes"]
    heads = [{"used": "AMX used", "denied": "`--no-amx`"}.get(p["amx"], "no AMX on this CPU") for p in processes]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: one 1x1 convolution, relu fused, "
             f"{data['threads']} threads, p50; int8 time / fp32 time:", "",
             "| layer (H x W x C) | " + " | ".join(heads) + " |", "|---|" + "---|" * len(processes)]
    for key in processes[0]["costs"]:
        lines.append(f"| {key} | " + " | ".join(f"{p['costs'][key]['int8'] / p['costs'][key]['fp32']:.2f}"
                                             for p in processes) + " |")
    return "\n".join(lines) + "\n"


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
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag
    from navseg_keras.lite.runtime.interleaved import time_all

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--threads", type=int, default=2)
    add_no_amx_flag(parser)
    parser.add_argument("--folder", help=argparse.SUPPRESS)  # the child reuses the parent's files
    parser.add_argument("--process-data", help=argparse.SUPPRESS)  # where the child leaves its costs
    add_publish_flag(parser, "docs/reports/latency.md#int8_kernels")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    from navseg_keras.lite.runtime import amx

    apply_no_amx_flag(args)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.folder or tmp
        if not args.folder:
            export_chains(folder)
        median_us = time_all(folder, args.threads, args.runs)
        report(median_us)
        processes = [{"amx": amx.amx_state(), "costs": costs(median_us)}]
        if args.process_data:
            Path(args.process_data).write_text(json.dumps(processes[0]))
        if amx.amx_state() == "used":
            print("\nthe same files, XNNPACK kept off AMX (--no-amx, a child process):", flush=True)
            child = Path(tmp) / "no_amx.json"
            subprocess.run([sys.executable, __file__, "--runs", str(args.runs), "--threads", str(args.threads),
                            "--folder", folder, "--no-amx", "--process-data", str(child)], check=True)
            processes.append(json.loads(child.read_text()))
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python experiments/investigations/int8_kernels.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "threads": args.threads,
                "runs": args.runs, "processes": processes}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
