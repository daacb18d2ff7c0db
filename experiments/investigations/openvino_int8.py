"""Three int8 paths on OpenVINO and LiteRT, side by side: NNCF's IR against the TFLite int8 file.

    python experiments/investigations/openvino_int8.py [--models DIR] [--size 512x256] [--thread-counts 2] [--runs 100] [--load 0]
                                  [--kernels] [--publish docs/reports/onboard.md#nncf_idle]
    python experiments/investigations/openvino_int8.py --render-from docs/reports/data/nncf_idle.json

For ENet, navseg-64 and navseg-64 with the skip decoder, one process times interleaved: the fp32
and the TFLite int8 ``.tflite`` files on LiteRT and on OpenVINO, and NNCF's int8 IR of the fp32
file (``navseg_keras.export.openvino.quantize_with_nncf``, the path of ``export --format
openvino``) on OpenVINO. Without ``--models`` it builds the files with random weights
(``navseg_keras.timing.build_random_models``: latency does not depend on the weights' values) and
calibrates both int8 paths on the same synthetic scenes; with ``--models`` it takes
``{enet,navseg64,navseg64_skip}_{fp32,int8}.tflite`` from DIR. ``--load N`` keeps N cores busy
meanwhile, as a robot's SLAM would. Prints the profile table, each int8 path's time over its own
runtime's fp32, and each path's navseg / ENet ratio. ``--kernels`` then prints, for each file on
OpenVINO, the CPU plugin's own per-node timings summed by node type and kernel (``PERF_COUNT``):
which ops run in int8 and with which instruction set. ``--publish DOC#NAME`` writes the paths' times as a
table into DOC's generated block NAME and keeps them in docs/reports/data/NAME.json.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_thread_counts_flags,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
    thread_counts,
)

MODELS = ("enet", "navseg64", "navseg64_skip")
PATHS = {"LiteRT fp32": ("fp32", "litert"), "LiteRT int8 (TFLite file)": ("int8", "litert"),
         "OpenVINO fp32": ("fp32", "openvino"), "OpenVINO int8 (TFLite file)": ("int8", "openvino"),
         "OpenVINO int8 (NNCF IR)": ("nncf_int8", "openvino")}


def render(data):
    """Each path's mean ms and its ratio to its own runtime's fp32, per model, of a run's kept data, Markdown."""
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: mean ms per frame at "
             f"{data['threads']} threads, {data['runs']} interleaved runs, "
             + ("idle" if not data["load"] else f"{data['load']} core(s) kept busy")
             + "; each int8 path over its own runtime's fp32:", "",
             "| path | " + " | ".join(MODELS) + " |", "|---|" + "---|" * len(MODELS)]
    means = data["means"]
    for label, (quant, runtime) in PATHS.items():
        cells = []
        for name in MODELS:
            ms, fp32 = means[f"{name}_{quant} {runtime}"], means[f"{name}_fp32 {runtime}"]
            cells.append(f"{ms:.2f}" if quant == "fp32" else f"{ms:.2f} (x{ms / fp32:.2f})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def nncf_irs(folder, out, size, count=16):
    """NNCF's int8 IR of each fp32 file in ``folder``, written to ``out``, calibrated on the
    synthetic scenes the TFLite int8 files of ``build_random_models`` are calibrated on."""
    from navseg_keras.export.openvino import quantize_with_nncf
    from navseg_keras.lite.core.synthetic import calibration_scenes

    height, width = size
    calib = calibration_scenes(height, width, count)
    return {name: quantize_with_nncf(Path(folder) / f"{name}_fp32.tflite", calib,
                                     Path(out) / f"{name}_nncf_int8.xml") for name in MODELS}


def kernel_breakdown(path, threads, runs=20, top=6):
    """OpenVINO's per-node time for ``path``, summed by node type and kernel: ``[(name, ms)]``."""
    import collections

    import openvino

    compiled = openvino.Core().compile_model(str(path), "CPU", {
        "INFERENCE_NUM_THREADS": threads, "PERFORMANCE_HINT": "LATENCY", "PERF_COUNT": True})
    request = compiled.create_infer_request()
    port = compiled.inputs[0]
    frame = np.zeros(list(port.get_shape()), port.get_element_type().to_dtype())
    totals = collections.Counter()
    for _ in range(runs):
        request.infer([frame])
        for node in request.profiling_info:
            if node.status == node.Status.EXECUTED:
                totals[f"{node.node_type} ({node.exec_type})"] += node.real_time.total_seconds() * 1e3 / runs
    return totals.most_common(top), sum(totals.values())


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", help="folder with {enet,navseg64,navseg64_skip}_{fp32,int8}.tflite")
    parser.add_argument("--size", default="512x256")
    add_thread_counts_flags(parser, default="2")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--load", type=int, default=0, metavar="N", help="cores kept busy while timing")
    parser.add_argument("--kernels", action="store_true", help="print OpenVINO's time per node type and kernel")
    add_publish_flag(parser, "docs/reports/onboard.md#nncf_idle")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them

    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.timing import busy_cores, format_table, profile_models

    threads = thread_counts(args)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.models or tmp)
        if not args.models:
            from navseg_keras.timing import build_random_models

            build_random_models(folder, parse_size(args.size, "--size"), enet_int8=True)
        tflite = [folder / f"{name}_{quant}.tflite" for quant in ("fp32", "int8") for name in MODELS]
        irs = nncf_irs(folder, tmp, parse_size(args.size, "--size"))
        with busy_cores(args.load):
            rows = profile_models([*tflite, *irs.values()], threads, args.runs, warmup=10, measure_memory=False,
                                  backends=("litert", "openvino"))
            kernels = {Path(p).name: kernel_breakdown(p, threads[-1]) for p in [*tflite, *irs.values()]} \
                if args.kernels else {}
    print(format_table(rows))
    print(f"\n{args.load} core(s) kept busy while timing")
    for t in threads:
        by = {}
        for r in (r for r in rows if r.threads == t):
            stem = Path(r.model).stem
            runtime = "openvino" if "openvino" in r.kind or r.kind == "OpenVINO IR" else "litert"
            by[(stem, runtime)] = r.mean_ms
        print(f"\n{t} thread(s), mean ms | x own runtime's fp32 | / ENet on the same path")
        for label, (quant, runtime) in PATHS.items():
            cells = []
            for name in MODELS:
                ms = by[(f"{name}_{quant}", runtime)]
                cells.append(f"{name} {ms:6.2f} ms x{ms / by[(f'{name}_fp32', runtime)]:.2f} "
                             f"/ENet {ms / by[(f'enet_{quant}', runtime)]:.3f}")
            print(f"  {label:<28} " + " | ".join(cells))
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        last = threads[-1]
        means = {}
        for r in (r for r in rows if r.threads == last):
            runtime = "openvino" if "openvino" in r.kind or r.kind == "OpenVINO IR" else "litert"
            means[f"{Path(r.model).stem} {runtime}"] = round(float(r.mean_ms), 4)
        data = {"command": "python experiments/investigations/openvino_int8.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "threads": last, "runs": args.runs,
                "load": args.load, "means": means}
        publish_table(render, data, args.publish)
    for name, (nodes, total) in kernels.items():
        print(f"\n{name} on OpenVINO, {threads[-1]} thread(s): {total:.2f} ms of node time")
        for node, ms in nodes:
            print(f"  {node:<48} {ms:6.2f} ms {ms / total:6.1%}")


if __name__ == "__main__":
    main()
