"""What each of the export's graph rewrites buys on LiteRT, step by step, side by side.

    python experiments/investigations/export_graph.py [--runs 60] [--thread-counts 2] [--size 512x256]
                                                      [--publish docs/reports/latency.md#export_graph]
    python experiments/investigations/export_graph.py --render-from docs/reports/data/export_graph.json

Exports ENet (fp32) and navseg-64 (fp32 and int8) with random weights (latency does not depend
on their values), cumulatively:

1. ``plain``: TRANSPOSE_CONV as Keras traces it, the EQUAL + CAST unpooling mask, uint8 io;
2. ``subpixel``: transposed convs as a stride-1 conv + DEPTH_TO_SPACE;
3. ``unpool``: the unpooling mask without EQUAL + CAST, so XNNPACK takes the whole graph;
4. ``phase``: unpooling computed in the 2x2 phase layout (``unpooling.unpool_in_phase_space``),
   fewer full-resolution passes; measured for int8 too, where the export does not use it;
5. ``int8io`` (int8 only, after ``unpool``): int8 input and output instead of uint8 (no
   QUANTIZE at the ends; the runtime feeds uint8 frames by flipping the top bit).

Profiles all of them interleaved in one process and prints each step's latency ratio to the
step before and to ``plain``. ``navseg_keras.export`` writes ``phase`` for float and ``int8io`` for int8.
``--publish DOC#NAME`` writes the steps as a table into DOC's generated block NAME and keeps them in
docs/reports/data/NAME.json.
"""

import argparse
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

STEPS = {  # name: (step it follows, convert() keyword arguments)
    "plain": (None, dict(subpixel=False, delegated_unpool=False, io_type="uint8")),
    "subpixel": ("plain", dict(subpixel=True, delegated_unpool=False, io_type="uint8")),
    "unpool": ("subpixel", dict(subpixel=True, delegated_unpool=True, phase_space=False, io_type="uint8")),
    "phase": ("unpool", dict(subpixel=True, delegated_unpool=True, phase_space=True, io_type="uint8")),
    "int8io": ("unpool", dict(subpixel=True, delegated_unpool=True, phase_space=False, io_type="int8")),
}


TITLES = {"plain": "plain", "subpixel": "+ sub-pixel", "unpool": "+ unpooling without EQUAL",
          "phase": "+ phase space", "int8io": "+ int8 io"}
SHIPPED = {"fp32": "phase", "int8": "int8io"}  # the step navseg_keras.export writes


def render(data):
    """The steps table of a run's kept data (mean ms, ratio to the step each follows), Markdown."""
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: {data['size']}, random weights, "
             f"every file interleaved, mean of {data['runs']} runs; each cell's ratio is to the step it follows, the "
             "export's own step in bold:", "",
             "| model | threads | " + " | ".join(TITLES.values()) + " | total |", "|---|---|" + "---|" * (len(TITLES) + 1)]
    for threads, means in data["means"].items():
        for label in dict.fromkeys(name.rsplit("_", 1)[0] for name in means):
            quant = label.rsplit("_", 1)[1]
            cells = []
            for step, (after, _) in STEPS.items():
                ms = means.get(f"{label}_{step}")
                if ms is None:
                    cells.append("")
                    continue
                text = f"{ms:.2f}" if after is None else f"{ms:.2f} (x{ms / means[f'{label}_{after}']:.3f})"
                if step == "phase" and quant == "int8":
                    text += ", not used"
                cells.append(f"**{text}**" if step == SHIPPED[quant] else text)
            total = means[f"{label}_{SHIPPED[quant]}"] / means[f"{label}_plain"]
            lines.append(f"| {label.replace('_', ' ')} | {threads} | " + " | ".join(cells) + f" | x{total:.3f} |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=60)
    add_thread_counts_flags(parser, default="2")
    parser.add_argument("--size", default="512x256")
    add_publish_flag(parser, "docs/reports/latency.md#export_graph")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    from navseg_keras.export import convert
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.lite.runtime.delegation import delegation_report
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.timing import format_table, profile_models

    height, width = parse_size(args.size, "--size")
    calib = calibration_scenes(height, width)
    models = {"enet": build_enet((height, width, 3)), "navseg64": build_navseg((height, width, 3), width=64)}
    # int8 PReLU is not delegated: ENet int8 is not a deployment target here.
    rows_of = [("enet", "fp32"), ("navseg64", "fp32"), ("navseg64", "int8")]
    threads = thread_counts(args)
    with tempfile.TemporaryDirectory() as tmp:
        paths, nodes = [], {}
        for name, quant in rows_of:
            for step, (_, options) in STEPS.items():
                if step == "int8io" and quant != "int8":
                    continue  # io types apply to int8 models only
                path = Path(tmp) / f"{name}_{quant}_{step}.tflite"
                path.write_bytes(convert(models[name], quant, calib, **options))
                report = delegation_report(path)
                nodes[path.stem] = f"{report['not_delegated']} not delegated, {report['partitions']} partition(s)"
                paths.append(path)
        rows = profile_models(paths, threads, args.runs, warmup=10, measure_memory=False)
    print(format_table(rows))
    print()
    for t in threads:
        by = {Path(r.model).stem: r for r in rows if r.threads == t}
        for name, quant in rows_of:
            plain = by[f"{name}_{quant}_plain"].mean_ms
            line = f"{t} thread(s) {name} {quant}: plain {plain:.2f} ms ({nodes[f'{name}_{quant}_plain']})"
            for step, (after, _) in list(STEPS.items())[1:]:
                row = by.get(f"{name}_{quant}_{step}")
                if row is None:
                    continue
                previous = by[f"{name}_{quant}_{after}"].mean_ms
                line += (f"; {step} {row.mean_ms:.2f} ms (x{row.mean_ms / previous:.3f} vs {after}, "
                         f"x{row.mean_ms / plain:.3f} total; {nodes[f'{name}_{quant}_{step}']})")
            print(line)
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        means = {str(t): {Path(r.model).stem: round(float(r.mean_ms), 4) for r in rows if r.threads == t}
                 for t in threads}
        data = {"command": "python experiments/investigations/export_graph.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "size": args.size, "runs": args.runs,
                "means": means}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
