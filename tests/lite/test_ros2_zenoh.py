"""Live ROS 2 topics over Zenoh, checked the way rmw_zenoh reads them: a router in this process on
127.0.0.1, a camera publisher with rmw attachments, and a subscriber that checks the keys, the
attachments, the liveliness tokens and the CDR payloads. Loopback only; no TensorFlow, no ROS."""

import json
import re
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import REPO, SHIPPED_INT8, extra

zenoh = extra("zenoh", "live ROS 2 topics need eclipse-zenoh: pip install 'navseg-keras[zenoh]'")
extra("rosbags", "ROS messages need rosbags: pip install 'navseg-keras[ros]'")

from navseg_keras.lite.core.synthetic import generate_scene  # noqa: E402
from navseg_keras.lite.ros.ros2_zenoh import (  # noqa: E402
    Ros2Error,
    attachment,
    dds_type_name,
    liveliness_key,
    open_session,
    parse_attachment,
    ros_type_name,
    topic_key,
)
from navseg_keras.lite.ros.rosbag import image_message, output_typestore  # noqa: E402
from navseg_keras.lite.runtime import SegmentationRuntime  # noqa: E402

CAMERA = "/camera/image_raw"
IMAGE_HASH = "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_router(port):
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def test_keys_names_and_attachments_are_rmw_zenohs():
    assert dds_type_name("sensor_msgs/msg/Image") == "sensor_msgs::msg::dds_::Image_"
    assert ros_type_name("geometry_msgs::msg::dds_::PolygonStamped_") == "geometry_msgs/msg/PolygonStamped"
    assert topic_key(0, "/navseg/mask", "sensor_msgs/msg/Image", IMAGE_HASH) == \
        f"0/navseg/mask/sensor_msgs::msg::dds_::Image_/{IMAGE_HASH}"
    assert liveliness_key(3, "abc123", 7, "MP", "navseg", topic="/navseg/mask", msgtype="sensor_msgs/msg/Image",
                          type_hash=IMAGE_HASH) == \
        f"@ros2_lv/3/abc123/0/7/MP/%/%/navseg/%navseg%mask/sensor_msgs::msg::dds_::Image_/{IMAGE_HASH}/::,:,:,:,,"
    assert liveliness_key(0, "abc123", 1, "NN", "navseg") == "@ros2_lv/0/abc123/0/1/NN/%/%/navseg"
    gid = bytes(range(16))
    data = attachment(5, 1_700_000_000_000_000_001, gid)
    assert len(data) == 33 and data[16] == 16  # int64, int64, then the GID with its length byte
    assert parse_attachment(data) == (5, 1_700_000_000_000_000_001, gid)
    with pytest.raises(ValueError, match="not an rmw_zenoh attachment"):
        parse_attachment(b"\x00" * 12)


def test_no_router_is_one_clear_error_naming_the_endpoint():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(Ros2Error, match=f"--zenoh-router {endpoint}: no Zenoh router answers there"):
        open_session(endpoint)
    result = subprocess.run([sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8), "--ros2", "zenoh",
                             "--zenoh-router", endpoint, "--threads", "1"], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --zenoh-router {endpoint}: no Zenoh router"), result.stderr


def test_stream_on_a_live_topic_as_a_ros2_node_sees_it(tmp_path):
    """The stream waits for a router that starts later, subscribes to a camera that publishes with
    rmw attachments (and one sample without, dropped), and publishes what rmw_zenoh subscribers read."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    store = output_typestore()
    frame = np.ascontiguousarray(generate_scene(7, 120, 160)[0][..., ::-1])
    camera_file = tmp_path / "cam.yaml"  # the scan and grid topics too
    camera_file.write_text(yaml.safe_dump({"image_width": 160, "image_height": 120, "camera_matrix": {
        "rows": 3, "cols": 3, "data": [100.0, 0, 79.5, 0, 100.0, 59.5, 0, 0, 1]}, "mount": {"height_m": 0.5, "pitch_deg": 10}}))
    stream = subprocess.Popen([sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8), "--ros2",
                               "zenoh", "--zenoh-router", endpoint, "--wait-for-router", "60", "--input-topic", CAMERA,
                               "--max-frames", "3", "--threads", "1", "--backend", "litert", "--camera", str(camera_file)],
                              cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2)  # the stream is retrying by now
    router = start_router(port)
    observer = open_session(endpoint)
    tokens, samples = set(), []
    observer.liveliness().declare_subscriber("@ros2_lv/0/**", lambda s: tokens.add(str(s.key_expr)), history=True)
    observer.declare_subscriber("0/navseg/**", lambda s: samples.append(
        (str(s.key_expr), s.payload.to_bytes(), None if s.attachment is None else s.attachment.to_bytes())))
    camera = observer.declare_publisher(topic_key(0, CAMERA, "sensor_msgs/msg/Image", IMAGE_HASH))
    stop = threading.Event()

    def publish():
        deadline = time.monotonic() + 120
        while not any("/MS/" in t for t in tokens) and time.monotonic() < deadline:
            time.sleep(0.05)  # the stream's subscription is declared: it hears what follows
        time.sleep(0.3)
        sequence = 0
        while not stop.is_set():
            # one without attachment before each frame: however the first ones race the subscription's
            # matching on a loaded machine, some reach the stream, which must drop and count them
            camera.put(b"no attachment: rmw_zenoh drops this")
            sequence += 1
            header = store.types["std_msgs/msg/Header"](
                stamp=store.types["builtin_interfaces/msg/Time"](sec=100 + sequence, nanosec=5), frame_id="front")
            payload = bytes(store.serialize_cdr(image_message(frame, "bgr8", header, store), "sensor_msgs/msg/Image"))
            camera.put(payload, attachment=attachment(sequence, time.time_ns(), b"c" * 16))
            time.sleep(0.2)

    publisher = threading.Thread(target=publish, daemon=True)
    publisher.start()
    try:
        stdout, stderr = stream.communicate(timeout=240)
        deadline = time.monotonic() + 10  # the last samples in flight, on every topic
        while len({key.split("/")[2] for key, _, _ in samples}) < 6 and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        stop.set()
        publisher.join()
    try:
        assert stream.returncode == 0, stderr
        assert "ros2: received" in stdout and re.search(r"without attachment [1-9]", stdout), stdout
        ours = [t for t in tokens if "/navseg" in t]
        kinds = {t.split("/")[5] for t in ours}
        assert kinds >= {"NN", "MS", "MP"}, tokens
        assert any(t.endswith(f"/MS/%/%/navseg/%camera%image_raw/sensor_msgs::msg::dds_::Image_/{IMAGE_HASH}/::,:,:,:,,")
                   for t in ours)
        by_topic = {}
        for key, payload, attached in samples:
            by_topic.setdefault(key.split("/")[2], []).append((key, payload, attached))
        assert set(by_topic) == {"mask", "overlay", "freespace", "diagnostics", "scan", "grid"}
        key, payload, attached = by_topic["mask"][0]
        assert key == f"0/navseg/mask/sensor_msgs::msg::dds_::Image_/{IMAGE_HASH}"
        sequences = [parse_attachment(a)[0] for _, _, a in by_topic["mask"]]
        assert sequences == list(range(1, len(sequences) + 1))
        mask = store.deserialize_cdr(payload, "sensor_msgs/msg/Image")
        assert (mask.encoding, mask.height, mask.width, mask.header.frame_id) == ("mono8", 120, 160, "front")
        assert mask.header.stamp.sec > 100 and mask.header.stamp.nanosec == 5
        expected = SegmentationRuntime(SHIPPED_INT8, num_threads=1).predict(frame[..., ::-1]).mask
        assert np.array_equal(mask.data.reshape(120, 160), expected)
        boundary = store.deserialize_cdr(by_topic["freespace"][0][1], "geometry_msgs/msg/PolygonStamped")
        assert boundary.header.frame_id == "front" and boundary.polygon.points
        key, payload, _ = by_topic["scan"][0]
        assert key.startswith("0/navseg/scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_")
        scan = store.deserialize_cdr(payload, "sensor_msgs/msg/LaserScan")
        # each topic's publisher keeps the newest frame: under load a topic may skip one another did not,
        # so a scan's stamp is one of the masks', not necessarily the first's
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in
                  (store.deserialize_cdr(p, "sensor_msgs/msg/Image") for _, p, _ in by_topic["mask"])}
        assert scan.header.frame_id == "camera_ground" and (scan.header.stamp.sec, scan.header.stamp.nanosec) in stamps
        assert len(scan.ranges) == 160 and scan.angle_max > 0 > scan.angle_min
        diagnostics = store.deserialize_cdr(by_topic["diagnostics"][0][1], "diagnostic_msgs/msg/DiagnosticArray")
        values = {v.key: float(v.value) for v in diagnostics.status[0].values}
        assert 0 <= values["confidence"] <= 1
        assert (diagnostics.header.stamp.sec, diagnostics.header.stamp.nanosec) in stamps
        grid = store.deserialize_cdr(by_topic["grid"][0][1], "nav_msgs/msg/OccupancyGrid")
        assert grid.info.width * grid.info.height == len(grid.data) > 0
    finally:
        observer.close()
        router.close()
