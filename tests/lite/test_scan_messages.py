"""The scan and the grid as messages: LaserScan and OccupancyGrid through rosbags' CDR for the ROS 2
Humble and Jazzy type stores, Foxglove's LaserScan and Grid decoded with their own schemas, and
navseg-bag --camera writing both topics beside the mask. No TensorFlow, no ROS install."""

import math
from contextlib import closing

import cv2
import numpy as np
import pytest
import yaml
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from rosbags.typesys import Stores, get_typestore
from test_scan import BOXES, SceneColours, calibration

from navseg_keras.lite.masks.freespace import freespace_boundary
from navseg_keras.lite.ros.bagrun import run_bag
from navseg_keras.lite.ros.rosbag import open_bag, write_image_bag
from navseg_keras.lite.scan import GroundScanner, load_camera
from navseg_keras.lite.scan.camera_files import camera_from_mapping
from navseg_keras.lite.scan.grid import OCCUPIED
from navseg_keras.lite.scan.messages import (
    GRID_TOPIC,
    GRID_TYPE,
    SCAN_TOPIC,
    SCAN_TYPE,
    foxglove_grid,
    foxglove_scan,
    ground_messages,
)
from navseg_keras.lite.scan.scene import render

SMALL = (180, 320)  # the test camera at a third of its resolution: bags stay small


def small_calibration():
    third = [600 / 3, 0, 478.3 / 3, 0, 602 / 3, 265.1 / 3, 0, 0, 1]
    return calibration(width=SMALL[1], height=SMALL[0], matrix=third)


@pytest.fixture(scope="module")
def view():
    camera = camera_from_mapping(small_calibration())
    frame, mask = render(camera, BOXES)
    return camera, frame, GroundScanner(camera).update(mask.shape, freespace_boundary(mask))


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_scan_and_grid_round_trip_through_cdr(view, store):
    typestore = get_typestore(store)
    _, _, ground = view
    header = typestore.types["std_msgs/msg/Header"](
        stamp=typestore.types["builtin_interfaces/msg/Time"](sec=1_700_000_000, nanosec=250), frame_id="camera")
    messages = dict(ground_messages(ground, header, typestore))
    assert set(messages) == {SCAN_TOPIC, GRID_TOPIC}
    scan = typestore.deserialize_cdr(typestore.serialize_cdr(messages[SCAN_TOPIC], SCAN_TYPE), SCAN_TYPE)
    assert scan.header.frame_id == "camera_ground" and scan.header.stamp.nanosec == 250
    np.testing.assert_array_equal(scan.ranges, ground.scan.ranges)  # inf, -inf and NaN kept as they are
    assert scan.angle_min == pytest.approx(ground.scan.angle_min) and scan.angle_increment > 0
    assert scan.angle_min + (len(scan.ranges) - 1) * scan.angle_increment == pytest.approx(scan.angle_max, abs=1e-5)
    grid = typestore.deserialize_cdr(typestore.serialize_cdr(messages[GRID_TOPIC], GRID_TYPE), GRID_TYPE)
    assert (grid.info.width, grid.info.height) == (ground.grid.nx, ground.grid.ny)
    assert grid.info.resolution == pytest.approx(0.05) and grid.info.origin.orientation.w == 1.0
    assert grid.info.origin.position.y == pytest.approx(-ground.grid.ny * 0.05 / 2)
    np.testing.assert_array_equal(grid.data.reshape(grid.info.height, grid.info.width), ground.occupancy)
    assert set(np.unique(grid.data)) <= {-1, 0, 100}


def test_foxglove_messages_decode_with_their_own_schemas(view):
    import foxglove.messages as messages

    _, _, ground = view
    stamp = messages.Timestamp(sec=5, nsec=7)
    for built, kind in ((foxglove_scan(messages, ground.scan, stamp), messages.LaserScan),
                        (foxglove_grid(messages, ground.occupancy, ground.grid, stamp, "camera_ground"), messages.Grid)):
        schema = kind.get_schema()
        files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        pool = descriptor_pool.DescriptorPool()
        for file in files.file:
            pool.Add(file)
        decoded = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(built.encode())
        assert decoded.frame_id == "camera_ground" and decoded.timestamp.nanos == 7
        if kind is messages.LaserScan:
            ranges = np.array(decoded.ranges)
            assert len(ranges) == len(ground.scan.ranges)
            finite = np.isfinite(ground.scan.ranges)
            np.testing.assert_allclose(ranges[finite], ground.scan.ranges[finite], rtol=1e-6)
            assert np.isnan(ranges[~finite]).all()
            assert decoded.start_angle == pytest.approx(ground.scan.angle_min)
        else:
            cells = np.frombuffer(decoded.data, np.uint8).reshape(ground.grid.ny, ground.grid.nx)
            assert decoded.column_count == ground.grid.nx and decoded.row_stride == ground.grid.nx
            assert (cells == OCCUPIED).sum() == (ground.occupancy == OCCUPIED).sum()
            assert decoded.fields[0].name == "occupancy"


def test_bag_with_a_camera_writes_the_scan_and_grid_of_every_frame(view, tmp_path):
    camera, frame, ground = view
    write_image_bag(tmp_path / "in", [frame] * 4, topic="/front/image_raw", frame_id="front")
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump(small_calibration()))
    heard = []
    summary = run_bag(SceneColours(SMALL), tmp_path / "in", "/front/image_raw", tmp_path / "out",
                      scanner=GroundScanner(load_camera(path)),
                      on_frame=lambda *heard_args: heard.append(len(heard_args)))
    assert summary["segmented"] == 4 and heard == [6] * 4
    out = {}
    with closing(open_bag(tmp_path / "out")) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    assert len(out[SCAN_TOPIC]) == len(out[GRID_TOPIC]) == len(out["/navseg/mask"]) == 4
    images = [message.header.stamp for _, message in out["/navseg/mask"]]
    for (_, scan), stamp in zip(out[SCAN_TOPIC], images, strict=True):
        assert scan.header.stamp == stamp and scan.header.frame_id == "camera_ground"
        np.testing.assert_array_equal(scan.ranges, ground.scan.ranges)
    np.testing.assert_array_equal(out[GRID_TOPIC][0][1].data, ground.occupancy.reshape(-1))
    overlay = out["/navseg/overlay"][0][1]
    drawn = overlay.data.reshape(overlay.height, overlay.width, 3)
    assert not np.array_equal(drawn[:40, -40:], cv2.resize(frame, (SMALL[1], SMALL[0]))[:40, -40:])  # the inset
    assert math.isfinite(summary["fps"])


def test_the_foxglove_view_records_the_scan_and_grid(view, tmp_path):
    from navseg_keras.lite.ros.foxglove_view import GRID_TOPIC as VIEW_GRID
    from navseg_keras.lite.ros.foxglove_view import SCAN_TOPIC as VIEW_SCAN
    from navseg_keras.lite.ros.foxglove_view import FoxgloveView

    _, frame, ground = view
    recording = FoxgloveView(mcap=tmp_path / "view.mcap")
    recording.offer(frame, np.zeros(SMALL, np.uint8), np.full(SMALL[1], SMALL[0]), timestamp_ns=10**9, ground=ground)
    recording.close()
    data = (tmp_path / "view.mcap").read_bytes()
    assert recording.published == 1
    for name in (VIEW_SCAN, VIEW_GRID, "foxglove.LaserScan", "foxglove.Grid"):
        assert name.encode() in data
