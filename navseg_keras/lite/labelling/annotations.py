"""Ground masks as labelling-tool polygons and back: LabelMe JSON, CVAT "images 1.1" XML, COCO JSON.

A mask (1 ground, 0 not ground) is written as the outer contours of its ground regions, labelled
``ground``, each followed by the contours of its holes, labelled ``not_ground``: drawn in file
order (CVAT: ``z_order``), the shapes give the mask back (``mask_from_shapes``). A pre-labelled
task written here lets the user correct the current model's masks instead of drawing them.

Reading maps each label name to ground (1), not ground (0) or void (255) through a
:class:`LabelNames`; pixels no shape covers are not ground. A label file whose image is missing,
a shape outside its image, an unknown label name, or a frame labelled twice is an
:class:`AnnotationError` naming the file. COCO RLE segmentations need pycocotools
(``pip install 'navseg-keras[adapt]'``).
"""

import json
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.labels import VOID
from navseg_keras.lite.core.outputs import write_bytes_atomic, write_text_atomic
from navseg_keras.lite.core.textfiles import InputError, read_json

GROUND, NOT_GROUND = "ground", "not_ground"
OUTSIDE_TOLERANCE = 1.0  # pixels: tools place vertices on the border, or just past it


class AnnotationError(UserError):
    """A label file that cannot be read as asked; the message names the file."""


@dataclass
class Shape:
    """One polygon (``points``: (N, 2) float x, y in pixels) or, for COCO RLE, a ``mask``."""

    label: str
    points: np.ndarray | None = None
    mask: np.ndarray | None = None


@dataclass
class LabelledImage:
    """The shapes of one image, in drawing order, with the label file they came from."""

    image: Path
    height: int
    width: int
    shapes: list
    source: Path


@dataclass
class LabelNames:
    """Which label names mean ground, not ground and void."""

    ground: tuple
    not_ground: tuple = (NOT_GROUND, "background")
    void: tuple = ()

    def __post_init__(self):
        self.ground, self.not_ground, self.void = (tuple(n.strip() for n in names if n.strip())
                                                   for names in (self.ground, self.not_ground, self.void))
        if not self.ground:
            raise AnnotationError("--ground: give at least one label name that means ground, e.g. --ground road,floor")
        seen = {}
        for value, names in ((1, self.ground), (0, self.not_ground), (VOID, self.void)):
            for name in names:
                if name in seen and seen[name] != value:
                    raise AnnotationError(f"label {name!r} is given two meanings (--ground, --not-ground, --void)")
                seen[name] = value
        self.values = seen

    def value(self, label, source):
        if label not in self.values:
            raise AnnotationError(f"{source}: label {label!r} is not named by --ground {','.join(self.ground)}, "
                                  f"--not-ground {','.join(self.not_ground)} or --void {','.join(self.void) or '(none)'}; "
                                  "add it to one of them")
        return self.values[label]


def mask_to_shapes(mask):
    """The polygons of a 0/1 mask, outermost first: each ground region's outline (``ground``),
    then each hole's (``not_ground``, traced on the hole's own pixels), then the ground islands
    inside holes, and so on; drawn in this order they give the mask back."""
    mask = np.ascontiguousarray(mask, np.uint8)
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    parents = hierarchy[0][:, 3]
    depth = []
    for index in range(len(contours)):
        level, parent = 0, parents[index]
        while parent != -1:
            level, parent = level + 1, parents[parent]
        depth.append(level)
    shapes = []
    for index in sorted(range(len(contours)), key=lambda i: depth[i]):
        if depth[index] % 2 == 0:  # a ground region's outline, on its own pixels
            shapes.append(Shape(GROUND, contours[index][:, 0, :].astype(np.float64)))
            continue
        # A hole's contour runs over the ground pixels around it: trace the hole's own pixels instead.
        inside = np.zeros_like(mask)
        cv2.fillPoly(inside, [contours[index]], 1)
        hole = (inside & (mask == 0)).astype(np.uint8)
        for outline in cv2.findContours(hole, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]:
            shapes.append(Shape(NOT_GROUND, outline[:, 0, :].astype(np.float64)))
    return shapes


def mask_from_shapes(labelled, names):
    """The 0/1/255 mask of a :class:`LabelledImage`: its shapes drawn in order over not ground."""
    mask = np.zeros((labelled.height, labelled.width), np.uint8)
    for shape in labelled.shapes:
        value = names.value(shape.label, labelled.source)
        if shape.mask is not None:
            if shape.mask.shape != mask.shape:
                raise AnnotationError(f"{labelled.source}: a {shape.label!r} mask of {shape.mask.shape[1]}x"
                                      f"{shape.mask.shape[0]} on the {labelled.width}x{labelled.height} image")
            mask[shape.mask.astype(bool)] = value
            continue
        points = shape.points
        if len(points) < 3:
            continue  # a degenerate shape covers no area: nothing to draw
        low, high = points.min(axis=0), points.max(axis=0)
        if (low < -OUTSIDE_TOLERANCE).any() or high[0] > labelled.width - 1 + OUTSIDE_TOLERANCE or \
                high[1] > labelled.height - 1 + OUTSIDE_TOLERANCE:
            raise AnnotationError(f"{labelled.source}: a {shape.label!r} polygon of {labelled.image.name} reaches "
                                  f"({high[0]:.0f}, {high[1]:.0f}) or ({low[0]:.0f}, {low[1]:.0f}), outside its "
                                  f"{labelled.width}x{labelled.height} image")
        cv2.fillPoly(mask, [np.round(points).astype(np.int32)], int(value))
    return mask


# ---- writing

def write_labelme(path, image_name, shapes, height, width):
    """One LabelMe JSON (``imagePath`` relative to the JSON's folder)."""
    document = {"version": "5.4.1", "flags": {}, "imagePath": image_name, "imageData": None,
                "imageHeight": int(height), "imageWidth": int(width),
                "shapes": [{"label": s.label, "points": s.points.tolist(), "group_id": None, "description": "",
                            "shape_type": "polygon", "flags": {}} for s in shapes]}
    write_text_atomic(path, json.dumps(document))


def write_cvat(path, images):
    """One CVAT "for images 1.1" XML; ``images``: ``[(name, height, width, shapes), ...]``."""
    root = ElementTree.Element("annotations")
    ElementTree.SubElement(root, "version").text = "1.1"
    meta = ElementTree.SubElement(ElementTree.SubElement(root, "meta"), "task")
    labels = ElementTree.SubElement(meta, "labels")
    for name in (GROUND, NOT_GROUND):
        label = ElementTree.SubElement(labels, "label")
        ElementTree.SubElement(label, "name").text = name
        ElementTree.SubElement(label, "type").text = "polygon"
    for index, (name, height, width, shapes) in enumerate(images):
        image = ElementTree.SubElement(root, "image", id=str(index), name=name, width=str(width), height=str(height))
        for order, shape in enumerate(shapes):
            ElementTree.SubElement(image, "polygon", label=shape.label, source="auto", occluded="0",
                                   z_order=str(order),
                                   points=";".join(f"{x:.2f},{y:.2f}" for x, y in shape.points))
    ElementTree.indent(root)
    write_bytes_atomic(path, ElementTree.tostring(root, encoding="utf-8", xml_declaration=True))


def write_coco(path, images):
    """One COCO instances JSON; ``images``: ``[(file name, height, width, shapes), ...]``; each
    shape one annotation, in drawing order (holes as ``not_ground`` after their region)."""
    categories = {GROUND: 1, NOT_GROUND: 2}
    document = {"images": [], "annotations": [],
                "categories": [{"id": i, "name": n, "supercategory": ""} for n, i in categories.items()]}
    for image_id, (name, height, width, shapes) in enumerate(images, start=1):
        document["images"].append({"id": image_id, "file_name": name, "height": int(height), "width": int(width)})
        for shape in shapes:
            x, y = shape.points[:, 0], shape.points[:, 1]
            document["annotations"].append({
                "id": len(document["annotations"]) + 1, "image_id": image_id, "category_id": categories[shape.label],
                "segmentation": [shape.points.reshape(-1).tolist()], "iscrowd": 0,
                "area": float(cv2.contourArea(shape.points.astype(np.float32))),
                "bbox": [float(x.min()), float(y.min()), float(x.max() - x.min()), float(y.max() - y.min())]})
    write_text_atomic(path, json.dumps(document))


# ---- reading

def read_labels(path, images_dir=None):
    """The :class:`LabelledImage` list of a label file or folder: LabelMe JSONs (one per image),
    a CVAT XML, a COCO JSON, or a folder holding any of them. Images are looked up beside the
    label file, in ``images_dir``, or by the path the file gives."""
    path = Path(path)
    if not path.exists():
        raise AnnotationError(f"--labels {path}: no such file or folder")
    files = sorted(p for p in path.rglob("*") if p.suffix.lower() in (".json", ".xml")) if path.is_dir() else [path]
    if not files:
        raise AnnotationError(f"--labels {path}: holds no .json (LabelMe, COCO) or .xml (CVAT) label files")
    labelled, seen = [], {}
    for file in files:
        for item in _read_file(file, images_dir):
            key = item.image.resolve()
            if key in seen:
                raise AnnotationError(f"{item.source}: {item.image.name} is labelled twice (also in {seen[key]}); "
                                      "keep one of them")
            seen[key] = item.source
            labelled.append(item)
    return labelled


# what a file of the right kind but the wrong shape raises inside a reader (a list where a mapping
# belongs, a missing key, a count that is not a number): one AnnotationError naming the file
SHAPE_ERRORS = (KeyError, TypeError, AttributeError, ValueError, IndexError, OverflowError)


def _read_file(file, images_dir):
    if file.suffix.lower() == ".xml":
        return _shaped(_read_cvat, "a CVAT 'images 1.1' file", file, images_dir)
    try:
        document = read_json(file, "label file", kind=(dict, list))
    except InputError as error:
        raise AnnotationError(str(error)) from None
    if isinstance(document, dict) and "shapes" in document:
        return [_shaped(_read_labelme, "a LabelMe file", file, document, images_dir)]
    if isinstance(document, dict) and "images" in document and "annotations" in document:
        return _shaped(_read_coco, "COCO instances", file, document, images_dir)
    raise AnnotationError(f"{file}: neither a LabelMe file (no 'shapes') nor COCO instances (no 'images' and "
                          "'annotations')")


def _shaped(reader, kind, file, *args):
    try:
        return reader(file, *args)
    except SHAPE_ERRORS as error:
        detail = " ".join(str(error).split())
        raise AnnotationError(f"{file}: not {kind} as their tools write them ({type(error).__name__}: "
                              f"{detail[:120]})") from None


def _find_image(name, file, images_dir):
    candidates = [file.parent / name, *([Path(images_dir) / Path(name).name] if images_dir else []),
                  file.parent / "images" / Path(name).name, file.parent.parent / "images" / Path(name).name]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise AnnotationError(f"{file}: its image {name} is missing (looked in "
                          f"{', '.join(str(c.parent) for c in candidates)}); pass --images DIR")


def _image_size(image, file):
    read = cv2.imread(str(image), cv2.IMREAD_UNCHANGED)
    if read is None:
        raise AnnotationError(f"{file}: its image {image} cannot be read")
    return read.shape[:2]


def _checked_size(image, file, height, width):
    actual = _image_size(image, file)
    if height is not None and (int(height), int(width)) != actual:
        raise AnnotationError(f"{file}: says {image.name} is {width}x{height}, the file is {actual[1]}x{actual[0]}")
    return actual


def _points(values, file, what):
    try:
        points = np.asarray(values, np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        raise AnnotationError(f"{file}: {what} has points that are not x, y pairs") from None
    if not np.isfinite(points).all():
        raise AnnotationError(f"{file}: {what} has a point that is not a finite number")
    return points


def _read_labelme(file, document, images_dir):
    image = _find_image(document.get("imagePath") or f"{file.stem}.png", file, images_dir)
    height, width = _checked_size(image, file, document.get("imageHeight"), document.get("imageWidth"))
    shapes = []
    for index, shape in enumerate(document["shapes"]):
        kind = shape.get("shape_type", "polygon")
        points = _points(shape.get("points", []), file, f"shape {index}")
        if kind == "rectangle" and len(points) == 2:
            (x0, y0), (x1, y1) = points
            points = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        elif kind != "polygon":
            raise AnnotationError(f"{file}: shape {index} is a {kind}; ground labels are polygons or rectangles")
        shapes.append(Shape(str(shape.get("label", "")), points))
    return LabelledImage(image, height, width, shapes, file)


def _read_cvat(file, images_dir):
    try:
        root = ElementTree.parse(file).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise AnnotationError(f"{file}: not readable XML ({error})") from None
    if root.tag != "annotations":
        raise AnnotationError(f"{file}: not a CVAT 'images 1.1' file (its root is <{root.tag}>, not <annotations>)")
    labelled = []
    for element in root.iter("image"):
        name = element.get("name", "")
        image = _find_image(name, file, images_dir)
        height, width = _checked_size(image, file, element.get("height"), element.get("width"))
        ordered = []
        for position, child in enumerate(element):
            if child.tag not in ("polygon", "box"):
                continue
            what = f"{child.tag} {position} of {name}"
            if child.tag == "box":
                x0, y0, x1, y1 = (float(child.get(k)) for k in ("xtl", "ytl", "xbr", "ybr"))
                points = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
            else:
                points = _points([p.split(",") for p in child.get("points", "").split(";") if p], file, what)
            ordered.append((int(child.get("z_order", 0)), position, Shape(child.get("label", ""), points)))
        shapes = [shape for _, _, shape in sorted(ordered, key=lambda item: item[:2])]
        labelled.append(LabelledImage(image, height, width, shapes, file))
    return labelled


def _read_coco(file, document, images_dir):
    categories = {c["id"]: c["name"] for c in document.get("categories", [])}
    by_image = {}
    for annotation in document["annotations"]:
        by_image.setdefault(annotation.get("image_id"), []).append(annotation)
    labelled, names = [], set()
    for entry in document["images"]:
        name = entry.get("file_name", "")
        if name in names:
            raise AnnotationError(f"{file}: {name} is labelled twice (two image entries); keep one of them")
        names.add(name)
        image = _find_image(name, file, images_dir)
        height, width = _checked_size(image, file, entry.get("height"), entry.get("width"))
        shapes = []
        for annotation in by_image.get(entry.get("id"), []):
            label = categories.get(annotation.get("category_id"))
            if label is None:
                raise AnnotationError(f"{file}: annotation {annotation.get('id')} names category "
                                      f"{annotation.get('category_id')}, which 'categories' lacks")
            segmentation = annotation.get("segmentation")
            if isinstance(segmentation, dict):
                shapes.append(Shape(label, mask=_decode_rle(segmentation, file, height, width)))
            else:
                for polygon in segmentation or []:
                    shapes.append(Shape(label, _points(polygon, file, f"annotation {annotation.get('id')}")))
        labelled.append(LabelledImage(image, height, width, shapes, file))
    return labelled


def _decode_rle(segmentation, file, height, width):
    try:
        from pycocotools import mask as coco_mask
    except ImportError:
        raise AnnotationError(f"{file}: holds RLE masks, which need pycocotools: pip install "
                              "'navseg-keras[adapt]'") from None
    if list(segmentation.get("size", [])) != [height, width]:
        raise AnnotationError(f"{file}: an RLE mask of size {segmentation.get('size')} on a {width}x{height} image")
    rle = segmentation
    if isinstance(rle.get("counts"), list):  # uncompressed RLE
        rle = coco_mask.frPyObjects(rle, height, width)
    return coco_mask.decode(rle).astype(bool)
