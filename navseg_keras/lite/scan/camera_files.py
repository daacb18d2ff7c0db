"""The calibration files users have, read into a :class:`~navseg_keras.lite.scan.camera.Camera`.

:func:`load_camera` reads the intrinsics from the files users have:

- the YAML that ROS's ``camera_calibration`` writes (``image_width``, ``image_height``,
  ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``, each matrix as
  ``rows``/``cols``/``data``);
- a ROS ``sensor_msgs/CameraInfo`` as ``ros2 topic echo --once /camera_info`` prints it (``width``,
  ``height``, ``k``, ``d``, ``distortion_model``; upper-case ``K``/``D`` as ROS 1 prints them);
- a Kalibr camchain (``cam0: {intrinsics: [fu, fv, pu, pv], distortion_model, distortion_coeffs,
  resolution}``);
- an OpenCV ``FileStorage`` YAML (``camera_matrix`` and ``distortion_coefficients``
  as ``!!opencv-matrix``, ``image_width``, ``image_height``);

plus a ``mount:`` mapping in the same file: ``height_m`` above the ground, ``pitch_deg`` (positive
looking down), ``roll_deg`` (positive: the right side down, as ROS counts roll about the forward
axis) and optionally ``frame_id``, the name of the ground frame the scan is published in.

Without a calibration, ``ground_points:`` (four or more ``{pixel: [u, v], ground: [x, y]}``, metres
forward and to the left of the point below the camera) gives the ground homography instead; it
holds for one image size and no lens distortion. Optional ``scan:`` (``range_min_m``,
``range_max_m``, ``beams``, ``min_confidence``) and ``grid:`` (``resolution_m``, ``forward_m``,
``width_m``) mappings set the LaserScan and OccupancyGrid.
"""

import math
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.textfiles import InputError, parse_yaml, read_text
from navseg_keras.lite.scan.camera import (
    Camera,
    CameraError,
    GridSettings,
    ScanSettings,
)

# distortion model -> the coefficient counts OpenCV takes for it
DISTORTION_MODELS = {"plumb_bob": (4, 5, 8, 12, 14), "rational_polynomial": (8, 12, 14), "equidistant": (4,),
                     "none": (0,)}
ALIASES = {"radtan": "plumb_bob", "radial-tangential": "plumb_bob", "pinhole": "plumb_bob", "fisheye": "equidistant",
           "kannala_brandt": "equidistant", "": "none"}

def load_camera(path):
    """The :class:`Camera` in ``path`` (see the module's docstring for the formats), checked: one
    :class:`CameraError` line naming the file and field for anything missing or impossible."""
    path = Path(path)
    try:
        text = read_text(path, "--camera")
        data = _read_opencv_storage(path, text) if text.lstrip().startswith("%YAML:") or "!!opencv-matrix" in text \
            else parse_yaml(text, "--camera", path)
    except InputError as error:
        raise CameraError(str(error)) from None
    if not isinstance(data, dict):
        raise CameraError(f"--camera {path}: expected a mapping (a camera_calibration, CameraInfo, Kalibr or "
                          f"OpenCV calibration file with a mount: section), got {type(data).__name__}")
    return camera_from_mapping(data, str(path))


def _read_opencv_storage(path, text):
    """An OpenCV FileStorage YAML as a plain mapping (its matrices as rows/cols/data)."""
    import cv2

    storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)

    def value(node):
        if node.isMap():
            if node.getNode("dt").isString() and not node.getNode("data").empty():
                matrix = node.mat()
                return {"rows": int(matrix.shape[0]), "cols": int(matrix.shape[1] if matrix.ndim > 1 else 1),
                        "data": matrix.reshape(-1).tolist()}
            return {key: value(node.getNode(key)) for key in node.keys()}
        if node.isSeq():
            return [value(node.at(i)) for i in range(node.size())]
        if node.isString():
            return node.string()
        if node.isInt():
            return int(node.real())
        if node.isReal():
            return node.real()
        return None

    try:
        root = storage.root()
        return {key: value(root.getNode(key)) for key in root.keys()}
    finally:
        storage.release()


def _number(value, where, source, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CameraError(f"--camera {source}: {where} must be a number, got {value!r}")
    if positive and value <= 0:
        raise CameraError(f"--camera {source}: {where} must be above 0, got {value}")
    return float(value)


def _matrix(value, where, source, shape=None):
    """A ``rows``/``cols``/``data`` mapping or a flat list as a float array."""
    if isinstance(value, dict):
        if "data" not in value:
            raise CameraError(f"--camera {source}: {where} has no data: (expected rows, cols and data)")
        data = value["data"]
    else:
        data = value
    if not isinstance(data, (list, tuple)):
        raise CameraError(f"--camera {source}: {where} must be a list of numbers, got {data!r}")
    numbers = [_number(item, f"{where}[{i}]", source) for i, item in enumerate(data)]
    array = np.array(numbers, np.float64)
    if shape is not None:
        if array.size != int(np.prod(shape)):
            raise CameraError(f"--camera {source}: {where} holds {array.size} numbers, expected "
                              f"{'x'.join(map(str, shape))} = {int(np.prod(shape))}")
        array = array.reshape(shape)
    return array


def _field(data, names, source, what):
    for name in names:
        if name in data and data[name] is not None:
            return data[name]
    raise CameraError(f"--camera {source}: no {what} ({' or '.join(names)}) in it")


def _intrinsics(data, source):
    """``(width, height, matrix, distortion, model)`` from whichever calibration format ``data`` is."""
    kalibr = next((value for key, value in data.items() if str(key).startswith("cam") and isinstance(value, dict)
                   and "intrinsics" in value), None)
    if kalibr is not None:
        fu, fv, pu, pv = _matrix(kalibr["intrinsics"], "intrinsics", source, (4,))
        matrix = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
        resolution = _matrix(_field(kalibr, ["resolution"], source, "image size"), "resolution", source, (2,))
        width, height = resolution
        model = kalibr.get("distortion_model", "none")
        distortion = _matrix(kalibr.get("distortion_coeffs", []), "distortion_coeffs", source)
    else:
        width = _field(data, ["image_width", "width"], source, "image width")
        height = _field(data, ["image_height", "height"], source, "image height")
        matrix = _matrix(_field(data, ["camera_matrix", "k", "K"], source, "camera matrix"), "camera_matrix", source,
                         (3, 3))
        model = data.get("distortion_model", "plumb_bob" if any(k in data for k in ("distortion_coefficients", "d", "D"))
                         else "none")
        distortion = _matrix(next((data[k] for k in ("distortion_coefficients", "d", "D") if data.get(k) is not None),
                                  []), "distortion_coefficients", source)
    width, height = (int(_number(v, name, source, positive=True)) for v, name in ((width, "image width"),
                                                                                  (height, "image height")))
    model = ALIASES.get(str(model).lower(), str(model).lower())
    if model not in DISTORTION_MODELS:
        raise CameraError(f"--camera {source}: distortion_model {model!r} is not supported; expected one of "
                          f"{', '.join(DISTORTION_MODELS)} (Kalibr's radtan and equidistant are read too)")
    if not np.any(distortion):
        distortion = np.zeros(0) if model != "equidistant" else np.zeros(4)
    elif distortion.size not in DISTORTION_MODELS[model]:
        raise CameraError(f"--camera {source}: {distortion.size} distortion coefficients for {model}; "
                          f"expected {' or '.join(map(str, DISTORTION_MODELS[model]))}")
    fx, fy, cx, cy = matrix[0, 0], matrix[1, 1], matrix[0, 2], matrix[1, 2]
    if fx <= 0 or fy <= 0 or not (0 <= cx <= width and 0 <= cy <= height) or matrix[2, 2] != 1:
        raise CameraError(f"--camera {source}: camera_matrix [[{fx:g}, ., {cx:g}], [., {fy:g}, {cy:g}], ...] is not a "
                          f"camera matrix for {width}x{height} frames (focal lengths above 0, the principal point "
                          "inside the image, last row 0 0 1)")
    return width, height, matrix, distortion, model


def _settings(kind, data, source, section):
    values = data.get(section) or {}
    if not isinstance(values, dict):
        raise CameraError(f"--camera {source}: {section}: must be a mapping of settings")
    names = {f.name for f in kind.__dataclass_fields__.values()}
    unknown = sorted(set(values) - names)
    if unknown:
        raise CameraError(f"--camera {source}: {section}.{unknown[0]} is not a setting; expected {', '.join(sorted(names))}")
    settings = kind(**{name: (int(_number(value, f"{section}.{name}", source)) if name == "beams"
                              else _number(value, f"{section}.{name}", source)) for name, value in values.items()})
    return settings


def camera_from_mapping(data, source="camera"):
    """A :class:`Camera` from a loaded calibration mapping (see :func:`load_camera`)."""
    scan = _settings(ScanSettings, data, source, "scan")
    grid = _settings(GridSettings, data, source, "grid")
    if not 0 < scan.range_min_m < scan.range_max_m:
        raise CameraError(f"--camera {source}: scan.range_min_m {scan.range_min_m} and range_max_m {scan.range_max_m}: "
                          "expected 0 < range_min_m < range_max_m")
    if scan.beams < 0 or not 0 <= scan.min_confidence <= 1:
        raise CameraError(f"--camera {source}: scan.beams must be 0 (one per column) or more and min_confidence in [0, 1]")
    if min(grid.resolution_m, grid.forward_m, grid.width_m) <= 0:
        raise CameraError(f"--camera {source}: grid.resolution_m, forward_m and width_m must be above 0")
    if (grid.forward_m / grid.resolution_m) * (grid.width_m / grid.resolution_m) > 4_000_000:
        raise CameraError(f"--camera {source}: grid of {grid.forward_m} x {grid.width_m} m at {grid.resolution_m} m "
                          "is over 4 million cells; coarsen resolution_m or shrink it")
    mount = data.get("mount") or {}
    if not isinstance(mount, dict):
        raise CameraError(f"--camera {source}: mount: must be a mapping (height_m, pitch_deg, roll_deg)")
    frame_id = str(mount.get("frame_id", "camera_ground"))
    if data.get("ground_points") is not None:
        return _homography_camera(data, source, frame_id, scan, grid)
    width, height, matrix, distortion, model = _intrinsics(data, source)
    if not mount:
        raise CameraError(f"--camera {source}: no mount: section; add mount: {{height_m: ..., pitch_deg: ..., roll_deg: 0}} "
                          "(the lens's height above the ground, and its pitch, positive looking down)")
    for name in ("height_m", "pitch_deg"):
        if name not in mount:
            raise CameraError(f"--camera {source}: mount.{name} is missing (height_m above the ground, pitch_deg "
                              "positive looking down)")
    unknown = sorted(set(mount) - {"height_m", "pitch_deg", "roll_deg", "frame_id"})
    if unknown:
        raise CameraError(f"--camera {source}: mount.{unknown[0]} is not a setting; expected height_m, pitch_deg, "
                          "roll_deg, frame_id")
    height_m = _number(mount["height_m"], "mount.height_m", source, positive=True)
    pitch = _number(mount["pitch_deg"], "mount.pitch_deg", source)
    roll = _number(mount.get("roll_deg", 0.0), "mount.roll_deg", source)
    if not (-90 < pitch < 90 and -90 < roll < 90):
        raise CameraError(f"--camera {source}: mount pitch_deg {pitch:g} and roll_deg {roll:g} must lie within "
                          "(-90, 90) degrees")
    camera = Camera(width, height, matrix, distortion, model, height_m, pitch, roll, frame_id=frame_id, scan=scan,
                    grid=grid, source=source)
    bottom = np.stack([np.linspace(0, width - 1, 9), np.full(9, height - 1.0)], axis=1)
    if np.isnan(camera.image_to_ground(bottom)).all():
        raise CameraError(f"--camera {source}: mount pitch_deg {pitch:g} looks above the horizon: no pixel of the "
                          f"{width}x{height} image sees the ground (pitch_deg is positive looking down)")
    return camera


def _homography_camera(data, source, frame_id, scan, grid):
    import cv2

    points = data["ground_points"]
    if not isinstance(points, list) or len(points) < 4:
        raise CameraError(f"--camera {source}: ground_points needs four or more {{pixel: [u, v], ground: [x, y]}}")
    pixels, ground = [], []
    for i, point in enumerate(points):
        if not isinstance(point, dict) or "pixel" not in point or "ground" not in point:
            raise CameraError(f"--camera {source}: ground_points[{i}] needs pixel: [u, v] and ground: [x, y]")
        pixels.append(_matrix(point["pixel"], f"ground_points[{i}].pixel", source, (2,)))
        ground.append(_matrix(point["ground"], f"ground_points[{i}].ground", source, (2,)))
    pixels, ground = np.array(pixels), np.array(ground)
    if (ground[:, 0] <= 0).any():
        raise CameraError(f"--camera {source}: ground_points must lie ahead of the camera (ground x above 0 m)")
    homography, _ = cv2.findHomography(pixels, ground)
    if homography is None or abs(np.linalg.det(homography)) < 1e-12:
        raise CameraError(f"--camera {source}: ground_points give no homography (three of them on one line?)")
    width = int(_number(_field(data, ["image_width", "width"], source, "image width"), "image_width", source, True))
    height = int(_number(_field(data, ["image_height", "height"], source, "image height"), "image_height", source, True))
    return Camera(width, height, homography=homography, frame_id=frame_id, scan=scan, grid=grid, source=source)
