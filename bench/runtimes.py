"""LiteRT against OpenVINO on the same .tflite files, idle and with cores kept busy, side by side.

    python bench/runtimes.py --models-dir runs/bench_models [--threads 2] [--runs 60] [--load 1]
                             [--publish docs/reports/onboard.md#runtimes]
    python bench/runtimes.py --models ENET_FP32.tflite B.tflite ... [--publish DOC#NAME]   # the first is the yardstick
    python bench/runtimes.py --render-from docs/reports/data/runtimes.json     # prints that table again

Times every file on every installed runtime in the same rounds (``navseg_keras.timing.profile_models``
with its backends), once idle and once with ``--load`` cores kept busy by spinning processes, as a SLAM
front end would. Each cell is the mean ms per frame and its ratio to ENet fp32 on the same runtime and
load. The files are those ``bench/latency.py --save-models DIR`` builds (random weights; latency does not
depend on the weights' values), or ``--models``, ratios then to the first of them. ``--publish DOC#NAME`` writes the table into DOC's generated block NAME
and keeps its data in docs/reports/data/NAME.json.
"""

import argparse
import sys
import time
from pathlib import Path

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_threads_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

FILES = ("enet_fp32", "navseg64_fp32", "navseg64_skip_fp32", "enet_int8", "navseg64_int8", "navseg64_skip_int8")


def render(data):
    """The table of a run's kept data, Markdown."""
    rows = data["rows"]
    columns = [(backend, load) for load in sorted({r["load"] for r in rows})
               for backend in dict.fromkeys(r["backend"] for r in rows)]

    def cell(model, backend, load):
        row = next((r for r in rows if (r["model"], r["backend"], r["load"]) == (model, backend, load)), None)
        base = next(r for r in rows if (r["model"], r["backend"], r["load"]) == (data["base"], backend, load))
        return "" if row is None else f"{row['mean_ms']:.2f} (x{row['mean_ms'] / base['mean_ms']:.3f})"

    def state(load):
        return "idle" if load == 0 else f"{load} core{'s' if load > 1 else ''} busy"

    heads = [f"{backend}, {state(load)}" for backend, load in columns]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: mean ms per frame at "
             f"{data['threads']} thread{'s' if data['threads'] > 1 else ''}, {data['runs']} interleaved runs, and "
             f"each file's ratio to ENet fp32 on the same runtime and load ({', '.join(data['versions'])}):", "",
             "| file | " + " | ".join(heads) + " |", "|---|" + "---|" * len(columns)]
    for model in dict.fromkeys(r["model"] for r in rows):
        lines.append(f"| {model} | " + " | ".join(cell(model, b, load) for b, load in columns) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models-dir", default="runs/bench_models", help="the files bench/latency.py --save-models built")
    parser.add_argument("--models", nargs="+", metavar="FILE", help=".tflite files instead, the first the yardstick "
                                                                   "of the ratios (ENet fp32)")
    add_threads_flag(parser)
    parser.add_argument("--runs", type=int, default=60, help="timed runs per file")
    parser.add_argument("--load", type=int, default=1, help="cores kept busy in the second pass")
    add_publish_flag(parser, "docs/reports/onboard.md#runtimes")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    paths = [Path(m) for m in args.models] if args.models else [Path(args.models_dir) / f"{n}.tflite" for n in FILES]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing and args.models:
        parser.error(f"--models: no {', '.join(missing)}")
    if missing:
        parser.error(f"--models-dir {args.models_dir}: no {', '.join(missing)}; build them with "
                     f"python bench/latency.py --save-models {args.models_dir}")
    from importlib.metadata import version

    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.runtime.backends import installed_backends
    from navseg_keras.timing import busy_cores, profile_models

    backends = installed_backends()
    rows = []
    for load in (0, args.load):
        with busy_cores(load):
            timed = profile_models(paths, (args.threads,), args.runs, warmup=5, measure_memory=False,
                                   backends=backends)
        rows += [{"model": Path(r.model).stem, "backend": "OpenVINO" if "openvino" in r.kind else "LiteRT",
                  "load": load, "mean_ms": round(float(r.mean_ms), 3)} for r in timed]
    packages = {"litert": "ai-edge-litert", "openvino": "openvino"}
    data = {"command": "python bench/runtimes.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
            "date": time.strftime("%Y-%m-%d"), "base": paths[0].stem, "threads": args.threads, "runs": args.runs,
            "versions": [f"{packages[b]} {version(packages[b])}" for b in backends], "rows": rows}
    publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
