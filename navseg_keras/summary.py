"""Prints parameters, MACs and fp32 weight size of navseg-128, navseg-64 and ENet.

Usage: ``python -m navseg_keras.summary [--input-size 512x256] [--summary-json out.json]``
"""

import json

from navseg_keras.lite.cli import ArgumentParser, run_main
from navseg_keras.lite.core.outputs import check_output_file, write_text_atomic
from navseg_keras.lite.core.sizes import parse_size


def summary_rows(input_size=(256, 512)):
    """Complexity of the three compared models at ``(height, width)``."""
    from navseg_keras.model.builders import build_enet, build_navseg
    from navseg_keras.model.complexity import complexity

    shape = (*input_size, 3)
    models = [build_navseg(shape, width=128), build_navseg(shape, width=64), build_enet(shape)]
    return [complexity(model) for model in models]


# Design choices that move navseg's count towards or away from the paper's 227,393.
VARIANTS = (
    ("navseg128 (default: ReLU, ratio 4)", {}),
    ("navseg128 PReLU", {"activation": "prelu"}),
    ("navseg128 internal ratio 2", {"internal_ratio": 2}),
    ("navseg64 (pruned layout)", {"width": 64}),
    ("navseg64 skip decoder (not the paper's)", {"width": 64, "decoder": "skip"}),
)


def variant_rows(input_size=(256, 512)):
    """Complexity of navseg variants that explain the gap to the paper's parameter count."""
    from navseg_keras.model.builders import build_navseg
    from navseg_keras.model.complexity import complexity

    rows = []
    for label, kwargs in VARIANTS:
        row = complexity(build_navseg((*input_size, 3), **kwargs))
        rows.append(row.__class__(**{**row.as_dict(), "name": label}))
    return rows


def format_table(rows):
    pad = max(10, *(len(r.name) for r in rows))
    header = f"{'model':<{pad}} {'input':>8} {'trainable':>10} {'total':>10} {'GMACs':>7} {'fp32 KiB':>9} {'params/ENet':>11}"
    enet = next(r for r in rows if r.name == "enet")
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(f"{r.name:<{pad}} {r.input_size:>8} {r.trainable_params:>10,} {r.total_params:>10,} "
                     f"{r.macs / 1e9:>7.3f} {r.fp32_weights_kib:>9.1f} {r.total_params / enet.total_params:>11.3f}")
    return "\n".join(lines)


def _main(argv):
    parser = ArgumentParser(prog="navseg summary", description=__doc__.splitlines()[0])
    parser.add_argument("--input-size", default="512x256", help="WIDTHxHEIGHT, multiples of 8")
    # --summary-json, as stream and bag name their JSON summary; --json, its earlier name, still works
    parser.add_argument("--summary-json", "--json", dest="json", help="also write the rows to this JSON file")
    parser.add_argument("--variants", action="store_true",
                        help="also list navseg variants (activation, internal ratio) and their counts")
    args = parser.parse_args(argv)
    size = parse_size(args.input_size)
    if args.json:
        check_output_file(args.json, "--summary-json", (".json",))
    rows = summary_rows(size)
    if args.variants:
        rows += variant_rows(size)
    print(format_table(rows))
    if args.json:
        write_text_atomic(args.json, json.dumps([r.as_dict() for r in rows], indent=2))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
