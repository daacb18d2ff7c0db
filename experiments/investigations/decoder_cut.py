"""How much of navseg-64's time the decoder's last, highest-resolution stages cost: logits at 1/1,
1/2 and 1/4 of the input, ENet fp32 beside, on LiteRT in one process.

    python experiments/investigations/decoder_cut.py [--size 512x256] [--thread-counts 2,1] [--runs 40] [--decoders enet,skip]
                                [--encoders table1,shallow] [--publish docs/reports/shallow_encoder.md#decoder_cut]
    python experiments/investigations/decoder_cut.py --render-from docs/reports/data/decoder_cut.json   # prints it again

``--encoders`` builds each decoder on each encoder of ``navseg_keras.model.builders.ENCODERS``
(``shallow``: stage 2's standard blocks moved to stage 3), so encoder and decoder cuts are timed
in the same rounds.

A cut model ends at stage 5 (1/2) or stage 4 (1/4) with a 1x1 convolution to the classes, so the
runtime would upsample the logits to the frame (which it resizes to anyway). Random weights:
latency does not depend on their values. Prints each file's median and its ratio to ENet fp32 on
the same threads; the gap between a cut and the full model is what the dropped stages cost.
``--publish DOC#NAME`` writes the ratios into DOC's generated block NAME and keeps them in
docs/reports/data/NAME.json.
"""

import argparse
import sys
import tempfile
import time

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


def build(folder, size, decoders, encoders=("table1",)):
    from navseg_keras.export import convert
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.tfkeras import keras

    height, width = size
    calib = calibration_scenes(height, width)
    files = {"enet fp32": convert(build_enet((height, width, 3)), "fp32")}
    for encoder, decoder in ((e, d) for e in encoders for d in decoders):
        model = build_navseg((height, width, 3), width=64, decoder=decoder, encoder=encoder)
        label = f"{decoder} decoder" if encoder == "table1" else f"{encoder}+{decoder}"
        names = [layer.name for layer in model.layers]
        ends = {"1/1": model, **{cut: keras.Model(model.input, keras.layers.Conv2D(2, 1, name="logits")(
            model.get_layer([n for n in names if n.startswith(stage)][-1]).output))
            for cut, stage in (("1/2", "stage5"), ("1/4", "stage4"))}}
        for cut, variant in ends.items():
            for quant in ("fp32", "int8"):
                files[f"navseg64 {label}, logits at {cut}, {quant}"] = convert(
                    variant, quant, calib if quant == "int8" else None)
    return write_numbered(folder, files)


def render(data):
    """The ratio table of a run's kept data, Markdown."""
    counts = list(data["medians"])
    names = [n for n in data["medians"][counts[0]] if n != "enet fp32"]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: median of {data['runs']} "
             "interleaved runs, ratio to ENet fp32 on the same threads (random weights, LiteRT):", "",
             "| file | " + " | ".join(f"{c} thread{'s' if int(c) > 1 else ''}" for c in counts) + " |",
             "|---|" + "---|" * len(counts)]
    for name in names:
        lines.append(f"| {name} | " + " | ".join(f"{data['medians'][c][name] / data['medians'][c]['enet fp32']:.3f}"
                                                for c in counts) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    from navseg_keras.lite.core.sizes import parse_size

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="512x256")
    add_thread_counts_flags(parser, default="2,1")
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--decoders", default="enet,skip")
    parser.add_argument("--encoders", default="table1")
    add_publish_flag(parser, "docs/reports/shallow_encoder.md#decoder_cut")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    kept = {}
    with tempfile.TemporaryDirectory() as folder:
        stems = build(folder, parse_size(args.size, "--size"), args.decoders.split(","), args.encoders.split(","))
        for threads in thread_counts(args):
            medians = time_named(folder, stems, threads, args.runs)  # interleaved, as experiments/investigations/int8_kernels.py times
            print(f"{threads} thread(s), median of {args.runs} interleaved runs:")
            for name, ms in medians.items():
                print(f"  {name:<44} {ms:7.2f} ms  x{ms / medians['enet fp32']:.3f} ENet fp32")
            kept[str(threads)] = {name: round(float(ms), 4) for name, ms in medians.items()}
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python experiments/investigations/decoder_cut.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "runs": args.runs, "medians": kept}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
