"""What LR-ASPP's int8 HARD_SWISH nodes, which XNNPACK does not take, cost on LiteRT.

    python experiments/investigations/hard_swish.py [--size 512x256] [--thread-counts 2,1] [--runs 40]
                                                    [--publish docs/reports/onboard.md#hard_swish]
    python experiments/investigations/hard_swish.py --render-from docs/reports/data/hard_swish.json

LR-ASPP MobileNetV3-Small (navseg_keras.model.peers, random weights: latency does not depend on
their values) exported three ways through ``navseg_keras.export.convert``: fp32, int8 as the export
writes it (11 HARD_SWISH nodes left to LiteRT's reference kernels), and int8 with every hard-swish
traced as ``x * clip(x / 6 + 0.5, 0, 1)``, which converts to MUL, ADD and MINIMUM that XNNPACK
would take in float (the textbook ``x * relu6(x + 3) / 6`` is fused back into HARD_SWISH by the
converter); and, as a bound on what those nodes cost, int8 with ReLU in their place (a different
function, which a model would have to be trained with).
Prints each file's delegation and its median latency, interleaved in one process, with the ratio
to the int8 file the export writes. ``--publish DOC#NAME`` writes them as a table into DOC's generated
block NAME and keeps them in docs/reports/data/NAME.json.
"""

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_thread_counts_flags,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
    thread_counts,
)

# a sibling: Python puts the script's folder first on the path
from navseg_keras.lite.runtime.interleaved import time_named, write_numbered


@contextlib.contextmanager
def hard_swish_replaced(model, function):
    """While active, the model's hard-swish Activation layers compute ``function`` instead."""
    from navseg_keras.tfkeras import keras

    layers = [layer for layer in model.layers if isinstance(layer, keras.layers.Activation)
              and layer.activation is keras.activations.hard_swish]
    for layer in layers:
        object.__setattr__(layer, "call", function)
    try:
        yield len(layers)
    finally:
        for layer in layers:
            object.__delattr__(layer, "call")


def build(folder, size):
    from navseg_keras.export import convert
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.model.peers import build_lraspp_mobilenetv3_small
    from navseg_keras.tfkeras import tf

    height, width = size
    calib = calibration_scenes(height, width)
    model = build_lraspp_mobilenetv3_small((height, width, 3))
    files = {"fp32": convert(model, "fp32"), "int8, HARD_SWISH (as exported)": convert(model, "int8", calib)}
    with hard_swish_replaced(model, lambda x: x * tf.clip_by_value(x * (1.0 / 6.0) + 0.5, 0.0, 1.0)) as count:
        files[f"int8, {count} hard-swish as MUL/ADD/MINIMUM"] = convert(model, "int8", calib)
    with hard_swish_replaced(model, tf.nn.relu):  # another function: an upper bound of what the nodes cost
        files["int8, ReLU instead (not the same model)"] = convert(model, "int8", calib)
    return write_numbered(folder, files)


def render(data):
    """The table of a run's kept data: each file's delegation and its median per thread count, Markdown."""
    counts = list(data["medians"])
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: LR-ASPP MobileNetV3-Small, "
             f"{data['size']}, random weights, median of {data['runs']} interleaved runs:", "",
             "| file | XNNPACK takes | " + " | ".join(f"{c} thread{'s' if int(c) > 1 else ''}" for c in counts) + " |",
             "|---|---|" + "---|" * len(counts)]
    for name, nodes in data["delegation"].items():
        lines.append(f"| {name} | {nodes['delegated']}/{nodes['nodes']} nodes, {nodes['partitions']} "
                     f"partition{'s' if nodes['partitions'] != 1 else ''} | "
                     + " | ".join(f"{data['medians'][c][name]:.2f} ms" for c in counts) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.runtime.delegation import delegation_report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="512x256")
    add_thread_counts_flags(parser, default="2,1")
    parser.add_argument("--runs", type=int, default=40)
    add_publish_flag(parser, "docs/reports/onboard.md#hard_swish")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    delegation, kept = {}, {}
    with tempfile.TemporaryDirectory() as folder:
        stems = build(folder, parse_size(args.size, "--size"))
        for name, stem in stems.items():
            report = delegation_report(Path(folder) / f"{stem}.tflite")
            delegation[name] = {k: report[k] for k in ("delegated", "nodes", "partitions")}
            print(f"LR-ASPP {name}: XNNPACK takes {report['delegated']}/{report['nodes']} nodes in "
                  f"{report['partitions']} partitions; left out: {', '.join(report['not_delegated_ops']) or 'none'}")
        exported = "int8, HARD_SWISH (as exported)"
        for threads in thread_counts(args):
            medians = time_named(folder, stems, threads, args.runs)
            print(f"{threads} thread(s), median of {args.runs} interleaved runs:")
            for name, ms in medians.items():
                print(f"  LR-ASPP {name:<44} {ms:7.2f} ms  x{ms / medians[exported]:.3f} the exported int8")
            kept[str(threads)] = {name: round(float(ms), 4) for name, ms in medians.items()}
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python experiments/investigations/hard_swish.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "size": args.size, "runs": args.runs,
                "delegation": delegation, "medians": kept}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
