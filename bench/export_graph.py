"""What the export's graph rewrites buy on LiteRT: transposed convs as sub-pixel convs, or not.

    python bench/export_graph.py [--runs 60] [--threads 2] [--size 512x256]

Exports ENet and navseg-64 (random weights; latency does not depend on their values) in fp32 and
int8 twice, with ``subpixel=False`` (TRANSPOSE_CONV as Keras traces it) and with the default
sub-pixel form (a stride-1 conv + DEPTH_TO_SPACE), profiles all of them interleaved in one
process and prints each pair's latency ratio. The batch norm per branch of the initial block is
always on (it is part of the layer); its effect is on int8 accuracy, measured in the export
report, not here.
"""

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--threads", default="2")
    parser.add_argument("--size", default="512x256")
    args = parser.parse_args()
    from navseg_keras.cli import parse_size
    from navseg_keras.data.synthetic import generate_scene
    from navseg_keras.export import convert
    from navseg_keras.models import build_enet, build_navseg
    from navseg_keras.profile import format_table, profile_models

    height, width = parse_size(args.size, "--size")
    calib = np.stack([generate_scene(i, height, width)[0] for i in range(16)]).astype(np.float32) / 255.0
    models = {"enet": build_enet((height, width, 3)), "navseg64": build_navseg((height, width, 3), width=64)}
    threads = tuple(int(t) for t in args.threads.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for name, model in models.items():
            for quant in ("fp32", "int8"):
                if name == "enet" and quant == "int8":
                    continue  # int8 PReLU is not delegated: ENet int8 is not a deployment target here
                for subpixel in (False, True):
                    path = Path(tmp) / f"{name}_{quant}_{'subpixel' if subpixel else 'transpose'}.tflite"
                    path.write_bytes(convert(model, quant, calib, subpixel=subpixel))
                    paths.append(path)
        rows = profile_models(paths, threads, args.runs, warmup=10, measure_memory=False)
    print(format_table(rows))
    print()
    for t in threads:
        by = {Path(r.model).stem: r for r in rows if r.threads == t}
        for stem in sorted({s.rsplit("_", 1)[0] for s in by}):
            before, after = by[f"{stem}_transpose"], by[f"{stem}_subpixel"]
            print(f"{t} thread(s) {stem:<14} TRANSPOSE_CONV {before.mean_ms:7.2f} ms -> sub-pixel "
                  f"{after.mean_ms:7.2f} ms: ratio {after.mean_ms / before.mean_ms:.3f}")


if __name__ == "__main__":
    main()
