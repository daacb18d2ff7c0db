"""Where navseg-64's LiteRT time goes: latency up to the end of each stage, fp32 and int8.

    python experiments/investigations/stage_latency.py [--runs 60] [--threads 2] [--size 512x256] [--no-amx] [--decoder skip]
                                                       [--publish docs/reports/latency.md#stage_latency]
    python experiments/investigations/stage_latency.py --render-from docs/reports/data/stage_latency.json

Cuts navseg-64 (random weights; latency does not depend on their values) after the initial
block and after each stage, exports every cut in fp32 and int8 as ``navseg_keras.export``
does, times all of them interleaved in one process (LiteRT, XNNPACK) and prints each stage's
share: the difference between consecutive cuts, with its MACs and the fp32 GFLOP/s they give
(2 x MACs / time, the measure of the matmul-share target). A cut's output is copied out of the
interpreter, so differences carry a little noise of that size. One more pair, ``no unpool
mask``, is the whole model with the unpooling mask replaced by a constant: not a valid model,
a measure of what the mask costs.

ENet is cut at the matching points (its stage 1 is navseg's stage 2 at 128x64x64, its stages 2
and 3 at 64x32x128 are navseg's stage 3, the decoders have the same layout) and its fp32 cuts
are timed in the same interleaved loop. The second table sets the sections side by side against
ENet fp32, the yardstick of the latency targets, and the last lines print the floor: the
ratio navseg-64 would reach if its stage 3, the one section where the two differ in width,
took no time at all. A target below that floor cannot be met by a faster stage 3; only by
making the sections the two networks share cheaper, which speeds ENet up by as many
milliseconds. Each floor line also gives the whole of navseg-64 without its unpooling mask
against ENet fp32 with its mask: how far dropping the argmax unpooling from navseg alone
would go.

``--decoder skip`` cuts navseg-64 with the lighter skip decoder instead (docs/reports/skip_decoder.md):
its stage 5 ends at its entry block, and it has no unpooling mask to measure. ``--publish DOC#NAME``
writes the sections against ENet and the floors as a table into DOC's generated block NAME and keeps
them in docs/reports/data/NAME.json.
"""

import argparse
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

CUTS = (("initial block", "initial"), ("stage 2 (encoder, 64 ch)", "stage2_block04"),
        ("stage 3 (encoder, 64 ch)", "stage3_block17"), ("stage 4 (decoder, 64 ch)", "stage4_block02"),
        ("stage 5 (decoder, 16 ch)", "stage5_block01"), ("full conv", "fullconv"))
# the layer that ends the same section in ENet
ENET_CUTS = ("initial", "stage1_block04", "stage3_block08", "stage4_block02", "stage5_block01", "fullconv")
OWN_SECTION = "stage 3 (encoder, 64 ch)"  # navseg's only section unlike ENet's: 64 wide, not 128


def time_interleaved(paths, threads, runs, warmup=10):
    """p50 ms per file, interleaved. Not profile.profile_models: its SegmentationRuntime refuses
    the cuts, whose outputs are feature maps, not (1, H, W, classes) logits."""
    from navseg_keras.lite.runtime.backends import litert_interpreter

    interpreters = []
    for path in paths:
        interpreter = litert_interpreter(path, threads)
        interpreter.allocate_tensors()
        detail = interpreter.get_input_details()[0]
        interpreter.set_tensor(detail["index"], np.zeros(detail["shape"], detail["dtype"]))
        for _ in range(warmup):
            interpreter.invoke()
        interpreters.append(interpreter)
    times = [[] for _ in paths]
    for _ in range(runs):
        for interpreter, bucket in zip(interpreters, times, strict=True):
            start = time.perf_counter()
            interpreter.invoke()
            bucket.append(time.perf_counter() - start)
    return [float(np.median(t)) * 1000 for t in times]


def render(data):
    """The sections against ENet fp32 and the floors of a run's kept data, Markdown."""
    sections, total, enet = data["sections"], data["total"], data["total"]["enet fp32"]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: navseg-64 ({data['decoder']} "
             f"decoder) and ENet cut at the matching layers, {data['size']}, {data['threads']} threads, p50 of "
             f"{data['runs']} interleaved runs; XNNPACK on Intel AMX: {data['amx']}:", "",
             "| section | navseg-64 fp32 ms | int8 ms | ENet fp32 ms | fp32 / ENet | int8 / ENet |",
             "|---|---|---|---|---|---|"]
    for label, step in sections.items():
        lines.append(f"| {label} | {step['fp32']:.2f} | {step['int8']:.2f} | {step['enet fp32']:.2f} | "
                     f"{step['fp32'] / step['enet fp32']:.2f} | {step['int8'] / step['enet fp32']:.2f} |")
    lines.append(f"| whole model | {total['fp32']:.2f} | {total['int8']:.2f} | {enet:.2f} | "
                 f"{total['fp32'] / enet:.3f} | {total['int8'] / enet:.3f} |")
    lines.append("")
    for quant in ("fp32", "int8"):
        floor = (total[quant] - sections[OWN_SECTION][quant]) / enet
        lines.append(f"- The floor, {quant}: with a stage 3 that took no time navseg-64 would be {floor:.3f} of ENet "
                     f"fp32 (now {total[quant] / enet:.3f}).")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is built or timed
        return
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--size", default="512x256")
    parser.add_argument("--decoder", choices=("enet", "skip"), default="enet", help="navseg's decoder")
    add_no_amx_flag(parser)
    add_publish_flag(parser, "docs/reports/latency.md#stage_latency")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    from navseg_keras.lite.runtime import amx

    apply_no_amx_flag(args)
    from navseg_keras.export import convert
    from navseg_keras.lite.core.sizes import parse_size
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.model.complexity import count_macs
    from navseg_keras.model.layers import unpooling
    from navseg_keras.tfkeras import keras

    height, width = parse_size(args.size, "--size")
    calib = calibration_scenes(height, width, 8)
    keras.utils.set_random_seed(0)
    model = build_navseg((height, width, 3), width=64, decoder=args.decoder)
    enet = build_enet((height, width, 3))
    cuts = CUTS if args.decoder == "enet" else tuple(
        (label, "stage5_block00" if layer == "stage5_block01" else layer) for label, layer in CUTS)
    quants = ("fp32", "int8")
    with tempfile.TemporaryDirectory() as tmp:
        paths, macs, previous = {}, {}, 0
        for (label, layer), enet_layer in zip(cuts, ENET_CUTS, strict=True):
            cut = keras.Model(model.input, model.get_layer(layer).output)
            up_to_here = count_macs(cut)
            macs[label], previous = up_to_here - previous, up_to_here
            for quant in quants:
                paths[label, quant] = Path(tmp) / f"{layer}_{quant}.tflite"
                paths[label, quant].write_bytes(convert(cut, quant, calib))
            enet_cut = keras.Model(enet.input, enet.get_layer(enet_layer).output)
            paths[label, "enet fp32"] = Path(tmp) / f"enet_{enet_layer}_fp32.tflite"
            paths[label, "enet fp32"].write_bytes(convert(enet_cut, "fp32"))
        has_mask = args.decoder == "enet"  # the skip decoder has no unpooling mask to measure
        if has_mask:
            real_mask = unpooling.first_max_mask
            unpooling.first_max_mask = lambda pool_input, sharpness=None: keras.ops.ones_like(pool_input) * 0.25
            try:
                for quant in quants:
                    paths["no unpool mask", quant] = Path(tmp) / f"nomask_{quant}.tflite"
                    paths["no unpool mask", quant].write_bytes(convert(model, quant, calib, delegated_unpool=False))
            finally:
                unpooling.first_max_mask = real_mask
        keys = list(paths)
        ms = dict(zip(keys, time_interleaved([paths[k] for k in keys], args.threads, args.runs), strict=True))
    print(f"navseg-64 ({args.decoder} decoder) at {args.size}, {args.threads} thread(s), p50 of {args.runs} interleaved runs, "
          f"XNNPACK on Intel AMX: {amx.amx_state()}")
    print(f"{'section':<28} {'fp32 ms':>8} {'share':>6} {'int8 ms':>8} {'share':>6} {'int8/fp32':>9} "
          f"{'MMACs':>6} {'fp32 GFLOP/s':>12}")
    sections = section_times(ms, quants + ("enet fp32",))
    total = {q: ms[CUTS[-1][0], q] for q in quants + ("enet fp32",)}
    for label, _ in CUTS:
        step = sections[label]
        print(f"{label:<28} {step['fp32']:8.2f} {step['fp32'] / total['fp32']:6.1%} {step['int8']:8.2f} "
              f"{step['int8'] / total['int8']:6.1%} {step['int8'] / step['fp32']:9.2f} {macs[label] / 1e6:6.1f} "
              f"{2 * macs[label] / step['fp32'] / 1e6:12.1f}")
    print(f"{'whole model':<28} {total['fp32']:8.2f} {'':>6} {total['int8']:8.2f} {'':>6} "
          f"{total['int8'] / total['fp32']:9.2f} {sum(macs.values()) / 1e6:6.1f} "
          f"{2 * sum(macs.values()) / total['fp32'] / 1e6:12.1f}")
    without_mask = {q: ms["no unpool mask", q] for q in quants} if has_mask else None
    for quant in quants if has_mask else ():
        cost = total[quant] - without_mask[quant]
        print(f"unpooling mask, {quant}: {cost:.2f} ms of {total[quant]:.2f} ({cost / total[quant]:.1%}); "
              f"without it {without_mask[quant]:.2f} ms")
    report_against_enet(sections, total, without_mask)
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python experiments/investigations/stage_latency.py " + " ".join(sys.argv[1:]),
                "machine": machine_line(), "date": time.strftime("%Y-%m-%d"), "decoder": args.decoder,
                "size": args.size, "threads": args.threads, "runs": args.runs, "amx": amx.amx_state(),
                "sections": {label: {k: round(float(v), 4) for k, v in step.items()} for label, step in sections.items()},
                "total": {k: round(float(v), 4) for k, v in total.items()}}
        publish_table(render, data, args.publish)


def section_times(ms, kinds):
    """Each section's time: the difference between the cut that ends it and the one before."""
    sections, previous = {}, {kind: 0.0 for kind in kinds}
    for label, _ in CUTS:
        sections[label] = {kind: ms[label, kind] - previous[kind] for kind in kinds}
        previous = {kind: ms[label, kind] for kind in kinds}
    return sections


def report_against_enet(sections, total, without_mask):
    enet = total["enet fp32"]
    print("\nagainst ENet fp32, cut at the matching layers (navseg's stage 2 is ENet's stage 1, "
          "its stage 3 ENet's stages 2 and 3 at 128 channels)")
    print(f"{'section':<28} {'ENet ms':>8} {'share':>6} {'fp32/ENet':>9} {'int8/ENet':>9}")
    for label, _ in CUTS:
        step = sections[label]
        print(f"{label:<28} {step['enet fp32']:8.2f} {step['enet fp32'] / enet:6.1%} "
              f"{step['fp32'] / step['enet fp32']:9.2f} {step['int8'] / step['enet fp32']:9.2f}")
    print(f"{'whole model':<28} {enet:8.2f} {'':>6} {total['fp32'] / enet:9.3f} {total['int8'] / enet:9.3f}")
    for quant, target in (("fp32", 0.45), ("int8", 0.30)):
        floor = (total[quant] - sections[OWN_SECTION][quant]) / enet
        mask = "" if without_mask is None else f"; without its unpooling mask {without_mask[quant] / enet:.3f}"
        print(f"floor, {quant}: navseg-64 with a stage 3 that took no time would be {floor:.3f} of ENet fp32 "
              f"(now {total[quant] / enet:.3f}; target <= {target}){mask}")


if __name__ == "__main__":
    main()
