"""Every TensorFlow-free reader a user's file reaches, fuzzed: camera calibration files, LabelMe /
CVAT / COCO label files, ROS image messages, .tflite headers, a robustness.json. Valid files are
built and then broken (tests/fuzzing.py); each reader must return a result or raise the
project's one error base with one line. 40 cases a reader here, 400 in the slow set."""

import importlib.util
import json
import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml
from conftest import SHIPPED_INT8
from fuzzing import broken, broken_bytes, fuzz_tests, one_line_or_result
from hypothesis import strategies as st
from test_scan import calibration

from navseg_keras.lite.labelling.annotations import LabelNames, mask_from_shapes, read_labels
from navseg_keras.lite.runtime.modelfile import check_tflite_file
from navseg_keras.lite.scan import GroundScanner, load_camera

SMALL = {"image_width": 64, "image_height": 48, "camera_matrix": {"rows": 3, "cols": 3, "data": [
    50.0, 0, 31.5, 0, 50.0, 23.5, 0, 0, 1]}, "mount": {"height_m": 0.5, "pitch_deg": 10.0}}
CAMERAS = [calibration(), SMALL,
           {"height": 48, "width": 64, "k": [50.0, 0, 31.5, 0, 50.0, 23.5, 0, 0, 1], "d": [0.1, 0, 0, 0, 0],
            "distortion_model": "plumb_bob", "mount": {"height_m": 0.5, "pitch_deg": 10.0, "roll_deg": 2.0}},
           {"cam0": {"camera_model": "pinhole", "intrinsics": [50.0, 50.0, 31.5, 23.5], "distortion_model": "equidistant",
                     "distortion_coeffs": [0.01, 0.0, 0.0, 0.0], "resolution": [64, 48]},
            "mount": {"height_m": 0.5, "pitch_deg": 10.0}, "scan": {"beams": 30}, "grid": {"resolution_m": 0.2}},
           {"image_width": 64, "image_height": 48, "ground_points": [
               {"pixel": [10, 40], "ground": [1.0, 0.5]}, {"pixel": [54, 40], "ground": [1.0, -0.5]},
               {"pixel": [20, 30], "ground": [3.0, 0.5]}, {"pixel": [44, 30], "ground": [3.0, -0.5]}]}]


def check_camera(case):
    text = case if isinstance(case, bytes) else yaml.safe_dump(case).encode()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "camera.yaml"
        path.write_bytes(text)
        camera = one_line_or_result(load_camera, path)
    if camera is not None and camera.width * camera.height <= 2_000_000:
        height, width = camera.height, camera.width
        boundary = np.linspace(0, height, width).astype(np.int32)
        one_line_or_result(lambda: GroundScanner(camera).update((height, width), boundary))


CAMERA_CASES = st.sampled_from(CAMERAS).flatmap(broken) | st.sampled_from(CAMERAS).flatmap(
    lambda c: broken_bytes(yaml.safe_dump(c).encode()))
test_camera_files_fuzzed, test_camera_files_fuzzed_many = fuzz_tests(CAMERA_CASES, check_camera)


def labelme(name="f0.png"):
    return {"version": "5.4.1", "imagePath": name, "imageHeight": 24, "imageWidth": 32, "shapes": [
        {"label": "ground", "points": [[0, 12], [31, 12], [31, 23], [0, 23]], "shape_type": "polygon"},
        {"label": "not_ground", "points": [[0, 0], [31, 11]], "shape_type": "rectangle"}]}


# COCO's RLE masks need the [adapt] extra; the base install's CI venv reads polygons only
HAS_PYCOCOTOOLS = importlib.util.find_spec("pycocotools") is not None


def coco():
    rle = [{"id": 8, "image_id": 1, "category_id": 2, "segmentation": {"size": [24, 32], "counts": [0, 24 * 32]}}]
    return {"images": [{"id": 1, "file_name": "f0.png", "width": 32, "height": 24}],
            "annotations": [{"id": 7, "image_id": 1, "category_id": 1,
                             "segmentation": [[0, 12, 31, 12, 31, 23, 0, 23]]}, *(rle if HAS_PYCOCOTOOLS else [])],
            "categories": [{"id": 1, "name": "ground"}, {"id": 2, "name": "not_ground"}]}


CVAT = b"""<?xml version="1.0" encoding="utf-8"?>
<annotations><version>1.1</version>
<image id="0" name="f0.png" width="32" height="24">
<polygon label="ground" points="0,12;31,12;31,23;0,23" z_order="0"/>
<box label="not_ground" xtl="0" ytl="0" xbr="31" ybr="11" z_order="1"/>
</image></annotations>"""


def check_labels(case):
    suffix, data = case
    with tempfile.TemporaryDirectory() as folder:
        cv2.imwrite(str(Path(folder) / "f0.png"), np.zeros((24, 32, 3), np.uint8))
        path = Path(folder) / f"labels{suffix}"
        path.write_bytes(data)
        labelled = one_line_or_result(read_labels, path)
        names = LabelNames(("ground",), ("not_ground",), ())
        for item in labelled or []:
            mask = one_line_or_result(mask_from_shapes, item, names)
            assert mask is None or mask.shape == (item.height, item.width)


LABEL_CASES = (st.sampled_from([labelme(), coco()]).flatmap(broken).map(lambda d: (".json", json.dumps(d).encode()))
               | st.sampled_from([json.dumps(labelme()).encode(), json.dumps(coco()).encode()]).flatmap(
                   broken_bytes).map(lambda b: (".json", b))
               | broken_bytes(CVAT).map(lambda b: (".xml", b)))
test_label_files_fuzzed, test_label_files_fuzzed_many = fuzz_tests(LABEL_CASES, check_labels)


ENCODINGS = ["bgr8", "rgb8", "mono8", "mono16", "bgra8", "rgba8", "yuv422", "yuv422_yuy2", "nv12", "nv21",
             "bayer_rggb8", "16UC1", "32FC1", "jpeg", ""]


@st.composite
def image_messages(draw):
    width, height = draw(st.integers(0, 24)), draw(st.integers(0, 16))
    if draw(st.booleans()):
        data = draw(st.binary(max_size=64)) if draw(st.booleans()) else \
            cv2.imencode(".jpg", np.full((8, 8, 3), 90, np.uint8))[1].tobytes()[:draw(st.integers(0, 400))]
        return ("compressed", draw(st.sampled_from(["jpeg", "png", "rgb8; jpeg compressed bgr8", "", "tiff"])), data)
    encoding = draw(st.sampled_from(ENCODINGS) | st.text(max_size=10))
    step = draw(st.integers(0, 80))
    size = draw(st.sampled_from([0, height * step, height * step - 1, height * width * 3, height * width])
                | st.integers(0, 300))
    return ("raw", encoding, width, height, step, draw(st.booleans()), draw(st.binary(min_size=size, max_size=size)))


def check_image_message(case):
    from navseg_keras.lite.ros.rosbag import decode_image, output_typestore

    store = output_typestore()
    header = store.types["std_msgs/msg/Header"](stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                                frame_id="camera")
    if case[0] == "compressed":
        message = store.types["sensor_msgs/msg/CompressedImage"](header=header, format=case[1],
                                                                 data=np.frombuffer(case[2], np.uint8))
    else:
        _, encoding, width, height, step, big_endian, data = case
        message = store.types["sensor_msgs/msg/Image"](header=header, height=height, width=width, encoding=encoding,
                                                       is_bigendian=int(big_endian), step=step,
                                                       data=np.frombuffer(data, np.uint8))
    image = one_line_or_result(decode_image, message, "/camera/image_raw")
    assert image is None or (image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8)


test_ros_image_messages_fuzzed, test_ros_image_messages_fuzzed_many = fuzz_tests(image_messages(), check_image_message)


TFLITE = SHIPPED_INT8.read_bytes()


@st.composite
def tflite_files(draw):
    """The shipped model with its header or tables damaged, or cut short."""
    data = bytearray(TFLITE)
    for _ in range(draw(st.integers(1, 4))):
        where = draw(st.integers(0, 255) | st.integers(0, len(data) - 1))
        if draw(st.booleans()):
            data[where] ^= draw(st.integers(1, 255))
        else:
            del data[where:]
            break
    return bytes(data)


def check_tflite(data):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.tflite"
        path.write_bytes(data)
        one_line_or_result(check_tflite_file, path)


test_tflite_headers_fuzzed, test_tflite_headers_fuzzed_many = fuzz_tests(tflite_files(), check_tflite)


def robustness_json():
    cell = {"ground_iou": 0.81, "accuracy": 0.9, "precision": 0.85, "recall": 0.9, "mean_iou": 0.8, "f1": 0.89}
    clean = {**cell, "ground_iou": 0.9}
    return {"command": "python -m navseg_keras.robustness --model a.tflite", "header": "Printed by a test.",
            "data": "synthetic", "split": "val", "images": 2, "severities": [1, 2], "baseline": "a",
            "models": {"a": "a.tflite", "b": "b.tflite"},
            "results": {name: {"clean": clean, "corruptions": {"fog": {"1": cell, "2": cell},
                                                               "gaussian_noise": {"1": cell, "2": cell}}}
                        for name in ("a", "b")}}


def check_robustness_json(document):
    from navseg_keras.robustness import _rewrite

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "robustness.json"
        path.write_bytes(document if isinstance(document, bytes) else json.dumps(document).encode())
        one_line_or_result(_rewrite, path, Path(folder) / "out")


ROBUSTNESS_CASES = broken(robustness_json()) | broken_bytes(json.dumps(robustness_json()).encode())
test_robustness_json_fuzzed, test_robustness_json_fuzzed_many = fuzz_tests(ROBUSTNESS_CASES, check_robustness_json)


def test_the_valid_files_read_whole():
    """The unbroken files each strategy starts from are read without an error: the fuzz breaks good files."""
    for camera in CAMERAS:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "c.yaml"
            path.write_text(yaml.safe_dump(camera))
            load_camera(path)
    for suffix, data in ((".json", json.dumps(labelme()).encode()), (".json", json.dumps(coco()).encode()),
                         (".xml", CVAT)):
        with tempfile.TemporaryDirectory() as folder:
            cv2.imwrite(str(Path(folder) / "f0.png"), np.zeros((24, 32, 3), np.uint8))
            (Path(folder) / f"l{suffix}").write_bytes(data)
            items = read_labels(Path(folder) / f"l{suffix}")
            assert len(items) == 1 and mask_from_shapes(items[0], LabelNames(("ground",))).shape == (24, 32)
    check_tflite_file(SHIPPED_INT8)
