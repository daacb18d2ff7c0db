"""Several datasets in one run: specs, label files, the balanced mix, per-dataset validation."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from fixtures import folder_dataset, write_png

from navseg_keras.data.pipeline import mix_order, train_dataset
from navseg_keras.lite.core.datasets import (
    DatasetError,
    dataset_specs,
    find_dataset_split,
    find_split,
    read_labels,
    validate_split,
)
from navseg_keras.lite.recipe import ConfigError, load_config


def _ids_dataset(root, ids_ground, id_other, count=4, void=None):
    """A folder dataset whose masks hold ``ids_ground`` in the lower half, ``id_other`` above and,
    if given, a ``void`` band in the first column."""
    for split in ("train", "val"):
        for i in range(count):
            mask = np.full((16, 32), id_other, np.uint8)
            mask[8:] = ids_ground
            if void is not None:
                mask[:, 0] = void
            write_png(Path(root) / split / "images" / f"{root.name}{i}.png",
                      np.full((16, 32, 3), 40 * i, np.uint8))
            write_png(Path(root) / split / "masks" / f"{root.name}{i}.png", mask)
    return Path(root)


def test_specs_from_text_and_list(tmp_path):
    (single,) = dataset_specs("synthetic")
    assert single.name == "synthetic" and single.weight == 1.0
    specs = dataset_specs([f"folder:{tmp_path / 'my site'}", {"spec": "camvid:x", "weight": 2, "ground_ids": [3]},
                           {"spec": "synthetic", "name": "scenes", "void_ids": [255]}])
    assert [s.name for s in specs] == ["my_site", "camvid", "scenes"]
    assert specs[1].weight == 2.0 and specs[1].ground_ids == (3,) and specs[2].void_ids == (255,)


@pytest.mark.parametrize("value, message", [
    ([], "non-empty list"),
    (["synthetic", "synthetic"], "names 'synthetic' twice"),
    ([{"spec": "synthetic", "colour": 1}], "unknown key 'colour'"),
    ([{"spec": "synthetic", "ground_ids": "1"}], "list of label ids"),
    ([{"spec": "synthetic", "ground_ids": [300]}], "0-255"),
    ([{"spec": "synthetic", "weight": 0}], "weight must be a positive number"),
    ([{"spec": "synthetic", "weight": True}], "weight must be a positive number"),
    ([{"name": "a"}], "with a spec key"),
    (["nokind:/x"], "unknown kind"),
])
def test_bad_dataset_lists_are_refused_in_one_line(value, message):
    with pytest.raises(DatasetError, match=message):
        dataset_specs(value)


def test_config_refuses_top_level_ids_with_a_list_and_an_unknown_mix():
    with pytest.raises(ConfigError, match="give each entry its own"):
        load_config(None, ["data.dataset=[synthetic, 'camvid:x']", "data.ground_ids=[1]"])
    with pytest.raises(ConfigError, match="data.mix must be one of balanced, by_size"):
        load_config(None, ["data.mix=equal"])


def test_label_file_beside_images_and_masks_groups_a_folder(tmp_path):
    root = _ids_dataset(tmp_path / "site", ids_ground=7, id_other=2, void=255)
    with pytest.raises(DatasetError, match=r"label values \[2, 7\] outside the mapping"):
        validate_split(find_split(f"folder:{root}", "train"))  # no label file: binary masks expected
    (root / "labels.json").write_text(json.dumps({"ground_ids": [7], "void_ids": [255]}))
    split = validate_split(find_split(f"folder:{root}", "train"))
    labels = read_labels(split.pairs[0][1], split)
    assert labels[12, 5] == 1 and labels[2, 5] == 0 and labels[3, 0] == 255
    # the config's ids win over the file
    split = find_split(f"folder:{root}", "train", ground_ids=[2])
    assert read_labels(split.pairs[0][1], split)[2, 5] == 1
    (root / "labels.json").write_text("{ground_ids: [7]}")
    with pytest.raises(DatasetError, match="labels.json: not valid JSON"):
        find_split(f"folder:{root}", "train")


def test_folder_void_255_leaves_1_as_ground(tmp_path):
    root = _ids_dataset(tmp_path / "indoor", ids_ground=1, id_other=0, void=255)
    split = validate_split(find_split(f"folder:{root}", "train", void_ids=[255]))
    labels = read_labels(split.pairs[0][1], split)
    assert labels[12, 5] == 1 and labels[3, 0] == 255 and labels[2, 5] == 0


def test_mix_order_balances_datasets_and_resumes():
    counts, shares = [100, 10, 30], [1 / 3] * 3
    datasets, indices = mix_order(counts, shares, seed=5, first_epoch=0, epochs=3, length=120)
    for epoch in range(3):
        chosen = datasets[epoch * 120:(epoch + 1) * 120]
        assert np.bincount(chosen, minlength=3).tolist() == [40, 40, 40]
    for dataset, count in enumerate(counts):
        assert indices[datasets == dataset].max() < count
    # the small set is walked through whole permutations: every frame 4 times in an epoch
    small = indices[:120][datasets[:120] == 1]
    assert np.bincount(small, minlength=10).tolist() == [4] * 10
    resumed = mix_order(counts, shares, seed=5, first_epoch=1, epochs=3, length=120)
    np.testing.assert_array_equal(resumed[0], datasets[120:])
    np.testing.assert_array_equal(resumed[1], indices[120:])
    by_size = mix_order(counts, [c / 140 for c in counts], 5, 0, 1, 140)[0]
    assert np.bincount(by_size).tolist() == counts


def test_mixed_stream_decodes_each_dataset_with_its_own_grouping(tmp_path):
    """Dataset a says ground = 7, dataset b ground = 3; each batch element's labels follow its own."""
    a = _ids_dataset(tmp_path / "a", ids_ground=7, id_other=3)
    b = _ids_dataset(tmp_path / "b", ids_ground=3, id_other=7)
    specs = dataset_specs([{"spec": f"folder:{a}", "ground_ids": [7]}, {"spec": f"folder:{b}", "ground_ids": [3]}])
    splits = [validate_split(find_dataset_split(s, "train")) for s in specs]
    from navseg_keras.data.augment import AugmentConfig

    stream, steps = train_dataset(splits, (16, 32), 4, seed=1, epochs=1, augment_config=AugmentConfig(enabled=False))
    assert steps == 2
    for _images, labels in stream.as_numpy_iterator():
        assert np.all(labels[:, 8:] == 1) and np.all(labels[:, :8] == 0)


def test_bad_pair_in_a_mix_names_the_dataset_and_the_file(tmp_path):
    a = folder_dataset(tmp_path / "a", count=2)
    write_png(a / "train" / "masks" / "f001.png", np.full((64, 128), 9, np.uint8))
    specs = dataset_specs([f"folder:{a}", "synthetic"])
    with pytest.raises(DatasetError, match=r"dataset a split 'train'.*f001.png: label values \[9\]"):
        validate_split(find_dataset_split(specs[0], "train"))
    with pytest.raises(DatasetError, match="dataset b: .*not found"):
        find_dataset_split(dataset_specs([f"folder:{tmp_path / 'b'}"])[0], "train")


@pytest.mark.slow
def test_a_mixed_run_scores_each_dataset_and_keeps_the_best_mean(tmp_path):
    from navseg_keras.train import main

    a = folder_dataset(tmp_path / "a", count=8)
    b = folder_dataset(tmp_path / "b", count=8, binary255=False)
    run = tmp_path / "run"
    sets = ["model.width=64", "data.input_size=64x32", "train.batch_size=4", "train.epochs=2",
            "train.tensorboard=false", f"train.run_dir={run}",
            f"data.dataset=['folder:{a}', {{spec: 'folder:{b}', name: second, weight: 3}}]"]
    assert main([arg for s in sets for arg in ("--set", s)]) == 0
    with open(run / "log.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    for row in rows:
        mean = (float(row["val_a_ground_iou"]) + float(row["val_second_ground_iou"])) / 2
        assert float(row["val_ground_iou"]) == pytest.approx(mean)
    best = max(float(row["val_ground_iou"]) for row in rows)
    assert json.loads((run / "state.json").read_text())["best"] == pytest.approx(best)
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["val_datasets"]) == {"a", "second"}
    assert metrics["val"]["ground_iou"] == pytest.approx(
        np.mean([m["ground_iou"] for m in metrics["val_datasets"].values()]))
