"""The timing engine of ``navseg-profile`` and the benchmarks: models timed side by side.

:func:`profile_models` loads every model, warms each up, then times them interleaved (one
inference of each model in turn, ``runs`` rounds), so that machine load affects all rows alike;
peak resident memory is measured per model in a fresh subprocess; weights and MACs are counted
from the files (:func:`tflite_params_and_macs`: after batch-norm folding, every convolution gains a
bias; a ``.keras`` file counts Keras's total). :func:`busy_cores` keeps cores busy while timing,
as SLAM would on a board. The command is ``python -m navseg_keras.profile``.
"""


import contextlib
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.runtime import amx
from navseg_keras.lite.runtime.modelfile import OPENVINO_IR_SUFFIX, model_file_kb
from navseg_keras.model_files import load_predictor


@dataclass
class Row:
    model: str
    kind: str  # tflite dtype (float32/uint8/int8) or keras
    threads: int
    params: int
    macs: int
    size_kb: float
    mean_ms: float
    p50_ms: float
    p90_ms: float
    p99_ms: float
    fps: float
    peak_rss_mb: float
    latency_ratio: float = 1.0
    size_ratio: float = 1.0
    amx: str = ""  # XNNPACK on Intel AMX: used, denied (--no-amx) or absent (navseg_keras.lite.runtime.amx)
    busy_cores: int = 0  # cores other processes kept busy while timing (--load)


CONV_OPS = ("CONV_2D", "DEPTHWISE_CONV_2D", "TRANSPOSE_CONV")


def conv_op_macs(name, input_shapes, output_shape):
    """Multiply-accumulates of one TFLite conv op, from its input tensors' and output's shapes."""
    if name == "CONV_2D":  # inputs: x, kernel (out, kh, kw, in)
        return int(np.prod(output_shape[1:])) * int(np.prod(input_shapes[1][1:]))
    if name == "DEPTHWISE_CONV_2D":  # inputs: x, kernel (1, kh, kw, channels)
        return int(np.prod(output_shape[1:3])) * int(np.prod(input_shapes[1][1:]))
    if name == "TRANSPOSE_CONV":  # inputs: output shape, kernel (out, kh, kw, in), x
        return int(np.prod(input_shapes[2][1:])) * int(np.prod(input_shapes[1][:3]))
    raise ValueError(f"{name} is not one of {', '.join(CONV_OPS)}")


def _bias_values(conv):
    """The size of the constant an IR adds to a convolution's output (its bias, a separate Add)."""
    for target in conv.output(0).get_target_inputs():
        add = target.get_node()
        if add.get_type_name() != "Add":
            continue
        for port in add.inputs():
            source = port.get_source_output().get_node()
            while source.get_type_name() in ("Convert", "FakeQuantize"):  # a compressed or quantized constant
                source = source.input(0).get_source_output().get_node()
            if source.get_type_name() == "Constant":
                return int(np.prod(list(source.get_output_shape(0))))
    return 0


def tflite_params_and_macs(path):
    """Stored weight values and multiply-accumulates counted from a .tflite graph's conv ops."""
    from navseg_keras.lite.core.quiet import stderr_silenced
    from navseg_keras.lite.runtime.backends import litert_interpreter

    with stderr_silenced():
        interpreter = litert_interpreter(path)
        interpreter.allocate_tensors()
    tensors = {d["index"]: d for d in interpreter.get_tensor_details()}
    macs, weights = 0, set()
    for op in interpreter._get_ops_details():
        name, ins, outs = op["op_name"], list(op["inputs"]), list(op["outputs"])
        if name not in CONV_OPS:
            continue
        macs += conv_op_macs(name, [tensors[i]["shape"] if i >= 0 else None for i in ins], tensors[outs[0]]["shape"])
        weights.update(i for i in ins[1:] if i >= 0)
    params = sum(int(np.prod(tensors[i]["shape"])) for i in weights if i in tensors)
    return params, macs


def openvino_params_and_macs(path):
    """Weight values (kernels and biases) and multiply-accumulates counted from an OpenVINO IR's
    convolutions, as :func:`tflite_params_and_macs` counts them from a .tflite graph."""
    import openvino

    macs = params = 0
    for node in openvino.Core().read_model(str(path)).get_ordered_ops():
        kind = node.get_type_name()
        if kind not in ("Convolution", "GroupConvolution", "ConvolutionBackpropData"):
            continue
        kernel = list(node.input(1).get_shape())  # (out, in, kh, kw); grouped: (groups, out/g, in/g, kh, kw)
        output = list(node.output(0).get_shape())  # (1, C, H, W)
        params += int(np.prod(kernel)) + _bias_values(node)
        if kind == "ConvolutionBackpropData":  # every input pixel meets the whole (in, out, kh, kw) kernel
            macs += int(np.prod(list(node.input(0).get_shape())[2:])) * int(np.prod(kernel))
        else:  # every output value sums (in / groups) * kh * kw products
            macs += int(np.prod(output[1:])) * int(np.prod(kernel[-3:]))
    return params, macs


class TimedModel:
    """A predictor with a prepared input, called once per timed inference (the model alone)."""

    def __init__(self, predictor, path):
        self.predictor = predictor
        frame = np.random.default_rng(0).integers(0, 256, (*predictor.input_size, 3), dtype=np.uint8)
        self.input = predictor.to_model_input(predictor.preprocess(frame))
        self.kind = predictor.kind
        if Path(path).suffix == ".tflite":
            self.params, self.macs = tflite_params_and_macs(path)
        elif Path(path).suffix == OPENVINO_IR_SUFFIX:
            self.params, self.macs = openvino_params_and_macs(path)
        else:
            from navseg_keras.model.complexity import complexity

            counts = complexity(predictor.model)
            self.params, self.macs = counts.total_params, counts.macs

    def __call__(self):
        self.predictor.run(self.input)


def load_for_profile(path, threads, fp16=False, backend="litert"):
    path = Path(path)
    if not path.exists():
        raise UserError(f"model file not found: {path}")
    return TimedModel(load_predictor(path, threads, fp16, backend), path)


def peak_rss_mb(path, threads, runs=10, fp16=False, backend="litert"):
    """Peak resident memory of a fresh process that loads the model and runs it ``runs`` times."""
    code = ("from navseg_keras.timing import load_for_profile, own_peak_rss_kb; "
            f"m = load_for_profile({str(path)!r}, {threads}, {bool(fp16)}, {backend!r}); "
            f"[m() for _ in range({runs})]; print(own_peak_rss_kb())")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        return float("nan")
    return int(result.stdout.strip().splitlines()[-1]) / 1024.0


def own_peak_rss_kb():
    """This process's peak resident memory in KiB.

    Linux's VmHWM belongs to the process image and starts afresh at exec; ``ru_maxrss`` would
    carry over the parent's peak at fork (a parent that has imported TensorFlow reads ~850 MB).
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _is_fp16_tflite(path):
    from navseg_keras.lite.core.quiet import stderr_silenced
    from navseg_keras.lite.runtime.backends import describing_interpreter, has_fp16_weights

    if Path(path).suffix != ".tflite" or not Path(path).is_file():
        return False
    try:
        with stderr_silenced():
            return has_fp16_weights(describing_interpreter(path))
    except ValueError:  # not a model: load_for_profile reports it in one line
        return False


def profile_models(paths, threads=(1, 2), runs=200, warmup=20, measure_memory=True, fp16=False,
                   backends=("litert",)):
    """Profiles every model at every thread count, interleaved; returns a list of :class:`Row`.

    ``fp16`` adds, after the given models, each fp16 export (``True``) or each of the files it
    lists once more, run with fp16 arithmetic (kind ``fp16 run``), in the same rounds. Every
    backend after the first adds each ``.tflite`` file once more on that runtime (kind ``int8 on
    openvino``...), in the same rounds; OpenVINO IR files come last, on OpenVINO. Each row's ratios
    are to the first row of its backend.
    """
    if fp16 is True:
        fp16 = [p for p in paths if _is_fp16_tflite(p)]
    ir = [p for p in paths if Path(p).suffix == OPENVINO_IR_SUFFIX]  # runs on OpenVINO whatever backends says
    entries = [(p, False, backends[0]) for p in paths if p not in ir] + [(p, True, "litert") for p in (fp16 or ())]
    entries += [(p, False, b) for b in backends[1:] for p in paths if Path(p).suffix == ".tflite"]
    entries += [(p, False, "openvino") for p in ir]
    rows = []
    for thread_count in threads:
        models = [load_for_profile(p, thread_count, half, backend) for p, half, backend in entries]
        for model in models:
            for _ in range(warmup):
                model()
        times = [[] for _ in models]
        for _ in range(runs):
            for model, bucket in zip(models, times, strict=True):
                start = time.perf_counter()
                model()
                bucket.append((time.perf_counter() - start) * 1000.0)
        for (path, half, backend), model, bucket in zip(entries, models, times, strict=True):
            t = np.asarray(bucket)
            rows.append(Row(
                model=str(path), kind=model.kind, threads=getattr(model.predictor, "threads", thread_count),
                params=int(model.params),
                macs=int(model.macs), size_kb=model_file_kb(path),
                mean_ms=round(float(t.mean()), 3), p50_ms=round(float(np.percentile(t, 50)), 3),
                p90_ms=round(float(np.percentile(t, 90)), 3), p99_ms=round(float(np.percentile(t, 99)), 3),
                fps=round(1000.0 / float(t.mean()), 2),
                peak_rss_mb=(round(peak_rss_mb(path, thread_count, fp16=half, backend=backend), 1)
                             if measure_memory else float("nan")),
                amx=amx.amx_state(),
            ))
        group = rows[-len(entries):]
        for (_, _, backend), row in zip(entries, group, strict=True):
            first = next(r for (_, _, b), r in zip(entries, group, strict=True) if b == backend)
            row.latency_ratio = round(row.mean_ms / first.mean_ms, 3)
            row.size_ratio = round(row.size_kb / first.size_kb, 3)
    return rows


def format_table(rows):
    header = (f"{'model':<34} {'kind':<16} {'thr':>3} {'weights':>9} {'GMACs':>6} {'size KB':>8} {'mean ms':>8} "
              f"{'p50':>7} {'p90':>7} {'p99':>7} {'fps':>7} {'RSS MB':>7} {'lat/1st':>7} {'size/1st':>8}")
    lines = [header, "-" * len(header)]
    for r in rows:
        name = r.model if len(r.model) <= 34 else "..." + r.model[-31:]
        lines.append(f"{name:<34} {r.kind:<16} {r.threads:>3} {r.params:>9,} {r.macs / 1e9:>6.3f} {r.size_kb:>8.1f} "
                     f"{r.mean_ms:>8.2f} {r.p50_ms:>7.2f} {r.p90_ms:>7.2f} {r.p99_ms:>7.2f} {r.fps:>7.1f} "
                     f"{r.peak_rss_mb:>7.1f} {r.latency_ratio:>7.3f} {r.size_ratio:>8.3f}")
    return "\n".join(lines)


def plot(rows, path):
    """Latency and file size bars; returns False (no plot) where matplotlib is not installed."""
    try:
        import matplotlib
    except ImportError:
        return False

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    threads = sorted({r.threads for r in rows})
    def label(r):
        suffix = " (fp16 run)" if r.kind == "fp16 run" else (" (openvino)" if "openvino" in r.kind else "")
        return Path(r.model).name + suffix

    names = list(dict.fromkeys(label(r) for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    width = 0.8 / len(threads)
    for i, t in enumerate(threads):
        values = [next(r.mean_ms for r in rows if r.threads == t and label(r) == n) for n in names]
        axes[0].bar(np.arange(len(names)) + i * width, values, width, label=f"{t} thread(s)")
    axes[0].set(ylabel="ms per frame (mean)", title="latency")
    sizes = [next(r.size_kb for r in rows if label(r) == n) for n in names]
    axes[1].bar(np.arange(len(names)), sizes, 0.6)
    axes[1].set(ylabel="KB", title="file size")
    for ax in axes:
        ax.set_xticks(np.arange(len(names)) + (0 if ax is axes[1] else width * (len(threads) - 1) / 2))
        ax.set_xticklabels(names, rotation=20, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _spin():
    while True:
        pass


@contextlib.contextmanager
def busy_cores(count):
    """``count`` processes that keep a core each busy, as a robot's SLAM or control would."""
    import multiprocessing

    workers = [multiprocessing.get_context("spawn").Process(target=_spin, daemon=True) for _ in range(count)]
    for worker in workers:
        worker.start()
    try:
        yield
    finally:
        for worker in workers:
            worker.terminate()
            worker.join()


def parse_backends(text):
    """``litert,openvino`` or ``installed`` (every runtime importable here) into a tuple."""
    from navseg_keras.lite.runtime.backends import BACKENDS, installed_backends

    if text == "installed":
        return installed_backends()
    backends = tuple(b.strip() for b in text.split(","))
    for backend in backends:
        if backend not in BACKENDS:
            raise UserError(f"--backends {text}: unknown backend {backend!r}; use {', '.join(BACKENDS)} or installed")
    return backends


def build_random_models(folder, size, enet_int8=False):
    """The benchmarks' files: ENet, navseg-64 and navseg-64 with the skip decoder, random weights (latency does
    not depend on their values), exported at ``size`` (fp32, fp16, int8 calibrated on synthetic scenes) into
    ``folder``; returns the files bench/latency.py times (ENet int8 is only written, with ``enet_int8``: XNNPACK
    does not delegate its int8 PReLU, so it is no target)."""
    from navseg_keras.export import convert
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.model.builders import build_enet, build_navseg

    height, width = size
    calib = calibration_scenes(height, width)
    enet, navseg = build_enet((height, width, 3)), build_navseg((height, width, 3), width=64)
    skip = build_navseg((height, width, 3), width=64, decoder="skip")
    paths = {"enet_fp32": convert(enet, "fp32"), "navseg64_fp32": convert(navseg, "fp32"),
             "navseg64_int8": convert(navseg, "int8", calib), "enet_fp16": convert(enet, "fp16"),
             "navseg64_fp16": convert(navseg, "fp16"), "navseg64_skip_fp32": convert(skip, "fp32"),
             "navseg64_skip_int8": convert(skip, "int8", calib)}
    for name, data in paths.items():
        (Path(folder) / f"{name}.tflite").write_bytes(data)
    if enet_int8:
        (Path(folder) / "enet_int8.tflite").write_bytes(convert(enet, "int8", calib))
    return [Path(folder) / f"{name}.tflite" for name in paths]


# The light peers as the benchmarks build them (navseg_keras/model/peers.py), by file stem.
RANDOM_PEERS = ("fast_scnn", "lraspp_mobilenetv3_small", "twinlitenet_plus_nano", "twinlitenet_plus_small")


def build_random_peers(folder, size, names=RANDOM_PEERS):
    """The light peers and navseg-64 shallow+skip, random weights, exported at ``size`` into ``folder`` as
    ``NAME_fp32.tflite`` and ``NAME_int8.tflite`` (int8 calibrated on 8 synthetic scenes); a file already there is
    kept. Returns every file, fp32 first."""
    from navseg_keras.export import convert
    from navseg_keras.lite.core.synthetic import calibration_scenes
    from navseg_keras.model import peers
    from navseg_keras.model.builders import build_navseg

    height, width = size
    builders = {name: getattr(peers, f"build_{name}") for name in names}
    builders["navseg64_shallow_skip"] = lambda shape: build_navseg(shape, width=64, decoder="skip", encoder="shallow")
    calib = calibration_scenes(height, width, 8)
    paths = {quant: [] for quant in ("fp32", "int8")}
    for name, build in builders.items():
        targets = {quant: Path(folder) / f"{name}_{quant}.tflite" for quant in paths}
        if not all(p.is_file() for p in targets.values()):
            model = build((height, width, 3))
            for quant, path in targets.items():
                path.write_bytes(convert(model, quant, calib if quant == "int8" else None))
        for quant, path in targets.items():
            paths[quant].append(path)
    return paths["fp32"] + paths["int8"]
