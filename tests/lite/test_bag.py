"""navseg-bag: tiny bags of each format written here, segmented, and read back; bad bags refused in
one line; the output readable after a kill. No TensorFlow, no ROS install (the [ros] extra)."""

import os
import signal
import subprocess
import sys
import time
from contextlib import closing

import cv2
import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8, extra

extra("rosbags.image", "navseg-bag needs the ROS extra: pip install 'navseg-keras[ros]'")

from navseg_keras.lite.core.synthetic import generate_scene  # noqa: E402
from navseg_keras.lite.masks.confidence import boundary_confidence  # noqa: E402
from navseg_keras.lite.masks.freespace import boundary_vertices, freespace_boundary  # noqa: E402
from navseg_keras.lite.ros.bagrun import run_bag  # noqa: E402
from navseg_keras.lite.ros.rosbag import (  # noqa: E402
    BOUNDARY_TOPIC,
    DIAGNOSTICS_TOPIC,
    MASK_TOPIC,
    OVERLAY_TOPIC,
    BagError,
    decode_image,
    open_bag,
    output_typestore,
    write_image_bag,
)
from navseg_keras.lite.runtime import SegmentationRuntime  # noqa: E402

TOPIC = "/camera/image_raw"


def frames(count, height=120, width=160):
    return [cv2.cvtColor(generate_scene(500 + i, height, width)[0], cv2.COLOR_RGB2BGR) for i in range(count)]


@pytest.fixture(scope="module")
def runtime():
    return SegmentationRuntime(SHIPPED_INT8, num_threads=1)


def read_topics(path):
    """{topic: [(log time, message)]} of a bag."""
    out = {}
    with closing(open_bag(path)) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


def input_path(tmp_path, bag_format, name="in"):
    return tmp_path / (f"{name}.bag" if bag_format == "ros1" else name)


@pytest.mark.parametrize("bag_format, encoding", [("mcap", "bgr8"), ("sqlite3", "jpeg"), ("ros1", "rgb8"),
                                                  ("mcap", "yuv422"), ("ros1", "mono8")])
def test_each_bag_format_and_encoding_is_segmented_and_reads_back(tmp_path, runtime, bag_format, encoding):
    source = input_path(tmp_path, bag_format)
    write_image_bag(source, frames(5), TOPIC, bag_format, encoding, frame_id="cam_front")
    summary = run_bag(runtime, source, TOPIC, tmp_path / "out", segment_frames=2)
    assert (summary["frames"], summary["segmented"], summary["bad_frames"]) == (5, 5, 0)
    inputs, outputs = read_topics(source)[TOPIC], read_topics(tmp_path / "out")
    assert sorted(os.listdir(tmp_path / "out")) == ["metadata.yaml", "out_0.mcap", "out_1.mcap", "out_2.mcap"]
    assert {name: len(messages) for name, messages in outputs.items()} == \
        {MASK_TOPIC: 5, OVERLAY_TOPIC: 5, BOUNDARY_TOPIC: 5, DIAGNOSTICS_TOPIC: 5}
    for (stamp_in, message_in), (stamp_out, mask) in zip(inputs, outputs[MASK_TOPIC], strict=True):
        assert stamp_out == stamp_in and mask.header.frame_id == "cam_front"
        assert (mask.header.stamp.sec, mask.header.stamp.nanosec) == \
            (message_in.header.stamp.sec, message_in.header.stamp.nanosec)
        assert (mask.encoding, mask.height, mask.width, mask.step) == ("mono8", 120, 160, 160)
    frame = decode_image(inputs[3][1], TOPIC)
    expected = runtime.predict(frame[..., ::-1]).mask
    mask = outputs[MASK_TOPIC][3][1].data.reshape(120, 160)
    assert set(np.unique(mask)) <= {0, 1} and np.array_equal(mask, expected)
    overlay = outputs[OVERLAY_TOPIC][3][1]
    assert (overlay.encoding, overlay.height, overlay.width, overlay.step) == ("bgr8", 120, 160, 480)
    points = outputs[BOUNDARY_TOPIC][3][1].polygon.points
    boundary = freespace_boundary(expected)
    # the boundary is found at the model's resolution (navseg_keras.lite.masks.freespace.frame_boundary): within
    # a row of the full-size mask's in most columns, a row off on average
    published = np.interp(np.arange(160), [p.x for p in points], [p.y for p in points])
    assert [p.x for p in points][0] == 0 and [p.x for p in points][-1] == 159
    error = np.abs(published - boundary)
    assert error.mean() <= 1.0 and np.mean(error <= 1) >= 0.8
    diagnostics = outputs[DIAGNOSTICS_TOPIC][3][1]
    values = {v.key: float(v.value) for v in diagnostics.status[0].values}
    at_model_size = runtime.predict(frame[..., ::-1], output_size="model").ground_probability
    assert values["confidence"] == pytest.approx(boundary_confidence(at_model_size), abs=1e-4)  # the stream's
    assert diagnostics.header.frame_id == "cam_front" and diagnostics.status[0].name == "navseg: segmentation"


def test_boundary_vertices_hold_every_columns_point():
    boundary = np.array([9, 9, 9, 5, 5, 7, 7, 7, 7, 2])
    vertices = boundary_vertices(boundary)
    assert vertices[0] == 0 and vertices[-1] == 9
    assert np.array_equal(np.interp(np.arange(10), vertices, boundary[vertices]), boundary)  # a step is two vertices


def test_copy_all_passes_every_input_topic_through(tmp_path, runtime):
    source = tmp_path / "in"
    write_image_bag(source, frames(3), TOPIC, "mcap", "jpeg", frame_id="cam")
    heard = []  # what a live view (--foxglove) is handed: frame, mask, boundary, stamp, frame id
    run_bag(runtime, source, TOPIC, tmp_path / "out", copy_all=True,
            on_frame=lambda frame, mask, boundary, stamp, frame_id: heard.append((mask.shape, stamp, frame_id)))
    outputs = read_topics(tmp_path / "out")
    assert heard == [((120, 160), stamp, "cam") for stamp, _ in outputs[MASK_TOPIC]]
    assert len(outputs[TOPIC]) == 3 and len(outputs[MASK_TOPIC]) == 3
    assert bytes(outputs[TOPIC][0][1].data) == bytes(read_topics(source)[TOPIC][0][1].data)


def test_the_output_declares_the_jazzy_type_hashes(tmp_path, runtime):
    """A fixed value: the RIHS01 of sensor_msgs/msg/Image that ROS 2 Jazzy and later compute."""
    assert output_typestore().hash_rihs01("sensor_msgs/msg/Image") == \
        "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"
    source = tmp_path / "in"
    write_image_bag(source, frames(1), TOPIC)
    run_bag(runtime, source, TOPIC, tmp_path / "out")
    with closing(open_bag(tmp_path / "out")) as reader:
        digests = {c.topic: c.digest for c in reader.connections}
    assert digests[MASK_TOPIC] == output_typestore().hash_rihs01("sensor_msgs/msg/Image")


def test_a_frame_that_does_not_decode_is_counted_named_and_skipped(tmp_path, runtime):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    kind = "sensor_msgs/msg/CompressedImage"
    good = cv2.imencode(".jpg", frames(1)[0])[1].reshape(-1)
    with Writer(tmp_path / "in", version=9) as writer:
        connection = writer.add_connection(TOPIC, kind, typestore=store)
        for i, data in enumerate([good, np.frombuffer(b"not a jpeg", np.uint8), good]):
            header = store.types["std_msgs/msg/Header"](
                stamp=store.types["builtin_interfaces/msg/Time"](sec=i, nanosec=0), frame_id="cam")
            message = store.types[kind](header=header, format="jpeg", data=data)
            writer.write(connection, i * 10**9, store.serialize_cdr(message, kind))
    summary = run_bag(runtime, tmp_path / "in", TOPIC, tmp_path / "out")
    assert (summary["frames"], summary["segmented"], summary["bad_frames"]) == (3, 2, 1)
    assert summary["bad_named"] == [f"{TOPIC} message 1 at 1000000000 ns: 10 bytes of 'jpeg' that do not decode"]
    assert len(read_topics(tmp_path / "out")[MASK_TOPIC]) == 2


def test_bad_bags_and_outputs_are_refused_in_one_line(tmp_path, runtime):
    source = tmp_path / "in"
    write_image_bag(source, frames(2), TOPIC)
    with pytest.raises(BagError, match=r"--topic /front: not in .*; its image topics: /camera/image_raw \(Image, 2\)"):
        run_bag(runtime, source, "/front", tmp_path / "a")
    with pytest.raises(BagError, match="no such file or folder"):
        run_bag(runtime, tmp_path / "missing", TOPIC, tmp_path / "b")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match=r"expected a ROS 1 \.bag, a ROS 2 bag folder"):
        run_bag(runtime, tmp_path / "notes.txt", TOPIC, tmp_path / "c")
    (tmp_path / "folder").mkdir()
    with pytest.raises(BagError, match="a folder without metadata.yaml is not a ROS 2 bag"):
        run_bag(runtime, tmp_path / "folder", TOPIC, tmp_path / "d")
    mcap = next(source.glob("*.mcap"))
    (tmp_path / "cut.mcap").write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match=r"cut\.mcap: not a readable bag"):
        run_bag(runtime, tmp_path / "cut.mcap", TOPIC, tmp_path / "e")
    (tmp_path / "garbage.bag").write_bytes(b"\x00" * 100)
    with pytest.raises(BagError, match=r"garbage\.bag: not a readable bag"):
        run_bag(runtime, tmp_path / "garbage.bag", TOPIC, tmp_path / "f")
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagError, match="--output .*taken exists; remove it or choose another folder"):
        run_bag(runtime, source, TOPIC, tmp_path / "taken")


def test_an_encoding_it_cannot_convert_is_refused_naming_it(tmp_path, runtime):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    kind = "sensor_msgs/msg/Image"
    header = store.types["std_msgs/msg/Header"](stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                                frame_id="depth")
    depth = np.ones((8, 8), np.float32)
    message = store.types[kind](header=header, height=8, width=8, encoding="32FC1", is_bigendian=0, step=32,
                                data=depth.view(np.uint8).reshape(-1))
    with Writer(tmp_path / "in", version=9) as writer:
        writer.write(writer.add_connection("/depth", kind, typestore=store), 0, store.serialize_cdr(message, kind))
    with pytest.raises(BagError, match="--topic /depth: encoding '32FC1' is not supported"):
        run_bag(runtime, tmp_path / "in", "/depth", tmp_path / "out")
    assert read_topics(tmp_path / "out") == {}  # the output bag reads (empty): nothing half-written


def _command(*args):
    return subprocess.Popen([sys.executable, "-m", "navseg_keras.bag", "--model", str(SHIPPED_INT8), "--threads", "1",
                             *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _segments_listed(out):
    try:
        return (out / "metadata.yaml").read_text().count("- out_")  # the relative_file_paths
    except OSError:
        return 0


def _wait_for_segments(out, count, process, timeout=120):
    deadline = time.monotonic() + timeout
    while _segments_listed(out) < count:
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)


@pytest.mark.parametrize("kill", [signal.SIGKILL, signal.SIGTERM])
def test_the_output_bag_reads_after_a_kill(tmp_path, kill):
    source = tmp_path / "in"
    write_image_bag(source, frames(400, 240, 320), TOPIC, "mcap", "jpeg")
    out = tmp_path / "out"
    process = _command("--input", str(source), "--topic", TOPIC, "--output", str(out), "--segment-frames", "3")
    _wait_for_segments(out, 2, process)
    process.send_signal(kill)
    stdout, stderr = process.communicate(timeout=60)
    masks = read_topics(out)[MASK_TOPIC]
    assert 6 <= len(masks) < 400
    if kill == signal.SIGKILL:  # only finished segments: whole segments of 3 frames
        assert len(masks) % 3 == 0
    else:  # SIGTERM: the run ends as Ctrl-C does, every frame segmented is in the bag
        assert process.returncode == 130, stderr
        assert "interrupted" in stdout and f"segmented {len(masks)}," in stdout
    stamps = [stamp for stamp, _ in masks]
    assert stamps == sorted(stamps) and stamps[0] == read_topics(source)[TOPIC][0][0]


def test_command_errors_are_one_line(tmp_path):
    source = tmp_path / "in"
    write_image_bag(source, frames(1), TOPIC)
    process = _command("--input", str(source), "--topic", "/nope", "--output", str(tmp_path / "out"))
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 2 and stderr.strip().splitlines() == [
        f"error: --topic /nope: not in {source}; its image topics: {TOPIC} (Image, 1)"]
