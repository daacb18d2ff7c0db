"""Live ROS 2 topics over Zenoh, as rmw_zenoh (ROS 2 Jazzy and later) carries them, without a ROS install.

A node running ``rmw_zenoh_cpp`` and this module meet on a Zenoh router (``ros2 run rmw_zenoh_cpp
rmw_zenohd``, tcp/127.0.0.1:7447 by default). What rmw_zenoh expects, and this module does:

- Data keys: ``<domain>/<topic without its leading slash>/<pkg>::msg::dds_::<Type>_/<RIHS01 type hash>``;
  the payload is the message in CDR (with its 4-byte encapsulation header).
- Every sample carries an attachment: sequence number and source timestamp (int64, little
  endian) and the publisher's 16-byte GID (a length byte, then the bytes). A sample without one
  is dropped, as rmw_zenoh drops it, and counted.
- Liveliness tokens, so that ``ros2 node list`` and ``ros2 topic list`` see the node, its
  publishers and its subscription: ``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<NN|MP|MS>/
  <enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``, with ``/`` inside a name written ``%``.

The subscription hands frames to the stream through a queue of :data:`QUEUE_FRAMES` (older frames
dropped and counted when the model is busy); the outputs are published from their own thread
that keeps the newest frame (:class:`Ros2Outputs`), with Zenoh's congestion control set to drop,
so a slow subscriber never blocks segmentation: it costs dropped messages, counted.

Needs the ``[zenoh]`` extra (eclipse-zenoh) and ``[ros]`` (rosbags, for CDR and the type hashes);
TensorFlow-free.
"""

import hashlib
import json
import queue
import struct
import threading
import time

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.ros.rosbag import (
    BOUNDARY_TOPIC,
    DIAGNOSTICS_TOPIC,
    DIAGNOSTICS_TYPE,
    IMAGE_TYPES,
    MASK_TOPIC,
    OVERLAY_TOPIC,
    BagError,
    FrameError,
    decode_image,
    output_typestore,
)
from navseg_keras.lite.ros.topics import frame_messages
from navseg_keras.lite.scan.messages import GRID_TOPIC, GRID_TYPE, SCAN_TOPIC, SCAN_TYPE
from navseg_keras.lite.video.newest import NewestWorker

ADMIN_SPACE = "@ros2_lv"
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
# rmw_zenoh writes only the QoS fields that differ from its default profile (reliable, volatile,
# keep last 10): the default profile is this key.
DEFAULT_QOS = "::,:,:,:,,"
GID_SIZE = 16
QUEUE_FRAMES = 2
OPEN_TIMEOUT_MS = 3000
NODE_ID = 0


class Ros2Error(UserError):
    """A router, topic or message that cannot be used; the message names it."""


def dds_type_name(msgtype):
    """``sensor_msgs/msg/Image`` as rmw_zenoh names it in keys: ``sensor_msgs::msg::dds_::Image_``."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def ros_type_name(dds_name):
    """The inverse of :func:`dds_type_name`."""
    package, kind, _, name = dds_name.split("::")
    return f"{package}/{kind}/{name.removesuffix('_')}"


def mangle(name):
    return name.replace("/", "%")


def topic_key(domain, topic, msgtype, type_hash):
    return f"{domain}/{topic.strip('/')}/{dds_type_name(msgtype)}/{type_hash}"


def liveliness_key(domain, zid, entity_id, kind, node, namespace="/", enclave="/", topic=None, msgtype=None,
                   type_hash=None, qos=DEFAULT_QOS):
    """The key of an entity's liveliness token (``kind``: NN node, MP publisher, MS subscription)."""
    parts = [ADMIN_SPACE, str(domain), str(zid), str(NODE_ID), str(entity_id), kind, mangle(enclave),
             mangle(namespace), mangle(node)]
    if topic is not None:
        parts += [mangle(topic), dds_type_name(msgtype), type_hash, qos]
    return "/".join(parts)


def attachment(sequence, timestamp_ns, gid):
    """What rmw_zenoh attaches to every sample: sequence number, source timestamp, GID."""
    if len(gid) != GID_SIZE:
        raise ValueError(f"a GID is {GID_SIZE} bytes, got {len(gid)}")
    return struct.pack("<qqB", int(sequence), int(timestamp_ns), GID_SIZE) + bytes(gid)


def parse_attachment(data):
    """``(sequence, timestamp_ns, gid)`` of an rmw_zenoh attachment; ValueError for anything else."""
    data = bytes(data)
    if len(data) != 17 + GID_SIZE or data[16] != GID_SIZE:
        raise ValueError(f"{len(data)} bytes, not an rmw_zenoh attachment ({17 + GID_SIZE} bytes)")
    sequence, timestamp = struct.unpack("<qq", data[:16])
    return sequence, timestamp, data[17:]


def _zenoh():
    try:
        import zenoh
    except ImportError:
        raise Ros2Error("live ROS 2 topics need eclipse-zenoh: pip install 'navseg-keras[zenoh]'") from None
    return zenoh


def open_session(router=DEFAULT_ROUTER, wait=None):
    """A Zenoh session (client mode) on the router at ``router``; with ``wait`` (seconds, or
    ``float('inf')``) retries with growing pauses while no router answers, else one clear error."""
    zenoh = _zenoh()
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([router]))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("connect/timeout_ms", str(OPEN_TIMEOUT_MS))
    started, pause = time.monotonic(), 0.5
    while True:
        try:
            return zenoh.open(config)
        except Exception as error:  # noqa: BLE001 - zenoh raises ZError for an unreachable router
            waited = time.monotonic() - started
            if wait is None or waited + pause > wait:
                reason = str(error).split(" at /")[0]  # zenoh appends its source location
                raise Ros2Error(f"--zenoh-router {router}: no Zenoh router answers there ({reason}); start one "
                                "(ros2 run rmw_zenoh_cpp rmw_zenohd, or zenohd), pass its endpoint, or add "
                                "--wait-for-router to retry") from None
            time.sleep(pause)
            pause = min(pause * 2, 8.0)


class Ros2Node:
    """A ROS 2 node named ``node`` on a Zenoh session: its liveliness token, its publishers and its
    image subscription, in rmw_zenoh's keys."""

    def __init__(self, router=DEFAULT_ROUTER, domain=0, node="navseg", wait=None):
        self.typestore = output_typestore()
        self.domain, self.node, self.router = int(domain), node, router
        self.session = open_session(router, wait)
        self.zid = str(self.session.zid())
        self._entities = 0
        self._tokens = [self.session.liveliness().declare_token(
            liveliness_key(self.domain, self.zid, self._next_id(), "NN", node))]

    def _next_id(self):
        self._entities += 1
        return self._entities

    def declare(self, kind, topic, msgtype):
        """Declares a publisher (MP) or subscription (MS) token; returns ``(data key, liveliness key)``."""
        type_hash = self.typestore.hash_rihs01(msgtype)
        token = liveliness_key(self.domain, self.zid, self._next_id(), kind, self.node, topic=topic,
                               msgtype=msgtype, type_hash=type_hash)
        self._tokens.append(self.session.liveliness().declare_token(token))
        return topic_key(self.domain, topic, msgtype, type_hash), token

    def publisher(self, topic, msgtype):
        return RmwPublisher(self, topic, msgtype)

    def close(self):
        for token in self._tokens:
            token.undeclare()
        self._tokens = []
        self.session.close()


class RmwPublisher:
    """Puts CDR payloads on a topic with rmw_zenoh's attachment; never blocks (congestion: drop)."""

    def __init__(self, node, topic, msgtype):
        zenoh = _zenoh()
        self.key, self.token = node.declare("MP", topic, msgtype)
        # rmw_zenoh derives a GID from the token's key (XXH3); any 16 bytes unique to the publisher serve
        self.gid = hashlib.blake2b(self.token.encode(), digest_size=GID_SIZE).digest()
        self.publisher = node.session.declare_publisher(self.key, congestion_control=zenoh.CongestionControl.DROP)
        self.sequence = 0

    def put(self, payload):
        self.sequence += 1  # the source timestamp is the publish time, as rmw_zenoh's
        self.publisher.put(bytes(payload), attachment=attachment(self.sequence, time.time_ns(), self.gid))


class ImageSubscription:
    """The frames of an image topic (Image or CompressedImage), an iterable for ``run_stream``.

    Yields :class:`~navseg_keras.lite.video.runner.Frame` objects; the i-th frame's ROS header is
    :meth:`header` ``(i)`` (the outputs copy it). Samples without the rmw attachment, of another
    type, or that do not decode are counted (and the undecodable ones yielded as bad frames).
    """

    def __init__(self, node, topic, msgtype="sensor_msgs/msg/Image"):
        if msgtype not in IMAGE_TYPES:
            raise Ros2Error(f"--input-type {msgtype}: expected one of {', '.join(IMAGE_TYPES)}")
        self.node, self.topic = node, topic
        self.frames = queue.Queue(QUEUE_FRAMES)
        self.received = self.no_attachment = self.wrong_type = self.dropped = 0
        self._headers, self._yielded = {}, 0
        self._stop = threading.Event()
        self.key, self.token = node.declare("MS", topic, msgtype)
        # every type hash and both image types: the key's type names which arrived
        self.subscriber = node.session.declare_subscriber(f"{node.domain}/{topic.strip('/')}/*/*", self._on_sample)

    def _on_sample(self, sample):
        self.received += 1
        if sample.attachment is None:
            self.no_attachment += 1  # rmw_zenoh drops such samples; so does this subscription
            return
        try:
            parse_attachment(sample.attachment.to_bytes())
            msgtype = ros_type_name(str(sample.key_expr).rsplit("/", 2)[1])
        except ValueError:
            self.no_attachment += 1
            return
        if msgtype not in IMAGE_TYPES:
            self.wrong_type += 1
            return
        item = (msgtype, sample.payload.to_bytes())
        while True:  # the newest frames win: drop the oldest queued one
            try:
                self.frames.put_nowait(item)
                return
            except queue.Full:
                try:
                    self.frames.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def header(self, index):
        return self._headers.get(index)

    def __iter__(self):
        from navseg_keras.lite.video.sources import Frame

        while not self._stop.is_set():
            try:
                msgtype, payload = self.frames.get(timeout=0.1)
            except queue.Empty:
                continue
            index = self._yielded
            self._yielded += 1
            self._headers.pop(index - 64, None)  # bounded: the outputs ask for recent frames only
            try:
                message = self.node.typestore.deserialize_cdr(payload, msgtype)
                image = decode_image(message, self.topic)
            except BagError as error:
                raise Ros2Error(str(error)) from None
            except (FrameError, Exception) as error:  # noqa: BLE001 - a message that does not decode: a bad frame
                yield Frame(None, f"{self.topic} message {index}", reason=str(error))
                continue
            self._headers[index] = message.header
            stamp = message.header.stamp
            yield Frame(image, f"{self.topic} message {index}", timestamp=stamp.sec + stamp.nanosec * 1e-9)

    def close(self):
        self._stop.set()
        self.subscriber.undeclare()


class Ros2Outputs:
    """Publishes /navseg/mask, /navseg/overlay and /navseg/freespace (the bag's topics and types)
    from a thread that keeps the newest frame; ``offer`` never waits. With ``ground`` (a camera
    was given) also /navseg/scan (``sensor_msgs/msg/LaserScan``) and /navseg/grid
    (``nav_msgs/msg/OccupancyGrid``), in the camera's ground frame."""

    def __init__(self, node, header_of=None, ground=False, unsure_below=None):
        self.node, self.header_of, self.unsure_below = node, header_of, unsure_below
        self.typestore = node.typestore
        self.publishers = {MASK_TOPIC: node.publisher(MASK_TOPIC, "sensor_msgs/msg/Image"),
                           OVERLAY_TOPIC: node.publisher(OVERLAY_TOPIC, "sensor_msgs/msg/Image"),
                           BOUNDARY_TOPIC: node.publisher(BOUNDARY_TOPIC, "geometry_msgs/msg/PolygonStamped"),
                           DIAGNOSTICS_TOPIC: node.publisher(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE)}
        if ground:
            self.publishers[SCAN_TOPIC] = node.publisher(SCAN_TOPIC, SCAN_TYPE)
            self.publishers[GRID_TOPIC] = node.publisher(GRID_TOPIC, GRID_TYPE)
        self.published = 0
        self._worker = NewestWorker(self._publish)

    def offer(self, index, frame_bgr, prediction, boundary, ground=None):
        """``run_stream``'s ``on_frame``: hands the frame's outputs to the publishing thread."""
        header = self.header_of(index) if self.header_of is not None else None
        # the prediction, not its mask: a stream's frame-sized mask is made when read, here in the worker
        self._worker.offer(frame_bgr, prediction, boundary, header, ground, prediction.confidence)

    @property
    def dropped(self):
        """Results replaced by a newer one before they were published."""
        return self._worker.dropped

    def _publish(self, frame_bgr, prediction, boundary, header, ground, confidence):
        store, mask = self.typestore, prediction.mask
        if header is None:
            now = time.time_ns()
            header = store.types["std_msgs/msg/Header"](
                stamp=store.types["builtin_interfaces/msg/Time"](sec=now // 10**9, nanosec=now % 10**9),
                frame_id="camera")
        for topic, data in frame_messages(frame_bgr, mask, boundary, header, store, confidence, ground,
                                          self.unsure_below):
            self.publishers[topic].put(data)
        self.published += 1

    def close(self):
        self._worker.close()
