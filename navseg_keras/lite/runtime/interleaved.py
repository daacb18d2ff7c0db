"""Timing several ``.tflite`` files interleaved in one process: every file's run alternates with
the others', so a change in the machine's load touches all of them alike. Used by the
investigations under experiments/investigations/ and the benchmarks under bench/.
"""

import time
from pathlib import Path

import numpy as np


def write_numbered(folder, files):
    """Writes ``{name: .tflite bytes}`` as 00.tflite, 01.tflite, ... in order; returns ``{name: stem}``."""
    stems = {}
    for index, (name, data) in enumerate(files.items()):
        stems[name] = f"{index:02d}"
        (Path(folder) / f"{stems[name]}.tflite").write_bytes(data)
    return stems


def time_all(folder, threads, runs):
    """Median microseconds of one invoke of every ``.tflite`` file in ``folder``, by stem, interleaved."""
    from navseg_keras.lite.core.quiet import stderr_silenced
    from navseg_keras.lite.runtime.backends import litert_interpreter

    interpreters = {}
    for path in sorted(Path(folder).glob("*.tflite")):
        with stderr_silenced():
            interpreter = litert_interpreter(path, threads)
            interpreter.allocate_tensors()
        detail = interpreter.get_input_details()[0]
        interpreter.set_tensor(detail["index"], np.zeros(detail["shape"], detail["dtype"]))
        for _ in range(3):
            interpreter.invoke()
        interpreters[path.stem] = interpreter
    times = {name: [] for name in interpreters}
    for _ in range(runs):
        for name, interpreter in interpreters.items():
            start = time.perf_counter()
            interpreter.invoke()
            times[name].append(time.perf_counter() - start)
    return {name: float(np.median(t)) * 1e6 for name, t in times.items()}


def time_named(folder, stems, threads, runs):
    """:func:`time_all`'s medians in milliseconds, by the names :func:`write_numbered` was given."""
    median_us = time_all(folder, threads, runs)
    return {name: median_us[stem] / 1000.0 for name, stem in stems.items()}
