"""Latency, memory, size, parameters and MACs of several models side by side (Table 3).

``python -m navseg_keras.profile --model a.tflite b.tflite c.keras --thread-counts 1,2 --runs 200
[--warmup 20] [--out DIR]`` loads every model, warms each up, then times them interleaved
(one inference of each model in turn, ``runs`` rounds), so that machine load affects all rows
alike. Peak resident memory is measured per model in a fresh subprocess. Prints a table with each
row's ratio to the first model at the same thread count, and writes ``profile.json`` and
``profile.png``. "weights" counts stored weight values: for a ``.tflite`` file that is after
batch-norm folding (every convolution gains a bias), for a ``.keras`` file Keras's total. The
engine is :mod:`navseg_keras.timing`.
"""

import json
import resource
from dataclasses import asdict

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_models_flag,
    add_no_amx_flag,
    add_thread_counts_flags,
    apply_no_amx_flag,
    check_positive,
    run_main,
    thread_counts,
)
from navseg_keras.lite.core.outputs import check_output_dir, write_text_atomic
from navseg_keras.lite.runtime import amx
from navseg_keras.timing import (  # noqa: F401  (the engine's names, importable from the command as before)
    Row,
    TimedModel,
    busy_cores,
    conv_op_macs,
    format_table,
    load_for_profile,
    own_peak_rss_kb,
    parse_backends,
    peak_rss_mb,
    plot,
    profile_models,
    tflite_params_and_macs,
)


def _main(argv):
    parser = ArgumentParser(prog="navseg profile", description=__doc__.splitlines()[0])
    add_models_flag(parser, required=True)
    add_thread_counts_flags(parser)
    parser.add_argument("--runs", type=int, default=200, help="timed runs per model and thread count")
    parser.add_argument("--warmup", type=int, default=20, help="untimed runs first")
    parser.add_argument("--no-memory", action="store_true", help="skip the per-model memory subprocesses")
    parser.add_argument("--out", default="runs/profile", help="folder for profile.json and profile.png")
    parser.add_argument("--fp16", action="store_true",
                        help="also run each fp16 export with fp16 arithmetic (XNNPACK), as extra rows")
    parser.add_argument("--backend", "--backends", dest="backends", default="litert",
                        help="comma-separated runtimes for .tflite files (litert, openvino) or 'installed'; "
                             "the rows of each follow the first's, in the same rounds")
    parser.add_argument("--load", type=int, default=0, metavar="N",
                        help="keep N cores busy with spinning processes while timing (a loaded board)")
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    apply_no_amx_flag(args)
    threads = thread_counts(args)
    check_positive(args.runs, "--runs")
    check_output_dir(args.out, "--out")  # before the timing, not after it
    if args.warmup < 0:
        raise UserError(f"--warmup {args.warmup}: must be 0 or more")
    if args.load < 0:
        raise UserError(f"--load {args.load}: give the number of cores to keep busy, 0 or more")
    backends = parse_backends(args.backends)
    with busy_cores(args.load):
        rows = profile_models(args.models, threads, args.runs, args.warmup, not args.no_memory, args.fp16, backends)
    for row in rows:
        row.busy_cores = args.load
    print(format_table(rows))
    if args.load:
        print(f"timed with {args.load} core(s) kept busy by other processes")
    print(f"XNNPACK on Intel AMX: {amx.amx_state()}")
    out = check_output_dir(args.out, "--out")
    write_text_atomic(out / "profile.json", json.dumps([asdict(r) for r in rows], indent=2))
    try:
        plotted = plot(rows, out / "profile.png")
    except OSError as error:
        raise UserError(f"cannot write {out / 'profile.png'} ({error.strerror}); choose another --out") from None
    written = f"{out / 'profile.json'} and {out / 'profile.png'}" if plotted else \
        f"{out / 'profile.json'} (no profile.png: pip install matplotlib)"
    print(f"wrote {written}; this process peaked at "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
