"""navseg-adapt select and import: frames chosen with pre-labels in LabelMe, CVAT and COCO, and
labels read back into the folder layout; bad label files named. No TensorFlow."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import CAMVID, SHIPPED_INT8, VIDEO, extra, require

from navseg_keras.adapt import main as adapt
from navseg_keras.lite.core.datasets import find_split
from navseg_keras.lite.core.synthetic import generate_scene
from navseg_keras.lite.labelling.annotations import (
    AnnotationError,
    LabelNames,
    mask_from_shapes,
    mask_to_shapes,
    read_labels,
    write_coco,
    write_cvat,
    write_labelme,
)
from navseg_keras.lite.labelling.selection import Candidate, k_center, select

NAMES = LabelNames(("ground",))


def _iou(a, b):
    return ((a == 1) & (b == 1)).sum() / max(1, ((a == 1) | (b == 1)).sum())


def _masks():
    """Synthetic scenes' masks with a hole holding an island, and CamVid's road + pavement masks."""
    masks = []
    for seed in range(3):
        mask = generate_scene(seed, 128, 256)[1].copy()
        cv2.circle(mask, (120, 100), 16, 0, -1)
        cv2.circle(mask, (120, 100), 6, 1, -1)
        masks.append(mask)
    if CAMVID.exists():
        for path in sorted((CAMVID / "valannot").glob("*.png"))[:4]:
            masks.append(np.isin(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), (3, 4)).astype(np.uint8))
    return masks


@pytest.mark.parametrize("kind", ["labelme", "cvat", "coco"])
def test_a_mask_written_as_polygons_reads_back_within_one_percent(tmp_path, kind):
    tasks = []
    for index, mask in enumerate(_masks()):
        name = f"f{index}.png"
        cv2.imwrite(str(tmp_path / name), np.zeros((*mask.shape, 3), np.uint8))
        tasks.append((name, *mask.shape, mask_to_shapes(mask)))
        if kind == "labelme":
            write_labelme(tmp_path / f"f{index}.json", name, tasks[-1][3], *mask.shape)
    if kind == "cvat":
        write_cvat(tmp_path / "annotations.xml", tasks)
    if kind == "coco":
        write_coco(tmp_path / "coco.json", tasks)
    labelled = {item.image.name: item for item in read_labels(tmp_path)}
    assert len(labelled) == len(tasks)
    for index, mask in enumerate(_masks()):
        assert _iou(mask, mask_from_shapes(labelled[f"f{index}.png"], NAMES)) >= 0.99


def test_coco_rle_masks_are_read_with_pycocotools(tmp_path):
    coco_mask = extra("pycocotools.mask", "pip install 'navseg-keras[adapt]'")
    mask = _masks()[0]
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((*mask.shape, 3), np.uint8))
    rle = coco_mask.encode(np.asfortranarray(mask))
    rle["counts"] = rle["counts"].decode()
    (tmp_path / "coco.json").write_text(json.dumps({
        "images": [{"id": 1, "file_name": "a.png", "height": mask.shape[0], "width": mask.shape[1]}],
        "annotations": [{"id": 1, "image_id": 1, "category_id": 7, "segmentation": rle, "iscrowd": 1}],
        "categories": [{"id": 7, "name": "road"}]}))
    (item,) = read_labels(tmp_path / "coco.json")
    assert (mask_from_shapes(item, LabelNames(("road",))) == mask).all()


def test_k_center_takes_one_frame_from_each_group_before_a_second():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.eye(4) * 10, 25, axis=0) + rng.normal(0, 0.1, (100, 4))
    assert sorted(i // 25 for i in k_center(groups, 4)) == [0, 1, 2, 3]


def test_spread_uncertain_takes_one_frame_from_each_stretch_where_k_center_crowds_one():
    # 100 frames in time order; the look changes only over frames 60-79, elsewhere it stands still
    looks = np.zeros((100, 3))
    looks[60:80] = np.random.default_rng(0).normal(0, 5.0, (20, 3))
    candidates = [Candidate(f"f{i}", i / 99, None, uncertainty=float(i % 7), embedding=looks[i]) for i in range(100)]
    crowded = [int(c.name[1:]) // 20 for c in select(candidates, 5, "diverse_uncertain")]
    assert crowded.count(3) >= 3  # what spread_uncertain is for
    spread = [int(c.name[1:]) // 20 for c in select(candidates, 5, "spread_uncertain")]
    assert sorted(spread) == [0, 1, 2, 3, 4]
    assert [c.name for c in select(candidates, 5, "even")] == ["f10", "f30", "f49", "f69", "f89"]
    with pytest.raises(ValueError, match="at most one per group"):
        k_center(looks, 3, groups=np.repeat([0, 1], 50))


def _one_line(capsys, code, *fragments):
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip() and not line.startswith("note: ")]
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in err[0], err[0]


def _scene_folder(root, count):
    root.mkdir(parents=True, exist_ok=True)
    for seed in range(count):
        image = generate_scene(seed, 120, 160)[0]
        cv2.imwrite(str(root / f"site_{seed:03d}.jpg"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    return root


def test_select_then_import_gives_the_folder_layout_with_the_models_masks(tmp_path, capsys):
    source = _scene_folder(tmp_path / "site", 30)
    out = tmp_path / "to_label"
    assert adapt(["select", "--source", str(source), "--model", str(SHIPPED_INT8), "--count", "5",
                  "--out", str(out), "--threads", "1"]) == 0
    frames = sorted((out / "images").glob("*.png"))
    assert len(frames) == 5 and len(list((out / "images").glob("*.json"))) == 5
    assert (out / "cvat_annotations.xml").is_file() and (out / "coco.json").is_file()
    record = json.loads((out / "selection.json").read_text())
    assert record["candidates"] == 30 and len(record["frames"]) == 5
    positions = sorted(frame["position"] for frame in record["frames"])
    assert positions[0] < 0.35 and positions[-1] > 0.65  # spread over the source, not one stretch of it
    # the three pre-label formats say the same
    by_format = {name: {i.image.name: mask_from_shapes(i, NAMES) for i in read_labels(path)}
                 for name, path in (("labelme", out / "images"), ("cvat", out / "cvat_annotations.xml"),
                                    ("coco", out / "coco.json"))}
    for frame in frames:
        assert _iou(by_format["labelme"][frame.name], by_format["cvat"][frame.name]) >= 0.999
        assert _iou(by_format["labelme"][frame.name], by_format["coco"][frame.name]) >= 0.999
    imported = tmp_path / "site_labels"
    assert adapt(["import", "--labels", str(out / "coco.json"), "--ground", "ground", "--out", str(imported)]) == 0
    split = find_split(f"folder:{imported}", "train")
    assert len(split.pairs) == 5
    mask = cv2.imread(str(imported / "masks" / frames[0].name), cv2.IMREAD_GRAYSCALE)
    assert set(np.unique(mask)) <= {0, 1} and _iou(mask, by_format["labelme"][frames[0].name]) >= 0.999
    # a second import into the same folder would mix two label sets
    code = adapt(["import", "--labels", str(out / "coco.json"), "--ground", "ground", "--out", str(imported)])
    _one_line(capsys, code, "holds an earlier run's files")


def test_select_reads_a_real_video(tmp_path, capsys):
    require(VIDEO)
    out = tmp_path / "video_frames"
    assert adapt(["select", "--source", str(VIDEO), "--model", str(SHIPPED_INT8), "--count", "4",
                  "--candidates", "24", "--out", str(out), "--threads", "1"]) == 0
    names = sorted(p.stem for p in (out / "images").glob("*.png"))
    assert len(names) == 4 and all(name.startswith("frame_") for name in names)
    assert "selected 4 of 24 candidate frames" in capsys.readouterr().out


def _labelme(folder, stem, shapes, height=40, width=60, image=True):
    if image:
        cv2.imwrite(str(folder / f"{stem}.png"), np.zeros((height, width, 3), np.uint8))
    (folder / f"{stem}.json").write_text(json.dumps({
        "imagePath": f"{stem}.png", "imageHeight": height, "imageWidth": width,
        "shapes": [{"label": label, "points": points, "shape_type": "polygon"} for label, points in shapes]}))


SQUARE = [[0, 20], [59, 20], [59, 39], [0, 39]]


@pytest.mark.parametrize("case, fragments", [
    ("missing image", ["a.json", "its image a.png is missing"]),
    ("outside", ["a.json", "outside its 60x40 image"]),
    ("unknown label", ["a.json", "label 'gravel' is not named", "add it to one of them"]),
    ("twice", ["a.png is labelled twice"]),
    ("coco twice", ["coco.json", "a.png is labelled twice"]),
    ("one name two meanings", ["label 'floor' is given two meanings"]),
])
def test_bad_label_files_are_named_in_one_line(tmp_path, capsys, case, fragments):
    labels = tmp_path / "labels"
    labels.mkdir()
    ground = "floor"
    extra = []
    if case == "missing image":
        _labelme(labels, "a", [("floor", SQUARE)], image=False)
    elif case == "outside":
        _labelme(labels, "a", [("floor", [[0, 20], [75, 20], [75, 39]])])
    elif case == "unknown label":
        _labelme(labels, "a", [("floor", SQUARE), ("gravel", SQUARE)])
    elif case == "twice":
        _labelme(labels, "a", [("floor", SQUARE)])
        sub = labels / "again"
        sub.mkdir()
        (sub / "a.json").write_text(json.dumps({"imagePath": "../a.png", "shapes": []}))
    elif case == "coco twice":
        cv2.imwrite(str(labels / "a.png"), np.zeros((40, 60, 3), np.uint8))
        entry = {"file_name": "a.png", "height": 40, "width": 60}
        (labels / "coco.json").write_text(json.dumps({
            "images": [{"id": 1, **entry}, {"id": 2, **entry}], "annotations": [],
            "categories": [{"id": 1, "name": "floor"}]}))
    else:
        _labelme(labels, "a", [("floor", SQUARE)])
        extra = ["--void", "floor"]
    code = adapt(["import", "--labels", str(labels), "--ground", ground, *extra, "--out", str(tmp_path / "out")])
    _one_line(capsys, code, *fragments)
    assert not (tmp_path / "out").exists(), "nothing is written before every label file is checked"


def test_import_maps_names_to_ground_not_ground_and_void(tmp_path):
    labels = tmp_path / "labels"
    labels.mkdir()
    _labelme(labels, "a", [("road", [[0, 20], [59, 20], [59, 39], [0, 39]]),
                           ("person", [[10, 25], [20, 25], [20, 35], [10, 35]]),
                           ("unlabeled", [[40, 0], [59, 0], [59, 10], [40, 10]])])
    out = tmp_path / "out"
    assert adapt(["import", "--labels", str(labels), "--ground", "road,sidewalk", "--not-ground", "person",
                  "--void", "unlabeled", "--out", str(out)]) == 0
    mask = cv2.imread(str(out / "masks" / "a.png"), cv2.IMREAD_GRAYSCALE)
    assert mask[30, 5] == 1 and mask[30, 15] == 0 and mask[5, 50] == 255 and mask[5, 5] == 0
    assert json.loads((out / "labels.json").read_text()) == {"ground_ids": [1], "void_ids": [255]}
    assert Path(out / "images" / "a.png").is_file()


def test_two_images_with_one_stem_are_refused(tmp_path, capsys):
    labels = tmp_path / "labels"
    for folder in ("day", "night"):
        (labels / folder).mkdir(parents=True)
        _labelme(labels / folder, "a", [("floor", SQUARE)])
    code = adapt(["import", "--labels", str(labels), "--ground", "floor", "--out", str(tmp_path / "out")])
    _one_line(capsys, code, "share the stem 'a'", "rename one")


def test_an_empty_ground_list_is_refused():
    with pytest.raises(AnnotationError, match="--ground: give at least one"):
        LabelNames(("", " "))
