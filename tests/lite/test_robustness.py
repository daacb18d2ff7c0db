"""The corruption benchmark: corruptions deterministic and geometric ones applied to labels, the scores
and mCE, and bad input named."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8, extra

from navseg_keras.lite.core.datasets import find_split, validate_split
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.lite.scoring.corruption_benchmark import run_benchmark, summarize
from navseg_keras.lite.scoring.corruptions import (
    CORRUPTIONS,
    ROBOT,
    CorruptionError,
    apply_corruption,
    resolve_corruptions,
    resolve_severities,
)


@pytest.mark.parametrize("name", sorted(ROBOT))
def test_robot_corruptions_are_deterministic_and_grow_with_severity(name):
    image, labels = generate_scene(5, 96, 128)
    first = apply_corruption(name, image, labels, 3, seed=0, index=2)
    again = apply_corruption(name, image, labels, 3, seed=0, index=2)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert first[0].shape == image.shape and first[0].dtype == np.uint8
    changes = [np.abs(apply_corruption(name, image, labels, s, 0, 2)[0].astype(int) - image).mean() for s in (1, 5)]
    assert 0 < changes[0] < changes[1], changes


def test_geometric_corruptions_move_the_labels_and_void_the_new_border():
    image, labels = generate_scene(6, 96, 128)
    for name in ("camera_roll", "camera_pitch"):
        warped_image, warped_labels = apply_corruption(name, image, labels, 5, 0, 0)
        assert (warped_labels == VOID).any() and not np.array_equal(warped_labels, labels)
        assert set(np.unique(warped_labels)) <= {0, 1, VOID}
    for name in ("low_light", "glare", "lens_drops"):
        assert np.array_equal(apply_corruption(name, image, labels, 5, 0, 0)[1], labels)


def test_imagenet_c_corruptions_come_from_imagecorruptions():
    extra("imagecorruptions", "pip install 'navseg-keras[robustness]'")
    image, labels = generate_scene(7, 96, 128)
    for name in ("gaussian_noise", "fog", "glass_blur", "motion_blur"):
        out, same_labels = apply_corruption(name, image, labels, 2, 0, 1)
        assert out.shape == image.shape and out.dtype == np.uint8 and same_labels is labels
        assert np.array_equal(out, apply_corruption(name, image, labels, 2, 0, 1)[0]), name


def test_names_and_severities_are_checked():
    assert resolve_corruptions("robot,fog") == [*ROBOT, "fog"]
    assert resolve_corruptions("all") == list(CORRUPTIONS)
    assert resolve_severities("1-5") == [1, 2, 3, 4, 5] and resolve_severities("1,3") == [1, 3]
    with pytest.raises(CorruptionError, match=r"unknown corruption 'fogg'; valid: imagenet-c, .*all \(groups\) or .*fog"):
        resolve_corruptions("fogg")
    for bad in ("0", "6", "0-5"):
        with pytest.raises(CorruptionError, match="each severity must be one of 1, 2, 3, 4, 5"):
            resolve_severities(bad)


def test_benchmark_scores_and_the_baseline_has_mce_one(tmp_path):
    split = find_split(f"synthetic:{tmp_path}", "val", synthetic_count=3, synthetic_size=(120, 160))
    split = validate_split(split)
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    results = summarize(run_benchmark({"a": runtime, "b": runtime}, split, ["low_light", "camera_roll"], [1, 5]),
                        baseline="b")
    a = results["a"]
    assert set(a["corruptions"]) == {"low_light", "camera_roll"} and set(a["corruptions"]["low_light"]) == {1, 5}
    assert a["summary"]["mce"] == 1.0 and results["b"]["ce"] == {"low_light": 1.0, "camera_roll": 1.0}
    values = [c["ground_iou"] for by in a["corruptions"].values() for c in by.values()]
    assert a["summary"]["corrupted_miou"] == pytest.approx(np.mean(values), abs=1e-6)
    assert a["summary"]["relative_robustness"] == pytest.approx(np.mean(values) / a["clean"]["ground_iou"], abs=1e-5)
    for level in (1, 5):  # the mean over the corruptions at each severity (the "at least ENet's" target)
        at_level = [by[level]["ground_iou"] for by in a["corruptions"].values()]
        assert a["summary"]["severity_miou"][level] == pytest.approx(np.mean(at_level), abs=1e-6)


def _command(*args):
    return subprocess.run([sys.executable, "-m", "navseg_keras.robustness", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=300)


def test_robustness_command_writes_its_reports_and_names_bad_input(tmp_path):
    split = find_split(f"synthetic:{tmp_path / 'syn'}", "val", synthetic_count=2, synthetic_size=(120, 160))
    data = f"folder:{tmp_path / 'syn' / split.pairs[0][0].split('/')[-3]}"
    result = _command("--model", str(SHIPPED_INT8), "--data", data, "--corruptions", "night,glare",
                      "--severities", "1,3", "--out", str(tmp_path / "out"), "--threads", "1")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert report["images"] == 2 and set(report["results"]["navseg_pruned_int8"]["corruptions"]) == {"night", "glare"}
    markdown = (tmp_path / "out" / "robustness.md").read_text()
    assert "| night |" in markdown and "| model | sev 1 | sev 3 |" in markdown
    for args, fragment in ((("--corruptions", "smog"), "unknown corruption 'smog'"),
                           (("--severities", "6"), "--severities 6: each severity must be one of 1, 2, 3, 4, 5"),
                           (("--severities", "0"), "--severities 0"),
                           (("--baseline", "enet"), "--baseline enet: not one of the models")):
        bad = _command("--model", str(SHIPPED_INT8), "--data", data, *args)
        assert bad.returncode == 2 and fragment in bad.stderr and bad.stderr.count("\n") == 1, bad.stderr
    missing = _command("--model", str(tmp_path / "none.tflite"), "--data", data)
    assert missing.returncode == 2 and "model file not found" in missing.stderr
    # --config: the recipe's one dataset (its grouping kept) and its eval split; a recipe of two is refused
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"data:\n  dataset:\n    - spec: {data}\n      name: site\n      void_ids: [255]\n")
    result = _command("--model", str(SHIPPED_INT8), "--config", str(recipe), "--corruptions", "night",
                      "--severities", "1", "--out", str(tmp_path / "out2"), "--threads", "1")
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "out2" / "robustness.json").read_text())["data"] == data
    recipe.write_text(f"data:\n  dataset: [{data}, {data}x]\n")
    two = _command("--model", str(SHIPPED_INT8), "--config", str(recipe))
    assert two.returncode == 2 and "the benchmark scores one: give --data" in two.stderr, two.stderr
