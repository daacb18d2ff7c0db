"""Lists and numbers at their edges, in every command and the runtime API: an empty list, zero or
negative counts, thread counts above the cores, sizes that are not multiples of 8, paths with
spaces and non-ASCII names. Each gets one line naming the option, or the right behaviour."""

import json

import numpy as np
import pytest
from conftest import SHIPPED_INT8
from fixtures import folder_dataset, tiny_train_args

from navseg_keras.lite.cli import UserError, check_threads
from navseg_keras.lite.runtime import SegmentationRuntime, available_cores

MODEL = str(SHIPPED_INT8)
KERAS = str(SHIPPED_INT8.with_name("navseg_pruned.keras"))


def _main(module):
    import importlib

    return importlib.import_module(module).main


def _one_line(capsys, code, *fragments):
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip() and not line.startswith("note: ")]
    assert code == 2, captured.out + captured.err
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


EDGES = [
    # empty lists
    ("navseg_keras.profile", ["--models", MODEL, "--threads", ""], ["--threads"]),
    ("navseg_keras.profile", ["--models", MODEL, "--backends", ""], ["--backends"]),
    ("navseg_keras.evaluate", ["--model", MODEL, "--data", ""], ["dataset ''"]),
    ("navseg_keras.robustness", ["--model", MODEL, "--data", "synthetic", "--severities", ""], ["--severities"]),
    ("navseg_keras.robustness", ["--model", MODEL, "--data", "synthetic", "--corruptions", ""], ["--corruptions"]),
    ("navseg_keras.export.__main__", ["--model", KERAS, "--out", "OUT", "--quant", ""], ["--quant: give at least"]),
    ("navseg_keras.export.__main__", ["--model", KERAS, "--out", "OUT", "--format", ","], ["--format: give at least"]),
    ("navseg_keras.prune", ["apply", "--model", KERAS, "--out", "OUT/p.keras", "--stages", ","], ["--stages: give"]),
    ("navseg_keras.train", ["--set", "data.dataset=[]"], ["data.dataset", "non-empty list"]),
    ("navseg_keras.train", ["--set", "data.ground_ids=[]"], ["ground_ids is empty"]),
    ("navseg_keras.train", ["--set", "prune.stages=[]"], ["prune.stages"]),
    ("navseg_keras.stream", ["--model", MODEL, "--source", ""], ["--source is empty"]),
    # zero and negative counts
    ("navseg_keras.profile", ["--models", MODEL, "--runs", "0"], ["--runs 0"]),
    ("navseg_keras.profile", ["--models", MODEL, "--warmup", "-1"], ["--warmup -1"]),
    ("navseg_keras.profile", ["--models", MODEL, "--load", "-1"], ["--load -1"]),
    ("navseg_keras.profile", ["--models", MODEL, "--threads", "0"], ["--threads 0"]),
    ("navseg_keras.stream", ["--model", MODEL, "--source", "SRC", "--max-frames", "0"], ["--max-frames 0"]),
    ("navseg_keras.stream", ["--model", MODEL, "--source", "SRC", "--threads", "-2"], ["--threads -2"]),
    ("navseg_keras.stream", ["--model", MODEL, "--source", "SRC", "--reconnect", "--reconnect-timeout", "0"],
     ["--reconnect-timeout 0"]),
    ("navseg_keras.evaluate", ["--model", MODEL, "--data", "synthetic", "--threads", "0"], ["--threads 0"]),
    ("navseg_keras.robustness", ["--model", MODEL, "--data", "synthetic", "--images", "0"], ["--images 0"]),
    ("navseg_keras.robustness", ["--model", MODEL, "--data", "synthetic", "--severities", "0"], ["--severities 0"]),
    ("navseg_keras.export.__main__", ["--model", KERAS, "--out", "OUT", "--calib-n", "0"], ["--calib-n 0"]),
    ("navseg_keras.export.__main__", ["--model", KERAS, "--out", "OUT", "--verify-n", "-3"], ["--verify-n -3"]),
    ("navseg_keras.prune", ["apply", "--model", KERAS, "--out", "OUT/p.keras", "--fraction", "0"], ["--fraction 0"]),
    ("navseg_keras.prune", ["apply", "--model", KERAS, "--out", "OUT/p.keras", "--fraction", "-0.5"], ["--fraction"]),
    ("navseg_keras.train", ["--set", "train.epochs=0"], ["train.epochs=0"]),
    ("navseg_keras.train", ["--set", "train.batch_size=-1"], ["train.batch_size=-1"]),
    ("navseg_keras.train", ["--set", "data.train_limit=-1"], ["data.train_limit=-1"]),
    # sizes that are not multiples of 8, and argparse's own errors in one line
    ("navseg_keras.summary", ["--input-size", "100x50"], ["--input-size 100x50", "multiples of 8"]),
    ("navseg_keras.summary", ["--input-size", "0x0"], ["--input-size 0x0"]),
    ("navseg_keras.summary", ["--input-size", "-8x8"], ["--input-size", "see navseg summary --help"]),
    ("navseg_keras.train", ["--set", "data.input_size=100x50"], ["data.input_size 100x50", "multiples of 8"]),
    ("navseg_keras.stream", ["--model", MODEL, "--source", "SRC", "--max-frames", "two"], ["invalid int value"]),
]


@pytest.mark.parametrize("module, argv, fragments", EDGES, ids=[f"{m.split('.')[1]}:{' '.join(a)[-40:]}"
                                                                 for m, a, _ in EDGES])
def test_edges_get_one_line_naming_the_option(module, argv, fragments, tmp_path, capsys):
    argv = [str(tmp_path / "out") if a == "OUT" else str(tmp_path / "p.keras") if a == "OUT/p.keras"
            else str(tmp_path / "none.mp4") if a == "SRC" else f"synthetic:{tmp_path / 'data'}" if a == "synthetic"
            else a for a in argv]
    if module == "navseg_keras.train":
        argv = [*argv, "--set", f"train.run_dir={tmp_path / 'run'}"]
    try:
        code = _main(module)(argv)
    except SystemExit as exit_:  # argparse
        code = exit_.code
    _one_line(capsys, code, *fragments)
    made = [name for name in ("run", "out", "p.keras") if (tmp_path / name).exists()]
    assert not made, f"the command worked before refusing: it wrote {made}"


def test_thread_counts_above_the_cores_are_refused_with_the_limit():
    cores = available_cores()
    assert check_threads(cores) == cores
    assert check_threads((1, cores, 1)) == tuple(dict.fromkeys((1, cores)))
    for count in (0, cores + 1, 100000):
        with pytest.raises(UserError, match=f"--threads {count}: this process may use {cores} cores; give 1 to {cores}"):
            check_threads(count)
    # the library caps what a caller asks for; the commands refuse it at parse time
    assert SegmentationRuntime(MODEL, num_threads=cores + 62).num_threads == cores
    with pytest.raises(ValueError, match="at least 1"):
        SegmentationRuntime(MODEL, num_threads=0)


def test_profile_labels_rows_with_the_threads_it_ran(tmp_path, capsys):
    cores = available_cores()
    out = tmp_path / "profile"
    code = _main("navseg_keras.profile")(["--models", MODEL, "--thread-counts", f"1,{cores},1", "--runs", "2",
                                          "--warmup", "1", "--no-memory", "--out", str(out)])
    assert code == 0
    rows = json.loads((out / "profile.json").read_text())
    assert sorted(row["threads"] for row in rows) == sorted({1, cores})  # a repeated count runs once


def test_the_runtime_refuses_empty_frames_and_sizes_and_handles_odd_ones():
    runtime = SegmentationRuntime(MODEL, num_threads=1)
    with pytest.raises(ValueError, match=r"H, W > 0, got shape \(0, 0, 3\)"):
        runtime.predict(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(ValueError, match="output_size"):
        runtime.predict(np.zeros((64, 96, 3), np.uint8), output_size=(0, 5))
    with pytest.raises(ValueError, match="float64"):
        runtime.predict(np.zeros((64, 96, 3)))
    # frames and outputs of any size, multiple of 8 or not, are resized to and from the model's input
    assert runtime.predict(np.zeros((7, 13, 3), np.uint8)).mask.shape == (7, 13)
    assert runtime.predict(np.zeros((64, 96, 3), np.uint8), output_size=(9, 11)).mask.shape == (9, 11)


NAMES = ["site données é", "frames 1 ü"]


@pytest.mark.slow
def test_paths_with_spaces_and_non_ascii_names_work_in_every_command(tmp_path, capsys):
    from navseg_keras.lite.video.runner import run_stream

    root = folder_dataset(tmp_path / NAMES[0], count=4, height=64, width=96)
    for split in ("train", "val"):  # file names with spaces and accents too
        for kind in ("images", "masks"):
            for path in sorted((root / split / kind).iterdir()):
                path.rename(path.with_name(f"{NAMES[1]} {path.name}"))
    spec = f"folder:{root}"
    report = tmp_path / "rapport é"
    assert _main("navseg_keras.evaluate")(["--model", MODEL, "--data", spec, "--out", str(report)]) == 0
    assert json.loads((report / "report.json").read_text())
    masks, lines = tmp_path / "masques ñ", tmp_path / "espace libre é.jsonl"
    summary = run_stream(SegmentationRuntime(MODEL, num_threads=1), str(root / "val" / "images"),
                         output=tmp_path / "vidéo 1.mkv", masks_dir=masks, freespace=lines)
    assert summary["frames_written"] == 4 and len(list(masks.iterdir())) == 4
    assert len(lines.read_text().splitlines()) == 4 and (tmp_path / "vidéo 1.mkv").stat().st_size > 0
    run = tmp_path / "exécution 1"
    args = tiny_train_args(run, tmp_path / "cache", "train.epochs=1", f"data.dataset={spec}")
    assert _main("navseg_keras.train")(args) == 0
    exported = tmp_path / "export ø"
    assert _main("navseg_keras.export.__main__")(["--model", str(run / "best.keras"), "--out", str(exported),
                                                  "--quant", "fp32", "--verify-data", spec, "--verify-n", "2"]) == 0
    assert SegmentationRuntime(next(exported.glob("*.tflite")), num_threads=1).predict(
        np.zeros((64, 96, 3), np.uint8)).mask.shape == (64, 96)
    capsys.readouterr()
