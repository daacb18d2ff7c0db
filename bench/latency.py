"""ENet fp32 against navseg-64 fp32 and int8 on LiteRT, side by side, and the machine's matmul rate.

    python bench/latency.py [--runs 100] [--thread-counts 1,2] [--size 512x256] [--models-dir DIR] [--no-amx]
                            [--save-models DIR] [--publish docs/reports/latency.md#latency_vs_enet]
    python bench/latency.py --render-from docs/reports/data/latency_vs_enet.json     # prints that table again

Without --models it builds the files with random weights (latency does not depend on the
weights' values) and calibrates int8 on synthetic scenes; with --models it takes
``enet_fp32.tflite``, ``navseg64_fp32.tflite`` and ``navseg64_int8.tflite`` from DIR, and
``enet_fp16.tflite`` and ``navseg64_fp16.tflite`` where present. The fp16 files are also run
with fp16 arithmetic (XNNPACK's FORCE_FP16; ``SegmentationRuntime(fp16=True)``), which prints
one more line: no target, since the targets are set for fp32. navseg-64 with the skip decoder
(``build_navseg(decoder="skip")``: not the paper's; ``navseg64_skip_fp32`` / ``_int8`` in DIR,
where present) is timed beside them and measured against the same targets on its own line.
Prints the profile table and the
ratios the project targets:
navseg-64 fp32 / ENet fp32 <= 0.45, navseg-64 int8 / ENet fp32 <= 0.30, and navseg-64 fp32's
achieved GFLOP/s (2 x MACs / latency) against numpy's fp32 matmul GFLOP/s on the same threads.

On a CPU with Intel AMX it then runs the same files again in a child process that keeps XNNPACK
off AMX (``--no-amx``; navseg_keras.lite.runtime.amx): XNNPACK chooses its kernels once per process, so the
two cannot share one. Each process's ratios are to its own ENet fp32 run, which AMX does not
touch (XNNPACK uses AMX for int8 only). ``--publish DOC#NAME`` writes the ratios of every process
as a table into DOC's generated block NAME and keeps them in docs/reports/data/NAME.json.
"""

import argparse
import json
import os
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

FP16_FILES = ("enet_fp16", "navseg64_fp16")  # run with fp16 arithmetic as well (XNNPACK FORCE_FP16)
SKIP_FILES = ("navseg64_skip_fp32", "navseg64_skip_int8")  # the lighter decoder, not the paper's


def matmul_gflops(threads, n=1024, repeats=20):
    """numpy float32 matmul throughput with ``threads`` BLAS threads."""
    from threadpoolctl import threadpool_limits

    a = np.random.default_rng(0).standard_normal((n, n)).astype(np.float32)
    with threadpool_limits(threads):
        a @ a
        start = time.perf_counter()
        for _ in range(repeats):
            a @ a
        seconds = (time.perf_counter() - start) / repeats
    return 2 * n ** 3 / seconds / 1e9


RATIO_ROWS = (("navseg64_fp32", "navseg-64 fp32"), ("navseg64_int8", "navseg-64 int8"),
              ("navseg64_skip_fp32", "navseg-64 skip fp32"), ("navseg64_skip_int8", "navseg-64 skip int8"),
              ("navseg64_fp16 fp16 run", "navseg-64 fp16, fp16 arithmetic"),
              ("enet_fp16 fp16 run", "ENet fp16, fp16 arithmetic"))


def process_data(rows, threads):
    """What one process measured, for the kept data: its AMX state and each file's ratio to ENet fp32 per thread
    count, and navseg-64 fp32's share of the matmul rate."""
    from navseg_keras.lite.runtime import amx

    ratios, matmul = {}, {}
    for t in threads:
        by = _by_name(rows, t)
        enet = by["enet_fp32"]
        ratios[str(t)] = {name: round(by[name].mean_ms / enet.mean_ms, 4) for name, _ in RATIO_ROWS if name in by}
        achieved = 2 * by["navseg64_fp32"].macs / (by["navseg64_fp32"].mean_ms / 1000) / 1e9
        matmul[str(t)] = round(achieved / matmul_gflops(t), 4)
    return {"amx": amx.amx_state(), "ratios": ratios, "matmul_share": matmul}


def _by_name(rows, t):
    return {Path(r.model).stem + (" fp16 run" if r.kind == "fp16 run" else ""): r for r in rows if r.threads == t}


def render(data):
    """The table of every process's ratios (AMX used and kept off, where both ran), Markdown."""
    processes = data["processes"]
    columns = [(i, t) for i, _ in enumerate(processes) for t in processes[0]["ratios"]]

    def head(i, t):
        state = {"used": "AMX used", "denied": "`--no-amx`"}.get(processes[i]["amx"], "")
        return f"{t} thread{'s' if int(t) > 1 else ''}" + (f", {state}" if state else "")

    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']} (random weights, {data['size']}, "
             f"mean of {data['runs']} interleaved runs; XNNPACK on Intel AMX: {processes[0]['amx']}):", "",
             "| ratio to ENet fp32 | " + " | ".join(head(i, t) for i, t in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name, label in RATIO_ROWS:
        cells = [processes[i]["ratios"][t].get(name) for i, t in columns]
        if any(c is not None for c in cells):
            lines.append(f"| {label} | " + " | ".join("" if c is None else f"{c:.3f}" for c in cells) + " |")
    lines.append("| navseg-64 fp32, share of numpy's matmul rate | "
                 + " | ".join(f"{processes[i]['matmul_share'][t]:.1%}" for i, t in columns) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    from navseg_keras.lite.cli import (
        add_no_amx_flag,
        add_thread_counts_flags,
        apply_no_amx_flag,
        thread_counts,
    )

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="timed runs per model and thread count")
    add_thread_counts_flags(parser, default="1,2")
    parser.add_argument("--size", default="512x256", help="WIDTHxHEIGHT of the built models")
    parser.add_argument("--models-dir", help="folder with enet_fp32/navseg64_fp32/navseg64_int8 .tflite files")
    parser.add_argument("--save-models", metavar="DIR", help="build the files into DIR and keep them (with "
                        "enet_int8.tflite) for navseg-profile and bench/corun.py")
    add_no_amx_flag(parser)
    add_publish_flag(parser, "docs/reports/latency.md#latency_vs_enet")
    parser.add_argument("--process-data", metavar="JSON", help=argparse.SUPPRESS)  # the --no-amx child's ratios
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.runtime import amx
    from navseg_keras.timing import build_random_models, profile_models

    apply_no_amx_flag(args)

    threads = thread_counts(args)
    with tempfile.TemporaryDirectory() as tmp:
        if args.models_dir:
            paths = [Path(args.models_dir) / f"{n}.tflite" for n in ("enet_fp32", "navseg64_fp32", "navseg64_int8")]
            paths += [p for p in (Path(args.models_dir) / f"{n}.tflite" for n in FP16_FILES + SKIP_FILES)
                      if p.exists()]
        else:
            folder = args.save_models or tmp
            Path(folder).mkdir(parents=True, exist_ok=True)
            paths = build_random_models(folder, parse_size(args.size, "--size"), enet_int8=bool(args.save_models))
        rows = profile_models(paths, threads, args.runs, warmup=10,
                              fp16=[p for p in paths if Path(p).stem in FP16_FILES])
        report(rows, threads)
        processes = [process_data(rows, threads)] if args.publish or args.process_data else []
        if args.process_data:
            Path(args.process_data).write_text(json.dumps(processes[0]))
        if amx.amx_state() == "used":
            print("\nthe same files, XNNPACK kept off AMX (--no-amx, a child process):", flush=True)
            child = Path(tmp) / "no_amx.json"
            subprocess.run([sys.executable, __file__, "--runs", str(args.runs), "--thread-counts", ",".join(map(str, threads)),
                            "--models-dir", str(Path(paths[0]).parent), "--no-amx", "--process-data", str(child)],
                           check=True)
            if args.publish:
                processes.append(json.loads(child.read_text()))
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        command = "python bench/latency.py " + " ".join(sys.argv[1:])
        data = {"command": command, "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "size": args.size,
                "runs": args.runs, "processes": processes}
        publish_table(render, data, args.publish)


def report(rows, threads):
    from navseg_keras.lite.runtime import amx
    from navseg_keras.timing import format_table

    print(format_table(rows))
    print()
    print(f"machine: {os.cpu_count()} CPUs; XNNPACK on Intel AMX: {amx.amx_state()}")
    for t in threads:
        by = _by_name(rows, t)
        enet, fp32, int8 = by["enet_fp32"], by["navseg64_fp32"], by["navseg64_int8"]
        peak = matmul_gflops(t)
        achieved = 2 * fp32.macs / (fp32.mean_ms / 1000) / 1e9
        print(f"{t} thread(s): navseg64 fp32 / ENet fp32 = {fp32.mean_ms / enet.mean_ms:.3f} (target <= 0.45); "
              f"navseg64 int8 / ENet fp32 = {int8.mean_ms / enet.mean_ms:.3f} (target <= 0.30); "
              f"navseg64 fp32 {achieved:.1f} GFLOP/s = {achieved / peak:.1%} of matmul {peak:.1f} GFLOP/s "
              "(target >= 40%)")
        if all(name in by for name in SKIP_FILES):
            skip32, skip8 = by["navseg64_skip_fp32"], by["navseg64_skip_int8"]
            achieved = 2 * skip32.macs / (skip32.mean_ms / 1000) / 1e9
            print(f"{t} thread(s), skip decoder: navseg64_skip fp32 / ENet fp32 = "
                  f"{skip32.mean_ms / enet.mean_ms:.3f} (target <= 0.45); navseg64_skip int8 / ENet fp32 = "
                  f"{skip8.mean_ms / enet.mean_ms:.3f} (target <= 0.30); navseg64_skip fp32 {achieved:.1f} "
                  f"GFLOP/s = {achieved / peak:.1%} of matmul (target >= 40%)")
        if "navseg64_fp16 fp16 run" in by and "enet_fp16 fp16 run" in by:
            half, enet_half = by["navseg64_fp16 fp16 run"], by["enet_fp16 fp16 run"]
            print(f"{t} thread(s), fp16 arithmetic: navseg64 fp16 / ENet fp32 = {half.mean_ms / enet.mean_ms:.3f}; "
                  f"/ ENet fp16 = {half.mean_ms / enet_half.mean_ms:.3f}; navseg64 fp16 / navseg64 fp32 = "
                  f"{half.mean_ms / fp32.mean_ms:.3f}")


if __name__ == "__main__":
    main()
