"""The live Foxglove view: a WebSocket client that subscribes and receives a frame, the MCAP record,
a taken port, and publishing that never waits. Loopback only; no TensorFlow."""

import asyncio
import json
import socket
import struct
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8, extra

extra("foxglove", "the Foxglove view needs foxglove-sdk: pip install 'navseg-keras[foxglove]'")
websockets = extra("websockets", "the test's WebSocket client: pip install websockets")

from navseg_keras.lite.ros.foxglove_view import (  # noqa: E402
    BOUNDARY_TOPIC,
    IMAGE_TOPIC,
    MASK_TOPIC,
    FoxgloveView,
    ViewError,
)

MCAP_MAGIC = b"\x89MCAP0\r\n"


def frame_and_mask(height=60, width=80):
    frame = np.zeros((height, width, 3), np.uint8)
    frame[height // 2:] = (40, 200, 90)
    mask = np.zeros((height, width), np.uint8)
    mask[height // 2:] = 1
    return frame, mask, np.full(width, height // 2, np.int32)


async def _subscribe_and_receive(port, view):
    """Subscribes to every advertised channel as Foxglove does; returns the schemas and one message each."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
        channels = {}
        while len(channels) < 3:
            message = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        subscriptions = {i: c["topic"] for i, c in enumerate(channels.values())}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[topic]["id"]} for i, topic in subscriptions.items()]}))
        await asyncio.sleep(0.3)  # the server applies the subscription before the frame is logged
        view.offer(*frame_and_mask(), timestamp_ns=1_700_000_000_123_000_000)
        received = {}
        while len(received) < 3:
            data = await asyncio.wait_for(ws.recv(), 10)
            if isinstance(data, bytes):
                opcode, subscription, log_time = struct.unpack("<BIQ", data[:13])
                assert opcode == 1  # message data
                received[subscriptions[subscription]] = (log_time, data[13:])
        return {topic: c["schemaName"] for topic, c in channels.items()}, received


def test_a_websocket_client_subscribes_and_receives_a_frame():
    view = FoxgloveView("127.0.0.1:0")
    try:
        schemas, received = asyncio.run(_subscribe_and_receive(view.port, view))
    finally:
        view.close()
    assert schemas == {IMAGE_TOPIC: "foxglove.CompressedImage", MASK_TOPIC: "foxglove.RawImage",
                       BOUNDARY_TOPIC: "foxglove.ImageAnnotations"}
    assert {log_time for log_time, _ in received.values()} == {1_700_000_000_123_000_000}
    assert b"\xff\xd8\xff" in received[IMAGE_TOPIC][1]  # the frame as JPEG
    mask = bytes([0] * (30 * 80) + [255] * (30 * 80))
    assert mask in received[MASK_TOPIC][1]  # mono8, 255 ground
    assert len(received[BOUNDARY_TOPIC][1]) > 16


def test_the_view_is_recorded_to_an_mcap_file(tmp_path):
    path = tmp_path / "view.mcap"
    view = FoxgloveView(mcap=path)
    for i in range(3):
        view.offer(*frame_and_mask(), timestamp_ns=i * 10**8)
        time.sleep(0.05)
    view.close()
    data = path.read_bytes()
    assert data.startswith(MCAP_MAGIC) and data.endswith(MCAP_MAGIC)  # closed: a footer Foxglove reads
    for name in (IMAGE_TOPIC, MASK_TOPIC, BOUNDARY_TOPIC, "foxglove.ImageAnnotations"):
        assert name.encode() in data
    assert view.published + view.dropped == 3 and view.published >= 1


def test_offering_never_waits_for_the_viewer():
    view = FoxgloveView("127.0.0.1:0")
    frame, mask, boundary = frame_and_mask(480, 640)
    started = time.perf_counter()
    for i in range(200):
        view.offer(frame, mask, boundary, timestamp_ns=i)
    offered = time.perf_counter() - started
    view.close()
    assert view.published + view.dropped == 200 and view.dropped > 0
    assert offered < 1.0, offered  # 200 hand-overs; publishing 200 JPEG frames takes longer


def test_a_taken_port_or_a_bad_endpoint_is_one_clear_error():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ViewError, match=f"--foxglove 127.0.0.1:{port}: cannot serve there .*port may be in use"):
            FoxgloveView(f"127.0.0.1:{port}")
    with pytest.raises(ViewError, match="expected HOST:PORT such as 127.0.0.1:8765"):
        FoxgloveView("localhost")


def test_stream_records_the_view(tmp_path):
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(4):
        cv2.imwrite(str(frames / f"{i:03d}.png"), frame_and_mask(120, 160)[0])
    result = subprocess.run([sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8), "--source",
                             str(frames), "--threads", "1", "--backend", "litert", "--foxglove", "127.0.0.1:0",
                             "--foxglove-mcap", str(tmp_path / "view.mcap")],
                            cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "foxglove: " in result.stdout and "frames published" in result.stdout
    assert (tmp_path / "view.mcap").read_bytes().endswith(MCAP_MAGIC)
