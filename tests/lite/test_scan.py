"""The camera as a virtual laser scanner: the free-space boundary of rendered scenes (a flat
checkered ground, boxes at known positions, a lens with distortion) projected onto the ground and
checked against the scene's geometry; camera files of every format; the LaserScan and OccupancyGrid
as ROS 2 and Foxglove messages; `navseg stream --camera --scan` end to end. No TensorFlow."""

import json
import math

import cv2
import numpy as np
import pytest
import yaml
from conftest import SHIPPED_INT8

from navseg_keras.lite.masks.freespace import freespace_boundary
from navseg_keras.lite.runtime.predictor import Predictor
from navseg_keras.lite.scan import CameraError, GroundScanner, load_camera
from navseg_keras.lite.scan.camera_files import camera_from_mapping
from navseg_keras.lite.scan.grid import FREE, OCCUPIED, UNKNOWN, draw_inset
from navseg_keras.lite.scan.projection import NO_RETURN, OK, TOO_CLOSE, UNSURE, GroundProjector
from navseg_keras.lite.scan.scene import Box, beam_truth, cast, render, steady_beams, true_contacts
from navseg_keras.lite.video.runner import run_stream

WIDTH, HEIGHT = 960, 540
K = [600.0, 0.0, 478.3, 0.0, 602.0, 265.1, 0.0, 0.0, 1.0]
D = [-0.28, 0.09, 0.0006, -0.0004, 0.0]
MOUNT = {"height_m": 0.8, "pitch_deg": 8.0, "roll_deg": 1.5}
BOXES = [Box(2.0, 2.6, -1.8, -0.6, 0.5), Box(4.0, 4.5, 0.3, 1.6, 1.0), Box(7.5, 8.0, -3.0, 0.0, 1.0),
         Box(6.0, 6.4, 2.0, 3.5, 0.8)]


def calibration(mount=MOUNT, width=WIDTH, height=HEIGHT, matrix=K, distortion=D, **extra):
    """A camera_calibration YAML mapping, as ROS writes it, with a mount."""
    return {"image_width": width, "image_height": height, "camera_name": "front",
            "camera_matrix": {"rows": 3, "cols": 3, "data": list(matrix)}, "distortion_model": "plumb_bob",
            "distortion_coefficients": {"rows": 1, "cols": len(distortion), "data": list(distortion)},
            "rectification_matrix": {"rows": 3, "cols": 3, "data": [1, 0, 0, 0, 1, 0, 0, 0, 1]},
            "mount": dict(mount), **extra}


@pytest.fixture(scope="module")
def scene():
    camera = camera_from_mapping(calibration())
    frame, mask = render(camera, BOXES)
    return camera, frame, mask, freespace_boundary(mask)


def errors_against_truth(projected_camera, truth_camera, mask):
    """Per column that sees a box within 8 m: (range error m, range m, bearing error deg)."""
    boundary = freespace_boundary(mask)
    scan = GroundProjector(projected_camera).project(boundary)
    truth = true_contacts(truth_camera, BOXES, boundary)
    true_range = np.hypot(truth[:, 0], truth[:, 1])
    seen = np.isfinite(true_range) & (true_range <= 8.0)
    estimated = np.hypot(scan.column_x, scan.column_y)
    bearing_error = np.degrees(np.abs(np.arctan2(scan.column_y, scan.column_x) - np.arctan2(truth[:, 1], truth[:, 0])))
    return scan, seen, np.abs(estimated - true_range)[seen], true_range[seen], bearing_error[seen]


def test_every_column_that_sees_a_box_lands_on_it(scene):
    camera, _, mask, boundary = scene
    scan, seen, range_error, true_range, bearing_error = errors_against_truth(camera, camera, mask)
    assert seen.sum() > 500  # four boxes across most of the view
    # the few columns that cross a box's leaning vertical edge see no foot (the beams keep the foot)
    what, _, _ = cast(camera, BOXES, np.arange(WIDTH, dtype=float), np.maximum(boundary - 1, 0).astype(float))
    box_above = (what == 2) & (boundary < HEIGHT)
    assert box_above.sum() - np.count_nonzero(np.isfinite(true_contacts(camera, BOXES, boundary)[:, 0])) \
        <= 0.05 * box_above.sum()  # 22 of 732 here: about three columns at each of the eight edges seen
    assert np.all(scan.column_status[seen] == OK)
    assert np.all(range_error <= np.maximum(0.02 * true_range, 0.03)), np.max(range_error / true_range)
    assert np.max(bearing_error) <= 0.5


def test_the_scan_beams_hold_the_nearest_box_along_their_bearing(scene):
    camera, _, _, boundary = scene
    scan = GroundProjector(camera).project(boundary)
    angles = scan.angle_min + np.arange(len(scan.ranges)) * scan.angle_increment
    assert len(scan.ranges) == WIDTH and scan.angle_max > 0 > scan.angle_min  # left edge: largest angle
    truth = beam_truth(BOXES, angles)
    # beams within four of a box's edge (0.4 degrees) may hold the nearer box, a rolled camera's columns
    # leaning: left out
    steady = steady_beams(truth)
    checked = steady & (truth <= 8.0)
    assert checked.sum() > 400
    assert np.all(np.abs(scan.ranges[checked] - truth[checked]) <= np.maximum(0.02 * truth[checked], 0.03))
    # the gaps between boxes see the ground up to the horizon: no return
    assert np.all(np.isposinf(scan.ranges[steady & np.isinf(truth)]))


def test_a_five_degree_pitch_error_moves_the_far_obstacles_most(scene):
    camera, _, mask, _ = scene
    wrong = camera_from_mapping(calibration({**MOUNT, "pitch_deg": MOUNT["pitch_deg"] + 5}))
    _, seen, range_error, true_range, _ = errors_against_truth(wrong, camera, mask)
    relative = range_error / true_range
    near, far = true_range < 3, true_range > 6
    # looking down more than believed: every obstacle is read nearer, and the far ones by much more
    assert np.median(relative[far]) > 0.3 and np.median(relative[far]) > 1.5 * np.median(relative[near])


def test_rep_117_too_close_no_return_and_unsure_columns():
    camera = camera_from_mapping(calibration(scan={"min_confidence": 0.6}))
    projector = GroundProjector(camera)
    boundary = np.full(WIDTH, 400)
    boundary[:100] = HEIGHT  # the bottom pixel is not ground: an obstacle nearer than the camera sees
    boundary[100:200] = 0  # ground to the image's top: nothing stops it
    confidence = np.ones(WIDTH)
    confidence[300:320] = 0.2
    scan = projector.project(boundary, confidence)
    assert set(scan.column_status[:100]) == {TOO_CLOSE} and set(scan.column_status[100:200]) == {NO_RETURN}
    assert set(scan.column_status[300:320]) == {UNSURE} and set(scan.column_status[400:]) == {OK}
    assert np.isneginf(scan.ranges).any() and np.isposinf(scan.ranges).any() and np.isnan(scan.ranges).any()
    assert np.isneginf(scan.ranges[-20:]).all()  # the image's right edge: the smallest angles
    line = scan.json_line(12.5)
    assert line["ranges"][-1] is None and line["too_close"] > 0 and line["unsure"] > 0
    json.dumps(line, allow_nan=False)  # strict JSON: no NaN or Infinity in the file


def test_the_ground_beyond_range_max_is_no_return():
    camera = camera_from_mapping(calibration(scan={"range_max_m": 3.0}))
    scan = GroundProjector(camera).project(np.full(WIDTH, 280))  # just below the horizon: far away
    assert set(scan.column_status) == {NO_RETURN} and np.isposinf(scan.ranges).all()


def test_the_grid_is_free_where_the_ground_projects_and_occupied_at_the_boxes(scene):
    camera, _, _, boundary = scene
    view = GroundScanner(camera).update((HEIGHT, WIDTH), boundary)
    grid, cells = view.occupancy, view.grid
    assert grid.shape == (cells.ny, cells.nx) and grid.dtype == np.int8
    x, y = np.meshgrid(cells.x, cells.y)
    inside_box = np.zeros(grid.shape, bool)
    for box in BOXES:
        inside_box |= (x >= box.x0) & (x <= box.x1) & (y >= box.y0) & (y <= box.y1)
    assert not (grid[inside_box] == FREE).any()  # never free inside an obstacle
    occupied = grid == OCCUPIED
    assert occupied.sum() > 50
    near_a_box = np.zeros(grid.shape, bool)
    for box in BOXES:
        near_a_box |= ((x >= box.x0 - 0.1) & (x <= box.x1 + 0.1) & (y >= box.y0 - 0.1) & (y <= box.y1 + 0.1))
    assert near_a_box[occupied].all()
    assert (grid[(x > 1.4) & (x < 1.8) & (np.abs(y) < 0.3)] == FREE).all()  # the open ground ahead
    assert (grid[(x > 8.2) & (y > -2.8) & (y < -0.2)] == UNKNOWN).all()  # behind the far box
    inset = draw_inset(grid, 120)
    assert inset.shape[0] == 120 and inset.dtype == np.uint8


def camera_files(tmp_path):
    """The same camera in each file format users have: {format: path}."""
    paths = {"camera_calibration": tmp_path / "ros.yaml", "camera_info": tmp_path / "info.yaml",
             "kalibr": tmp_path / "camchain.yaml", "opencv": tmp_path / "opencv.yaml"}
    paths["camera_calibration"].write_text(yaml.safe_dump(calibration()))
    paths["camera_info"].write_text(yaml.safe_dump({"header": {"frame_id": "front"}, "height": HEIGHT, "width": WIDTH,
                                                    "distortion_model": "plumb_bob", "d": D, "k": K,
                                                    "r": [1, 0, 0, 0, 1, 0, 0, 0, 1], "mount": MOUNT}))
    paths["kalibr"].write_text(yaml.safe_dump({"cam0": {"camera_model": "pinhole", "intrinsics": [K[0], K[4], K[2], K[5]],
                                                        "distortion_model": "radtan", "distortion_coeffs": D[:4],
                                                        "resolution": [WIDTH, HEIGHT]}, "mount": MOUNT}))
    storage = cv2.FileStorage(str(paths["opencv"]), cv2.FILE_STORAGE_WRITE)
    storage.write("image_width", WIDTH)
    storage.write("image_height", HEIGHT)
    storage.write("camera_matrix", np.array(K).reshape(3, 3))
    storage.write("distortion_coefficients", np.array(D[:4]).reshape(1, 4))
    storage.startWriteStruct("mount", cv2.FileNode_MAP)
    for key, value in MOUNT.items():
        storage.write(key, value)
    storage.endWriteStruct()
    storage.release()
    return paths


def test_every_calibration_format_gives_the_same_ground(tmp_path):
    pixels = np.array([[100.0, 500.0], [480.0, 300.0], [900.0, 420.0]])
    expected = camera_from_mapping(calibration(distortion=D[:4])).image_to_ground(pixels)
    for kind, path in camera_files(tmp_path).items():
        camera = load_camera(path)
        assert (camera.width, camera.height) == (WIDTH, HEIGHT), kind
        np.testing.assert_allclose(camera.image_to_ground(pixels), expected, rtol=1e-9, err_msg=kind)


def test_ground_to_image_inverts_image_to_ground(scene):
    camera = scene[0]
    pixels = np.array([[10.0, 530.0], [480.0, 290.0], [950.0, 400.0], [300.0, 350.0]])
    np.testing.assert_allclose(camera.ground_to_image(camera.image_to_ground(pixels)), pixels, atol=1e-3)


def test_a_ground_homography_from_four_points_matches_the_calibration():
    lens_free = camera_from_mapping(calibration(distortion=[0.0] * 5))
    pixels = np.array([[200.0, 500.0], [760.0, 500.0], [380.0, 330.0], [600.0, 330.0]])
    ground = lens_free.image_to_ground(pixels)
    points = [{"pixel": p.tolist(), "ground": g.tolist()} for p, g in zip(pixels, ground, strict=True)]
    measured = camera_from_mapping({"image_width": WIDTH, "image_height": HEIGHT, "ground_points": points})
    probe = np.array([[480.0, 450.0], [100.0, 520.0], [850.0, 310.0]])
    np.testing.assert_allclose(measured.image_to_ground(probe), lens_free.image_to_ground(probe), rtol=1e-5)
    assert np.isnan(measured.image_to_ground(np.array([[480.0, 100.0]]))).all()  # the sky: no ground
    scan = GroundProjector(measured).project(np.full(WIDTH, 450))
    assert np.isfinite(scan.ranges).mean() > 0.9


def test_frames_of_another_resolution_take_the_scaled_intrinsics(scene):
    camera, _, mask, _ = scene
    half = camera.for_size(HEIGHT // 2, WIDTH // 2)
    pixels = np.array([[100.0, 500.0], [700.0, 400.0]])
    np.testing.assert_allclose(half.image_to_ground((pixels + 0.5) / 2 - 0.5), camera.image_to_ground(pixels),
                               rtol=2e-3)
    with pytest.raises(CameraError, match=r"--camera .*: the frames are 640x540 but it was calibrated at 960x540"):
        camera.for_size(540, 640)


@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("mount"), "no mount: section"),
    (lambda c: c["mount"].pop("height_m"), "mount.height_m is missing"),
    (lambda c: c["mount"].update(pitch_deg=-40), "looks above the horizon: no pixel .* sees the ground"),
    (lambda c: c["mount"].update(height_m=-1), "mount.height_m must be above 0"),
    (lambda c: c["mount"].update(heigth_m=1), "mount.heigth_m is not a setting"),
    (lambda c: c.pop("camera_matrix"), r"no camera matrix \(camera_matrix or k or K\)"),
    (lambda c: c["camera_matrix"]["data"].pop(), "camera_matrix holds 8 numbers, expected 3x3"),
    (lambda c: c["distortion_coefficients"]["data"].append(0.1), "6 distortion coefficients for plumb_bob"),
    (lambda c: c.update(distortion_model="mei"), "distortion_model 'mei' is not supported"),
    (lambda c: c.update(image_width=100), "is not a camera matrix for 100x540 frames"),
    (lambda c: c.update(scan={"range_min_m": 5, "range_max_m": 2}), "expected 0 < range_min_m < range_max_m"),
    (lambda c: c.update(grid={"resolution_m": 0.0001}), "over 4 million cells"),
])
def test_a_bad_camera_file_is_one_line_naming_the_field(tmp_path, change, message):
    data = calibration()
    change(data)
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraError, match=message) as raised:
        load_camera(path)
    assert str(path) in str(raised.value) and "\n" not in str(raised.value)


def test_unreadable_camera_files(tmp_path):
    with pytest.raises(CameraError, match="cannot read it"):
        load_camera(tmp_path / "absent.yaml")
    (tmp_path / "latin1.yaml").write_bytes("camera_name: caméra\n".encode("latin-1"))
    with pytest.raises(CameraError, match=r"not UTF-8 text \(byte 16 is 0xe9\)"):
        load_camera(tmp_path / "latin1.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(CameraError, match="expected a mapping"):
        load_camera(tmp_path / "list.yaml")
    (tmp_path / "broken.yaml").write_text("image_width: [960\n")
    with pytest.raises(CameraError, match=r"not valid YAML \(line 2, column 1: "):
        load_camera(tmp_path / "broken.yaml")


class SceneColours(Predictor):
    """A 'model' that knows the renderer's ground colours: the exact ground mask of a rendered frame."""

    kind = "scene colours"

    def __init__(self, size):
        self.input_size = size

    def to_model_input(self, batch):
        return batch

    def run(self, model_input):
        rgb = model_input[0].astype(np.int16)
        ground = np.all(rgb == (120, 120, 120), axis=-1) | np.all(rgb == (90, 80, 70), axis=-1)
        return np.stack([~ground, ground], axis=-1)[None].astype(np.float32) * 20

    def dequantize(self, raw):
        return raw


def test_stream_writes_a_scan_line_per_frame_and_the_birdseye_inset(scene, tmp_path):
    camera, frame, mask, boundary = scene
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump(calibration()))
    heard = []
    summary = run_stream(SceneColours((HEIGHT, WIDTH)), [frame] * 3, output=tmp_path / "out.mkv",
                         scanner=GroundScanner(load_camera(path)), scan=tmp_path / "scan.jsonl",
                         on_frame=lambda index, frame_bgr, prediction, boundary, ground=None: heard.append(ground))
    assert summary["frames_processed"] == 3
    lines = [json.loads(line) for line in (tmp_path / "scan.jsonl").read_text().splitlines()]
    assert len(lines) == 3 and {"stamp", "angle_min", "angle_increment", "ranges"} <= set(lines[0])
    expected = GroundProjector(camera).project(boundary)
    assert lines[0]["ranges"] == [round(float(r), 4) if np.isfinite(r) else None for r in expected.ranges]
    assert lines[0]["angle_min"] == pytest.approx(expected.angle_min, abs=1e-6)
    assert len(heard) == 3 and heard[0].occupancy is not None
    video = cv2.VideoCapture(str(tmp_path / "out.mkv"))
    ok, drawn = video.read()
    assert ok
    corner = drawn[5:int(HEIGHT * 0.3), WIDTH - 60:WIDTH - 5]
    assert np.abs(corner.astype(int) - frame[5:int(HEIGHT * 0.3), WIDTH - 60:WIDTH - 5]).mean() > 30  # the inset


def test_stream_command_scan_needs_a_camera_and_names_a_bad_one(tmp_path, capsys):
    from navseg_keras.stream import main

    frames = tmp_path / "frames"
    frames.mkdir()
    assert main(["--model", str(SHIPPED_INT8), "--source", str(frames), "--scan", str(tmp_path / "s.jsonl")]) == 2
    assert "--scan needs --camera" in capsys.readouterr().err
    bad = tmp_path / "cam.yaml"
    bad.write_text(yaml.safe_dump({**calibration(), "mount": {"height_m": 1.0}}))
    assert main(["--model", str(SHIPPED_INT8), "--source", str(frames), "--camera", str(bad)]) == 2
    assert f"--camera {bad}: mount.pitch_deg is missing" in capsys.readouterr().err


def test_stream_command_on_frames_of_another_size_than_the_calibration(tmp_path, capsys):
    from navseg_keras.stream import main

    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0.png"), np.zeros((100, 300, 3), np.uint8))
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump(calibration()))
    code = main(["--model", str(SHIPPED_INT8), "--source", str(frames), "--camera", str(path), "--scan",
                 str(tmp_path / "s.jsonl"), "--threads", "1", "--backend", "litert"])
    assert code == 2
    assert "the frames are 300x100 but it was calibrated at 960x540" in capsys.readouterr().err


def test_the_projection_is_pure_geometry(scene):
    """The scan's angles come from the camera alone: the field of view of a lens-free camera is
    2 atan(cx / fx) at the horizon, and the ground limits what the image's corners see."""
    lens_free = camera_from_mapping(calibration(distortion=[0.0] * 5, mount={"height_m": 1.0, "pitch_deg": 0.0}))
    scan = GroundProjector(lens_free).project(np.full(WIDTH, 400))
    half_fov = math.degrees(math.atan(K[2] / K[0]))
    assert math.degrees(scan.angle_max) == pytest.approx(half_fov, abs=0.2)
    assert math.degrees(-scan.angle_min) == pytest.approx(math.degrees(math.atan((WIDTH - 1 - K[2]) / K[0])), abs=0.2)


def test_columns_with_a_blurred_boundary_are_unsure_with_min_confidence(scene):
    from navseg_keras.lite.masks.confidence import column_confidence

    camera, _, mask, boundary = scene
    sharp = mask.astype(np.float32)
    blurred = sharp.copy()
    blurred[:, :200] = cv2.GaussianBlur(sharp, (0, 0), 12)[:, :200] * 0.2 + 0.4  # hovering near one half
    confidence = column_confidence(blurred, boundary)
    assert confidence[300:].min() > 0.7 and confidence[:190].max() < 0.3
    unsure = camera_from_mapping(calibration(scan={"min_confidence": 0.5}))
    view = GroundScanner(unsure).update(mask.shape, boundary, blurred)
    assert (view.scan.column_status[:190] == UNSURE).all() and not (view.scan.column_status[300:] == UNSURE).any()
    assert (GroundScanner(camera).update(mask.shape, boundary, blurred).scan.column_status != UNSURE).all()
