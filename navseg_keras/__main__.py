"""``navseg COMMAND [OPTIONS]`` (or ``python -m navseg_keras COMMAND``): every command behind one
entry point. ``navseg COMMAND --help`` lists a command's options; the ``navseg-COMMAND`` console
scripts and ``python -m navseg_keras.COMMAND`` run the same code. evaluate, profile and stream run
``.tflite`` files without TensorFlow (the base install).
"""

import importlib
import sys

# name: (module with main(argv), what it does)
COMMANDS = {
    "train": ("navseg_keras.train", "train, resume or fine-tune a model from a config (--config NAME, --set KEY=VALUE)"),
    "evaluate": ("navseg_keras.evaluate", "recall, precision, accuracy and IoU of a .keras or .tflite model per dataset"),
    "export": ("navseg_keras.export.__main__", "TFLite (fp32, fp16, int8), ONNX or OpenVINO files, verified against Keras"),
    "prune": ("navseg_keras.prune", "L1 filter statistics of a model (analyze), or prune one (apply)"),
    "profile": ("navseg_keras.profile", "latency, memory, size, parameters and MACs side by side (Table 3)"),
    "stream": ("navseg_keras.stream", "segment a video, stream URL, camera or image folder in real time"),
    "bag": ("navseg_keras.bag", "segment a ROS 1 or ROS 2 bag's image topic into a new ROS 2 bag (MCAP)"),
    "robustness": ("navseg_keras.robustness", "scores under ImageNet-C's and a site robot's corruptions, with mCE"),
    "adapt": ("navseg_keras.adapt", "site adaptation: select frames, import labels, train, export; label-free (self)"),
    "zoo": ("navseg_keras.lite.zoo.command", "the shipped models from saved_models/zoo.yaml; --check that the files agree"),
    "summary": ("navseg_keras.summary", "parameters, MACs and sizes of the model family at an input size"),
}


def usage():
    width = max(map(len, COMMANDS))
    rows = "\n".join(f"  {name:<{width}}  {about}" for name, (_, about) in COMMANDS.items())
    return f"usage: navseg COMMAND [OPTIONS]   (navseg COMMAND --help for its options)\n\ncommands:\n{rows}"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}; use one of {', '.join(COMMANDS)} (see navseg --help)",
              file=sys.stderr)
        return 2
    return importlib.import_module(COMMANDS[name][0]).main(rest)


if __name__ == "__main__":
    raise SystemExit(main())
