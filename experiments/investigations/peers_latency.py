"""navseg-64 beside the light peers on one harness: LiteRT and OpenVINO, fp32 and int8, 1 and 2 threads.

    python experiments/investigations/peers_latency.py [--models-dir runs/bench_models] [--runs 50]
                                  [--publish docs/reports/onboard.md#peers_latency]
    python experiments/investigations/peers_latency.py --render-from docs/reports/data/peers_latency.json   # that table again

Random-weight files at 512x256 (latency does not depend on the weights' values): ENet, navseg-64 and navseg-64
skip from ``bench/latency.py --save-models DIR``, and the peers (Fast-SCNN, LR-ASPP MobileNetV3-Small,
TwinLiteNet+ Nano and Small) and navseg-64 shallow+skip, built into the same folder when missing
(``navseg_keras.timing.build_random_peers``). Every file runs on every installed runtime at every thread
count in the same rounds (``navseg_keras.timing.profile_models``); each cell is the mean time's ratio to ENet
fp32 on the same runtime and threads. ``--publish DOC#NAME`` writes the table into DOC's generated block NAME
and keeps its data in docs/reports/data/NAME.json.
"""

import argparse
import sys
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

LABELS = {"navseg64": "navseg-64", "navseg64_skip": "navseg-64 skip", "navseg64_shallow_skip": "navseg-64 shallow+skip",
          "fast_scnn": "Fast-SCNN", "lraspp_mobilenetv3_small": "LR-ASPP MobileNetV3-Small",
          "twinlitenet_plus_nano": "TwinLiteNet+ Nano", "twinlitenet_plus_small": "TwinLiteNet+ Small"}
BASE = "enet"
NAMES = {"litert": "LiteRT", "openvino": "OpenVINO"}


def render(data):
    """The table of a run's kept data, Markdown."""
    rows = data["rows"]
    backends = list(dict.fromkeys(r["backend"] for r in rows))
    threads = sorted({r["threads"] for r in rows})

    def mean(model, quant, backend, count):
        return next(r["mean_ms"] for r in rows if (r["model"], r["quant"], r["backend"], r["threads"]) ==
                    (model, quant, backend, count))

    columns = [(backend, quant) for backend in backends for quant in ("fp32", "int8")]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: {data['size']}, random weights, "
             f"mean of {data['runs']} interleaved runs; each cell the ratio to ENet fp32 on the same runtime and "
             f"threads, {' / '.join(map(str, threads))} thread(s) ({', '.join(data['versions'])}; params and GMACs "
             "of the fp32 file, GMACs counting convolutions only):", "",
             "| model | params | GMACs | " + " | ".join(f"{NAMES[b]} {q}" for b, q in columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for model in (m for m in dict.fromkeys(r["model"] for r in rows) if m != BASE):
        fp32 = next(r for r in rows if r["model"] == model and r["quant"] == "fp32")
        cells = [" / ".join(f"{mean(model, q, b, t) / mean(BASE, 'fp32', b, t):.3f}" for t in threads)
                 for b, q in columns]
        lines.append(f"| {LABELS[model]} | {fp32['params']:,} | {fp32['macs'] / 1e9:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models-dir", default="runs/bench_models", help="the files bench/latency.py --save-models built")
    parser.add_argument("--runs", type=int, default=50, help="timed runs per file and thread count")
    add_thread_counts_flags(parser)
    add_publish_flag(parser, "docs/reports/onboard.md#peers_latency")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    folder = Path(args.models_dir)
    own = [folder / f"{name}.tflite" for name in ("enet_fp32", "navseg64_fp32", "navseg64_skip_fp32", "navseg64_int8",
                                                  "navseg64_skip_int8")]
    missing = [str(p) for p in own if not p.is_file()]
    if missing:
        parser.error(f"--models-dir {args.models_dir}: no {', '.join(missing)}; build them with "
                     f"python bench/latency.py --save-models {args.models_dir}")
    from importlib.metadata import version

    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.runtime.backends import installed_backends
    from navseg_keras.timing import build_random_peers, profile_models

    size = (256, 512)
    paths = own + build_random_peers(folder, size)
    backends = installed_backends()
    timed = profile_models(paths, thread_counts(args), args.runs, warmup=5, measure_memory=False, backends=backends)
    rows = []
    for r in timed:
        stem = Path(r.model).stem
        model, _, quant = stem.rpartition("_")
        rows.append({"model": model, "quant": quant, "backend": "openvino" if "openvino" in r.kind else "litert",
                     "threads": r.threads, "params": r.params, "macs": r.macs, "mean_ms": round(float(r.mean_ms), 3)})
    packages = {"litert": "ai-edge-litert", "openvino": "openvino"}
    data = {"command": "python experiments/investigations/peers_latency.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
            "date": time.strftime("%Y-%m-%d"), "size": f"{size[1]}x{size[0]}", "runs": args.runs,
            "versions": [f"{packages[b]} {version(packages[b])}" for b in backends], "rows": rows}
    publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
