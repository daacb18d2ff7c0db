"""Where a .tflite model writes its activations: tensors and megabytes per frame at each scale.

    python experiments/investigations/activations_by_scale.py M1.tflite [M2.tflite ...]

Reads each file's tensor list (LiteRT, nothing is run): every activation of shape
[1, H / s, W / s, C] for an input of H x W and s = 1, 2, 4, ... 32 is one op's output written at
scale 1/s. Element-wise passes at high resolution cost memory traffic rather than MACs, which MAC
counts hide, so this is the count that says how much full- and half-resolution work a layout
does. Prints, per model, the tensors and MB at each scale, the total MB, and the MB at 1/1 and 1/2
together; the ratios are to the first model's.
"""

import argparse
from pathlib import Path

import numpy as np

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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help=".tflite files; the first is the yardstick of the last column")
    args = parser.parse_args()
    for path in args.models:
        if not Path(path).is_file():
            raise SystemExit(f"error: {path} is not a file; give .tflite files (navseg_keras.export writes them)")
    header = " ".join(f"{'1/' + str(s):>12}" for s in SCALES)
    print(f"{'model':<48} {header}  {'total MB':>8} {'/ first':>7}  {'1/1+1/2 MB':>10} {'/ first':>7}")
    print(f"{'':<48} " + " ".join(f"{'ops  MB':>12}" for _ in SCALES))
    first = None
    for path in args.models:
        found = activations_by_scale(path)
        total = sum(b for _, b in found.values())
        high = found[1][1] + found[2][1]
        first = first or (total, high)
        cells = " ".join(f"{n:>4} {b / 1e6:>7.2f}" for n, b in found.values())
        print(f"{label(path):<48} {cells}  {total / 1e6:>8.2f} {total / first[0]:>7.3f}  {high / 1e6:>10.2f} "
              f"{high / first[1]:>7.3f}")


def label(path):
    """The file name, with its run folder for an export's best_*.tflite (RUN/tflite/best_fp32.tflite)."""
    path = Path(path)
    return f"{path.parents[1].name}/{path.name}" if path.name.startswith("best_") else path.name


if __name__ == "__main__":
    main()
