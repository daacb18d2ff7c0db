"""Where a .tflite model writes its activations: tensors and megabytes per frame at each scale.

    python experiments/investigations/activations_by_scale.py M1.tflite [M2.tflite ...] [--publish DOC#NAME]
    python experiments/investigations/activations_by_scale.py --render-from docs/reports/data/NAME.json

Reads each file's tensor list (LiteRT, nothing is run): every activation of shape
[1, H / s, W / s, C] for an input of H x W and s = 1, 2, 4, ... 32 is one op's output written at
scale 1/s. Element-wise passes at high resolution cost memory traffic rather than MACs, which MAC
counts hide, so this is the count that says how much full- and half-resolution work a layout
does. Prints, per model, the tensors and MB at each scale, the total MB, and the MB at 1/1 and 1/2
together; the ratios are to the first model's. ``--publish DOC#NAME`` writes the table into DOC's generated
block NAME and keeps its data in docs/reports/data/NAME.json.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

SCALES = (1, 2, 4, 8, 16, 32)


def activations_by_scale(path):
    """{scale: (tensor count, bytes)} for one .tflite file."""
    from ai_edge_litert.interpreter import Interpreter

    interpreter = Interpreter(str(path))
    _, height, width, _ = interpreter.get_input_details()[0]["shape"]
    found = {s: [0, 0] for s in SCALES}
    for tensor in interpreter.get_tensor_details():
        shape = tuple(int(d) for d in tensor["shape"])
        if len(shape) != 4 or shape[0] != 1:
            continue
        for s in SCALES:
            if shape[1:3] == (height // s, width // s):
                found[s][0] += 1
                found[s][1] += int(np.prod(shape)) * np.dtype(tensor["dtype"]).itemsize
                break
    return {s: tuple(v) for s, v in found.items()}


def render(data):
    """The table of a run's kept data, Markdown."""
    lines = [f"Printed by `{data['command']}` on {data['date']} (nothing is run: each file's tensor list): the ops "
             "writing an activation at each scale of the input, and the megabytes they write per frame:", "",
             "| model | " + " | ".join(f"ops at 1/{s}" for s in SCALES) + " | MB written per frame | / "
             + data["models"][0]["label"] + " |", "|---|" + "---|" * (len(SCALES) + 2)]
    first = data["models"][0]["total_bytes"]
    for model in data["models"]:
        lines.append(f"| {model['label']} | " + " | ".join(str(model["ops"][str(s)]) for s in SCALES)
                     + f" | {model['total_bytes'] / 1e6:.2f} | {model['total_bytes'] / first:.3f} |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is read
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help=".tflite files; the first is the yardstick of the last column")
    add_publish_flag(parser, "docs/reports/onboard.md#activations")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)
    for path in args.models:
        if not Path(path).is_file():
            parser.error(f"{path} is not a file; give .tflite files (navseg_keras.export writes them)")
    models = []
    for path in args.models:
        found = activations_by_scale(path)
        models.append({"label": label(path), "ops": {str(s): n for s, (n, _) in found.items()},
                       "bytes": {str(s): b for s, (_, b) in found.items()}, "total_bytes": sum(b for _, b in found.values())})
    data = {"command": "python experiments/investigations/activations_by_scale.py " + " ".join(sys.argv[1:]),
            "date": time.strftime("%Y-%m-%d"), "models": models}
    publish_table(render, data, args.publish)


def label(path):
    """The file's stem, with its run folder for an export's best_*.tflite (RUN/tflite/best_fp32.tflite)."""
    path = Path(path)
    return f"{path.parents[1].name}/{path.stem}" if path.name.startswith("best_") else path.stem


if __name__ == "__main__":
    main()
