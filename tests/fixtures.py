"""What several test modules share: small datasets written in each supported layout, and running a
command as a user does (``python -m``) with its one-line error checked."""

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.synthetic import generate_scene


def write_png(path, array):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if array.ndim == 3 and array.shape[2] == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    assert cv2.imwrite(str(path), array)
    return path


def scene(i, height=64, width=128):
    return generate_scene(1000 + i, height, width)


def folder_dataset(root, count=6, height=64, width=128, splits=("train", "val"), binary255=True):
    for split in splits:
        for i in range(count):
            image, mask = scene(i + (100 if split == "val" else 0), height, width)
            write_png(Path(root) / split / "images" / f"f{i:03d}.png", image)
            write_png(Path(root) / split / "masks" / f"f{i:03d}.png", mask * (255 if binary255 else 1))
    return Path(root)


def camvid_dataset(root, count=4, height=48, width=64):
    """CamVid SegNet layout: split/ and splitannot/ with label ids 0-11."""
    rng = np.random.default_rng(0)
    for split in ("train", "val"):
        for i in range(count):
            image, _ = scene(i, height, width)
            ids = rng.integers(0, 12, (height, width)).astype(np.uint8)
            write_png(Path(root) / split / f"0001TP_{i:06d}.png", image)
            write_png(Path(root) / f"{split}annot" / f"0001TP_{i:06d}.png", ids)
    return Path(root)


def cityscapes_dataset(root, height=32, width=64):
    rng = np.random.default_rng(1)
    ids = rng.integers(0, 34, (height, width)).astype(np.uint8)
    image, _ = scene(0, height, width)
    stem = "aachen_000000_000019"
    write_png(Path(root) / "leftImg8bit" / "train" / "aachen" / f"{stem}_leftImg8bit.png", image)
    write_png(Path(root) / "gtFine" / "train" / "aachen" / f"{stem}_gtFine_labelIds.png", ids)
    return Path(root), ids


def kitti_dataset(root, height=32, width=64):
    image, mask = scene(0, height, width)
    colours = np.zeros((height, width, 3), np.uint8)
    colours[mask == 1] = (255, 0, 255)
    colours[mask == 0] = (255, 0, 0)
    colours[:4] = 0  # an unlabelled band
    write_png(Path(root) / "training" / "image_2" / "um_000000.png", image)
    write_png(Path(root) / "training" / "gt_image_2" / "um_road_000000.png", colours)
    write_png(Path(root) / "training" / "gt_image_2" / "um_lane_000000.png", colours)
    return Path(root), mask


TINY_TRAIN = ["model.width=64", "data.input_size=128x64", "data.synthetic_train=16", "data.synthetic_val=8",
              "train.batch_size=4", "train.tensorboard=false"]


def tiny_train_args(run_dir, cache, *extra):
    """Command-line arguments for a seconds-long training run on synthetic scenes."""
    sets = [*TINY_TRAIN, f"train.run_dir={run_dir}", f"data.dataset=synthetic:{cache}", *extra]
    return [arg for s in sets for arg in ("--set", s)]


REPO = Path(__file__).resolve().parents[1]


def run_module(*args, timeout=300):
    """``python -m ARGS`` from the checkout, its output captured."""
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def one_line_error(result, *fragments):
    """Asserts that a command failed with exit 2 and one ``error:`` line holding every fragment; returns the line."""
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def command_flags():
    """``(where, action)`` of every flag of every command (subcommands' too), caught as the command is about
    to parse: what the CLI-vocabulary tests walk."""
    import argparse
    import importlib

    from navseg_keras.__main__ import COMMANDS

    class Caught(Exception):
        pass

    found = []

    def walk(parser, where):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{where} {name}")
            elif action.option_strings and action.option_strings != ["-h", "--help"]:
                found.append((where, action))

    def grab(self, *args, **kwargs):
        walk(self, self.prog.removeprefix("navseg "))
        raise Caught

    original = argparse.ArgumentParser.parse_args
    argparse.ArgumentParser.parse_args = grab
    try:
        for module, _ in COMMANDS.values():
            try:
                importlib.import_module(module).main([])
            except Caught:
                pass
            except ImportError:  # a command of the TensorFlow half, in the TensorFlow-free venv
                continue
    finally:
        argparse.ArgumentParser.parse_args = original
    return found


def bench_flags():
    """``(script, action)`` of every flag of the bench/ scripts, caught as each is about to parse."""
    import argparse
    import importlib.util

    class Caught(Exception):
        pass

    found = []

    def grab(self, *args, **kwargs):
        found.extend((self.prog, action) for action in self._actions
                     if action.option_strings and action.option_strings != ["-h", "--help"])
        raise Caught

    original, argv = argparse.ArgumentParser.parse_args, sys.argv
    argparse.ArgumentParser.parse_args = grab
    try:
        for path in sorted((REPO / "bench").glob("*.py")):
            spec = importlib.util.spec_from_file_location(f"bench_{path.stem}", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.argv = [str(path)]
            try:
                module.main()
            except Caught:
                pass
    finally:
        argparse.ArgumentParser.parse_args, sys.argv = original, argv
    return found


def flag_kind(action):
    """What a flag takes: its type's name and how many values (``nargs``)."""
    return f"{getattr(action.type, '__name__', 'str')}{'' if action.nargs is None else f' x{action.nargs}'}"
