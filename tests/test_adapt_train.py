"""navseg-adapt train and export on a tiny parent model and six labelled synthetic frames."""

import csv
import json

import numpy as np
import pytest
from fixtures import scene, write_png

from navseg_keras.adapt import main as adapt
from navseg_keras.lite.runtime import SegmentationRuntime


def _site(root, count=6):
    for i in range(count):
        image, mask = scene(200 + i, 64, 128)
        write_png(root / "images" / f"site_{i}.png", image)
        write_png(root / "masks" / f"site_{i}.png", mask)  # 0/1, as navseg-adapt import writes
    (root / "labels.json").write_text(json.dumps({"ground_ids": [1], "void_ids": [255]}))
    return root


@pytest.mark.slow
def test_train_scores_before_and_after_on_held_back_frames_and_export_writes_a_card(tmp_path, capsys):
    from navseg_keras.model.builders import build_navseg

    parent = tmp_path / "parent.keras"
    build_navseg((64, 128, 3), width=64).save(parent)
    site, run = _site(tmp_path / "site"), tmp_path / "adapted"
    # --config: the parent's recipe gives the fine-tune its augmentation (and export its counts)
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("data:\n  augment:\n    hue: 0.1\n  input_size: 512x256\nexport:\n  calib_n: 3\n  verify_n: 2\n")
    assert adapt(["train", "--data", str(site), "--model", str(parent), "--out", str(run), "--epochs", "1",
                  "--steps", "2", "--threads", "1", "--config", str(recipe)]) == 0
    import yaml

    trained = yaml.safe_load((run / "run" / "config.yaml").read_text())
    assert trained["data"]["augment"]["hue"] == 0.1 and trained["data"]["input_size"] == "128x64"  # the parent's size
    assert trained["train"]["epochs"] == 1 and trained["train"]["validate"] is False
    report = json.loads((run / "adapt_report.json").read_text())
    assert report["input_size"] == "128x64" and len(report["held_back"]) == 1 and len(report["trained_on"]) == 5
    assert 0 <= report["ground_iou_before"] <= 1 and 0 <= report["ground_iou_after"] <= 1
    assert len(list((run / "overlays").glob("*.png"))) == 1 and (run / "adapted.keras").is_file()
    assert "held-back frames" in capsys.readouterr().out
    # run again (as after a kill): the finished run resumes with nothing left to do, the report stands;
    # without the recipe it is another config, refused rather than mixed
    assert adapt(["train", "--data", str(site), "--model", str(parent), "--out", str(run), "--epochs", "1",
                  "--steps", "2", "--threads", "1", "--config", str(recipe)]) == 0
    assert json.loads((run / "adapt_report.json").read_text())["held_back"] == report["held_back"]
    assert adapt(["export", "--run", str(run), "--config", str(recipe)]) == 0
    exported = json.loads((run / "export" / "export_report.json").read_text())
    assert exported["calibration"]["images"] == 3 and exported["verification"]["images"] == 1  # 1 held-back frame
    card = (run / "export" / "adapted.md").read_text()
    assert str(parent) in card and "held back 1" in card and "calibrated on the site's training frames" in card
    runtime = SegmentationRuntime(run / "export" / "adapted_int8.tflite", num_threads=1)
    assert runtime.input_size == (64, 128)
    assert runtime.predict(np.zeros((64, 128, 3), np.uint8)).mask.shape == (64, 128)


def test_train_refuses_a_tflite_parent_and_a_folder_without_frames(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code = adapt(["train", "--data", str(tmp_path / "empty"), "--model", "m.tflite", "--out", str(tmp_path / "r")])
    assert code == 2 and "needs the .keras model" in capsys.readouterr().err
    code = adapt(["export", "--run", str(tmp_path / "nothing")])
    assert code == 2 and "run navseg-adapt train first" in capsys.readouterr().err


@pytest.mark.slow
def test_run_stops_for_labelling_then_goes_on_from_the_first_stage_not_done(tmp_path, capsys):
    from navseg_keras.model.builders import build_navseg

    parent = tmp_path / "parent.keras"
    build_navseg((64, 128, 3), width=64).save(parent)
    source = tmp_path / "video_frames"
    for i in range(8):
        write_png(source / f"frame_{i:03d}.png", scene(300 + i, 64, 128)[0])
    out = tmp_path / "site"
    command = ["run", "--source", str(source), "--model", str(parent), "--out", str(out), "--count", "4",
               "--candidates", "8", "--epochs", "1", "--steps", "2", "--threads", "1"]
    assert adapt(command) == 0  # not a terminal: select, then stop for the labels
    assert "--yes" in capsys.readouterr().err
    assert len(list((out / "select" / "images").glob("*.json"))) == 4 and not (out / "data").exists()
    assert adapt(command + ["--yes"]) == 0
    assert len(list((out / "data" / "masks").glob("*.png"))) == 4
    report = json.loads((out / "train" / "adapt_report.json").read_text())
    assert len(report["trained_on"]) == 3 and len(report["held_back"]) == 1
    assert (out / "train" / "export" / "adapted_int8.tflite").is_file()
    # train.validate=false: adapt scores the held-back frames itself, so the run scores no val split
    assert "val" not in json.loads((out / "train" / "run" / "metrics.json").read_text())
    with open(out / "train" / "run" / "log.csv", newline="") as handle:  # Keras's CSVLogger keeps NA columns
        assert {row.get("val_loss", "NA") for row in csv.DictReader(handle)} == {"NA"}
    assert "adapted model for the board" in capsys.readouterr().out
    stamp = (out / "train" / "adapted.keras").stat().st_mtime_ns
    assert adapt(command + ["--yes"]) == 0  # everything done: nothing is run again
    assert (out / "train" / "adapted.keras").stat().st_mtime_ns == stamp
    code = adapt(["run", "--source", str(source), "--model", "m.tflite", "--out", str(tmp_path / "x")])
    assert code == 2 and "needs the .keras model" in capsys.readouterr().err


def test_self_adapts_without_labels_guards_the_result_and_never_touches_the_parent(tmp_path, capsys):
    from navseg_keras.model.builders import build_navseg

    parent = tmp_path / "parent.keras"
    build_navseg((64, 128, 3), width=64).save(parent)
    before = parent.read_bytes()
    frames = tmp_path / "video"
    for i in range(6):
        write_png(frames / f"{i:03d}.png", scene(300 + i, 64, 128)[0])
    run = tmp_path / "self"
    code = adapt(["self", "--source", str(frames), "--model", str(parent), "--out", str(run), "--frames", "4",
                  "--threshold", "0.51", "--epochs", "1", "--steps", "2", "--threads", "1"])
    out = capsys.readouterr()
    assert "pseudo-labelled 4 frames" in out.out and "guard on 6 site frames" in out.out
    report = json.loads((run / "adapt_report.json").read_text())
    assert report["label_free"]["frames"] == 4 and 0 <= report["label_free"]["kept_share"] <= 1
    assert len(list((run / "pseudo" / "train" / "masks").glob("*.png"))) == 4
    assert parent.read_bytes() == before  # the parent is never overwritten
    if report["label_free"]["refused"] is None:  # a random parent may or may not pass the guard: both ends named
        assert code == 0 and (run / "adapted.keras").is_file()
    else:
        assert code == 2 and (run / "refused.keras").is_file() and not (run / "adapted.keras").exists()
        assert "the adapted model is refused" in out.err


@pytest.mark.slow
def test_adapting_the_shipped_model_to_a_site_it_does_badly_on_beats_the_parent_on_held_back_frames(tmp_path):
    """navseg_general finds a third of the synthetic scenes' ground (0.334 ground IoU); 60 steps of adapt
    train on four of six frames raised the two held-back ones to 0.391 here. A fine-tune that does not
    reach the adapted file (the parent copied, the epochs ignored) leaves after == before and fails."""
    from conftest import REPO

    site = tmp_path / "site"
    for i in range(6):
        image, mask = scene(200 + i, 256, 512)
        write_png(site / "images" / f"site_{i}.png", image)
        write_png(site / "masks" / f"site_{i}.png", mask)
    (site / "labels.json").write_text(json.dumps({"ground_ids": [1], "void_ids": [255]}))
    run = tmp_path / "adapted"
    assert adapt(["train", "--data", str(site), "--model", str(REPO / "saved_models" / "navseg_general.keras"),
                  "--out", str(run), "--epochs", "6", "--steps", "10", "--holdout", "0.34", "--threads", "2"]) == 0
    report = json.loads((run / "adapt_report.json").read_text())
    assert len(report["held_back"]) == 2 and report["ground_iou_before"] < 0.5
    assert report["ground_iou_after"] >= report["ground_iou_before"] + 0.03, report
