"""How close navseg-64's convolutions can come to the machine's matmul rate, each run on its own.

    python experiments/investigations/matmul_ceiling.py [--rounds 20] [--threads 2] [--size 512x256] [--decoder enet,skip]
                                                        [--publish docs/reports/latency.md#matmul_share]
    python experiments/investigations/matmul_ceiling.py --render-from docs/reports/data/matmul_share.json

The matmul-share target asks navseg-64 fp32 for >= 40% of numpy's fp32 matmul GFLOP/s (2 x MACs /
latency; bench/latency.py). This script asks what that target needs of the layers themselves.
It exports navseg-64 (random weights) as ``navseg_keras.export`` does and lists every CONV_2D
and DEPTHWISE_CONV_2D of the graph with its shapes, and every element-wise op between two
tensors (the blocks' residual adds; in the paper's layout also the unpooling mask's SUB, MUL
and MAXIMUM). It exports each distinct one as a one-layer model and times them all and the
whole model in one process (LiteRT, XNNPACK, p50): rounds of 10 calls of each in a row after
30 ms of untimed calls, then numpy's matmuls the same way. In a row, so that a file's thread
pool stays awake as it does between the layers of one model: called once each, a one-layer
file pays the pool's wake-up on every invoke, as much as many of these layers take. In
rounds, so that the machine's drift falls on all of them alike. It prints, for each shape:

- its GFLOP/s on LiteRT, alone, with its input warm in cache, and its share of numpy's
  1024 x 1024 matmul rate, the reference of the target;
- for a 1x1 conv, numpy's own matmul at the same GEMM shape (pixels x in -> out channels), with
  the same threads: the BLAS behind the reference rate, at the model's matrix sizes;
- for an element-wise op, the GB/s it moves (two tensors read, one written).

The last lines give the ceiling: all convolutions at their one-layer speed and nothing else
(no adds, pooling, concatenation, upsampling), as a share of the matmul rate; a ceiling under
40% would mean that no runtime could meet the target with these layer widths. Then the whole
model, twice: ``invoke`` alone, and as ``navseg_keras.profile`` times it
(``SegmentationRuntime.run``: input copied in, output copied out), split into the
convolutions' one-layer time, the element-wise ops' and the rest.
"""

import argparse
import contextlib
import io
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

CONV_OPS = ("CONV_2D", "DEPTHWISE_CONV_2D")
ELEMENTWISE_OPS = {"ADD": "add", "MUL": "multiply", "SUB": "subtract", "MAXIMUM": "maximum"}  # keras.ops names


def graph_layers(path):
    """``{(op, input shape, kernel or second input shape, output shape): count}`` of a .tflite
    file's convolutions and of its element-wise ops between two tensors of the output's shape
    (residual adds, the unpooling mask's SUB, MUL, MAXIMUM; not broadcasts against constants)."""
    from navseg_keras.lite.runtime.backends import litert_interpreter

    interpreter = litert_interpreter(path)
    interpreter.allocate_tensors()
    shapes = {d["index"]: tuple(int(v) for v in d["shape"]) for d in interpreter.get_tensor_details()}
    counts = {}
    for op in interpreter._get_ops_details():
        name, ins, outs = op["op_name"], list(op["inputs"]), list(op["outputs"])
        if name in CONV_OPS or (name in ELEMENTWISE_OPS and len(ins) == 2
                                and shapes[ins[0]] == shapes[ins[1]] == shapes[outs[0]]):
            key = (name, shapes[ins[0]], shapes[ins[1]], shapes[outs[0]])
            counts[key] = counts.get(key, 0) + 1
    return counts


def macs_of(key):
    from navseg_keras.timing import conv_op_macs

    op, inp, kernel, out = key
    return conv_op_macs(op, [inp, kernel], out) if op in CONV_OPS else 0


def one_layer_model(key):
    """The op of ``key`` alone, on batch-1 inputs of its shapes."""
    from navseg_keras.tfkeras import keras

    op, inp, kernel, out = key
    x = keras.Input(inp[1:], batch_size=1)
    if op in ELEMENTWISE_OPS:
        other = keras.Input(kernel[1:], batch_size=1)
        return keras.Model([x, other], getattr(keras.ops, ELEMENTWISE_OPS[op])(x, other))
    strides = (inp[1] // out[1], inp[2] // out[2])
    if op == "CONV_2D":
        y = keras.layers.Conv2D(out[3], kernel[1:3], strides=strides, padding="same")(x)
    else:
        y = keras.layers.DepthwiseConv2D(kernel[1:3], strides=strides, padding="same",
                                         depth_multiplier=out[3] // inp[3])(x)
    return keras.Model(x, y)


def to_tflite(model):
    """fp32 TFLite bytes; ``navseg_keras.export.convert`` takes models of one image input only."""
    from navseg_keras.export import convert
    from navseg_keras.tfkeras import silenced_stderr, tf

    if len(model.inputs) == 1:
        return convert(model, "fp32")
    with silenced_stderr(), contextlib.redirect_stdout(io.StringIO()):  # Keras prints its SavedModel
        return tf.lite.TFLiteConverter.from_keras_model(model).convert()


def time_in_rounds(fns, rounds, burst=10, settle_s=0.03):
    """p50 seconds per call of each of ``fns``: ``rounds`` rounds, each calling every fn for
    ``settle_s`` untimed and then ``burst`` times timed, in a row.

    In a row, a file's thread pool stays awake as it does between the layers of one model. The
    untimed calls outlast the previous file's pool, whose worker spins on its own core for a
    while after its last call (pthreadpool spin-waits before it sleeps); timed at once, a short
    layer shares the two cores with that spinner. In rounds, the machine's drift over the run
    (tens of percent here) falls on every fn alike.
    """
    times = [[] for _ in fns]
    for _ in range(rounds):
        for fn, bucket in zip(fns, times, strict=True):
            settled = time.perf_counter() + settle_s
            while time.perf_counter() < settled:
                fn()
            for _ in range(burst):
                start = time.perf_counter()
                fn()
                bucket.append(time.perf_counter() - start)
    return [float(np.median(t)) for t in times]


def interpreter_for(path, threads):
    from navseg_keras.lite.runtime.backends import litert_interpreter

    interpreter = litert_interpreter(path, threads)
    interpreter.allocate_tensors()
    rng = np.random.default_rng(0)
    for detail in interpreter.get_input_details():
        interpreter.set_tensor(detail["index"], rng.uniform(size=detail["shape"]).astype(detail["dtype"]))
    return interpreter


def is_pointwise(key):
    return key[0] == "CONV_2D" and key[2][1:3] == (1, 1)


def describe(key):
    op, inp, kernel, out = key
    if op in ELEMENTWISE_OPS:
        return f"{op} {inp[1]}x{inp[2]}x{inp[3]}"
    name = "1x1 conv" if is_pointwise(key) else (
        f"{kernel[1]}x{kernel[2]} conv" if op == "CONV_2D" else f"{kernel[1]}x{kernel[2]} depthwise")
    stride = "" if inp[1] == out[1] else f" /{inp[1] // out[1]}"
    return f"{name}{stride} {inp[1]}x{inp[2]}x{inp[3]}->{out[3]}"


def render(data):
    """The matmul shares of a run's kept data, one row per decoder, Markdown."""
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: navseg-64 fp32, {data['size']}, "
             f"{data['threads']} threads, p50 of {data['rounds']} rounds; numpy's 1024x1024 matmul rate is the "
             "yardstick:", "",
             "| decoder | convolutions alone, share of matmul rate | whole model, share | convolutions / element-wise / "
             "rest, of the whole |", "|---|---|---|---|"]
    for decoder, r in data["decoders"].items():
        lines.append(f"| {'paper' + chr(39) + 's' if decoder == 'enet' else decoder} | {r['conv_share']:.1%} | "
                     f"{r['whole_share']:.1%} | {r['conv_part']:.0%} / {r['elementwise_part']:.0%} / {r['rest_part']:.0%} |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20, help="rounds of 10 calls of each file")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--size", default="512x256")
    parser.add_argument("--decoder", default="enet", help="navseg's decoder: enet, skip, or both (enet,skip)")
    add_no_amx_flag(parser)
    add_publish_flag(parser, "docs/reports/latency.md#matmul_share")
    args = parser.parse_args()
    decoders = args.decoder.split(",")
    if not decoders or any(d not in ("enet", "skip") for d in decoders):
        parser.error(f"--decoder {args.decoder}: give enet, skip or enet,skip")
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    apply_no_amx_flag(args)
    kept = {decoder: measure(args, decoder) for decoder in decoders}
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python experiments/investigations/matmul_ceiling.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "size": args.size,
                "threads": args.threads, "rounds": args.rounds, "decoders": kept}
        publish_table(render, data, args.publish)


def measure(args, decoder):
    """Times one decoder's layers, whole model and numpy's GEMMs; prints the report and returns its shares."""
    from threadpoolctl import threadpool_limits

    from navseg_keras.export import convert
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.runtime import SegmentationRuntime
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.tfkeras import keras

    height, width = parse_size(args.size, "--size")
    keras.utils.set_random_seed(0)
    model = build_navseg((height, width, 3), width=64, decoder=decoder)
    with tempfile.TemporaryDirectory() as tmp:
        whole = Path(tmp) / "navseg64_fp32.tflite"
        whole.write_bytes(convert(model, "fp32"))
        counts = graph_layers(whole)
        keys = sorted(counts, key=lambda k: (k[0] in ELEMENTWISE_OPS, -counts[k] * macs_of(k)))
        fns = []
        for i, key in enumerate(keys):
            path = Path(tmp) / f"layer{i:02d}.tflite"
            path.write_bytes(to_tflite(one_layer_model(key)))
            fns.append(interpreter_for(path, args.threads).invoke)
        fns.append(interpreter_for(whole, args.threads).invoke)
        runtime = SegmentationRuntime(whole, num_threads=args.threads)
        frame = runtime.to_model_input(np.random.default_rng(0).uniform(size=(1, *runtime.input_size, 3)))
        fns.append(lambda: runtime.run(frame))
        seconds = time_in_rounds(fns, args.rounds)
    layer_ms = {key: t * 1000 for key, t in zip(keys, seconds, strict=False)}
    whole_ms, run_ms = seconds[len(keys)] * 1000, seconds[len(keys) + 1] * 1000
    # numpy at each 1x1 conv's GEMM shape, then at 1024^3 (bench/latency.py's reference rate), in
    # rounds of their own: OpenBLAS's workers spin for about 0.1 s after each call, and would
    # share the cores with the LiteRT files that followed them
    gemms = [(k[1][1] * k[1][2], k[1][3], k[3][3]) for k in keys if is_pointwise(k)] + [(1024, 1024, 1024)]
    rng = np.random.default_rng(0)
    products = []
    for m, k, n in gemms:
        a, b = rng.standard_normal((m, k)).astype(np.float32), rng.standard_normal((k, n)).astype(np.float32)
        products.append(lambda a=a, b=b: a @ b)
    with threadpool_limits(args.threads):
        seconds = time_in_rounds(products, args.rounds)
    gflops = [2 * m * k * n / t / 1e9 for (m, k, n), t in zip(gemms, seconds, strict=True)]
    numpy_at = dict(zip([k for k in keys if is_pointwise(k)], gflops, strict=False))
    return report(args, decoder, counts, keys, layer_ms, whole_ms, run_ms, numpy_at, gflops[-1])


def report(args, decoder, counts, keys, layer_ms, whole_ms, run_ms, numpy_at, peak):
    print(f"navseg-64 ({decoder} decoder) fp32 at {args.size}, {args.threads} thread(s), "
          f"p50 of {args.rounds} rounds of 10 back-to-back calls per file; numpy 1024x1024 matmul "
          f"{peak:.1f} GFLOP/s")
    print(f"{'layer (input -> out channels)':<34} {'count':>5} {'MMACs':>7} {'ms each':>8} {'GFLOP/s':>8} "
          f"{'of matmul':>9} {'numpy GEMM':>10} {'GB/s':>6}")
    macs = {"conv": 0.0, "elementwise": 0.0}
    ms = {"conv": 0.0, "elementwise": 0.0}
    for key in keys:
        op, inp, kernel, out = key
        each, group = layer_ms[key], "elementwise" if op in ELEMENTWISE_OPS else "conv"
        macs[group] += macs_of(key) * counts[key]
        ms[group] += each * counts[key]
        rate = 2 * macs_of(key) / (each / 1000) / 1e9
        gemm = gbs = ""
        if key in numpy_at:
            gemm = f"{numpy_at[key]:.1f}"
        if group == "elementwise":  # two tensors read, one written, fp32
            gbs = f"{3 * 4 * int(np.prod(out)) / (each / 1000) / 1e9:.1f}"
        flops = f"{rate:8.1f} {rate / peak:9.1%}" if group == "conv" else f"{'':>8} {'':>9}"
        print(f"{describe(key):<34} {counts[key]:5d} {macs_of(key) * counts[key] / 1e6:7.1f} {each:8.3f} "
              f"{flops} {gemm:>10} {gbs:>6}")
    ceiling = 2 * macs["conv"] / (ms["conv"] / 1000) / 1e9
    print(f"convolutions alone: {ms['conv']:.2f} ms for {macs['conv'] / 1e6:.1f} MMACs = {ceiling:.1f} GFLOP/s "
          f"= {ceiling / peak:.1%} of matmul (the ceiling; target >= 40%)")
    print(f"element-wise ops between two tensors (residual adds, unpooling mask) alone: {ms['elementwise']:.2f} ms")
    for label, total in (("whole model, invoke", whole_ms), ("whole model, SegmentationRuntime.run", run_ms)):
        achieved = 2 * macs["conv"] / (total / 1000) / 1e9
        rest = 1 - (ms["conv"] + ms["elementwise"]) / total
        print(f"{label}: {total:.2f} ms = {achieved:.1f} GFLOP/s = {achieved / peak:.1%} of matmul; "
              f"convolutions {ms['conv'] / total:.1%} of it, element-wise {ms['elementwise'] / total:.1%}, "
              f"the rest (pooling, padding, concatenation, depth/space reshuffles, tensors between layers) "
              f"{rest:.1%}")
    achieved = 2 * macs["conv"] / (whole_ms / 1000) / 1e9
    return {"conv_share": round(ceiling / peak, 4), "whole_share": round(achieved / peak, 4),
            "conv_part": round(ms["conv"] / whole_ms, 4), "elementwise_part": round(ms["elementwise"] / whole_ms, 4),
            "rest_part": round(1 - (ms["conv"] + ms["elementwise"]) / whole_ms, 4)}


if __name__ == "__main__":
    main()
