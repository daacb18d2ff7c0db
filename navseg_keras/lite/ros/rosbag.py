"""ROS bags in and out without a ROS install: image topics read from ROS 1 and ROS 2 bags (sqlite3
or MCAP), the segmentation written as a ROS 2 bag in MCAP storage that ``ros2 bag``, Foxglove and
rosbags open.

The output topics (docs/guides/ros2.md): :data:`MASK_TOPIC` (``sensor_msgs/msg/Image``, mono8, 0 not
ground / 1 ground, at the input's resolution, the input's header), :data:`OVERLAY_TOPIC`
(bgr8), :data:`BOUNDARY_TOPIC` (``geometry_msgs/msg/PolygonStamped`` in pixels: x = column,
y = the row where the ground reaching the bottom edge ends; the polyline's vertices, where the
row changes, so that every column's point lies on it) and :data:`DIAGNOSTICS_TOPIC` (the frame's
confidence, navseg_keras.lite.masks.confidence).

The output is written in segments: each finished segment is a complete MCAP file listed in the
bag's metadata.yaml (rewritten atomically after each), so a killed run leaves a bag that reads,
missing only the segment in progress; a clean end, Ctrl-C or SIGTERM loses nothing. Memory is
bounded whatever the bag's length: messages stream through one at a time.

Needs the ``[ros]`` extra (rosbags, rosbags-image); TensorFlow-free.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.masks.freespace import boundary_vertices

MASK_TOPIC = "/navseg/mask"
OVERLAY_TOPIC = "/navseg/overlay"
BOUNDARY_TOPIC = "/navseg/freespace"
DIAGNOSTICS_TOPIC = "/navseg/diagnostics"  # diagnostic_msgs/msg/DiagnosticArray: the frame's confidence
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
OUTPUT_STORE = "ROS2_JAZZY"  # the message definitions (and type hashes) the output bag declares
BAG_SUFFIXES = (".bag", ".mcap", ".db3")  # ROS 1 bag, ROS 2 storage files; a ROS 2 bag folder too
EXTRA_HINT = "install the ROS extra: pip install 'navseg-keras[ros]'"


class BagError(UserError):
    """A bag, topic or output that cannot be used; the message names it."""


def _rosbags():
    try:
        import rosbags.highlevel
        import rosbags.image
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError as error:
        raise BagError(f"reading and writing ROS bags needs rosbags and rosbags-image ({error.name} is "
                       f"missing): {EXTRA_HINT}") from None
    return rosbags


def output_typestore():
    rosbags = _rosbags()
    return rosbags.typesys.get_typestore(getattr(rosbags.typesys.Stores, OUTPUT_STORE))


def open_bag(path):
    """An opened ``rosbags.highlevel.AnyReader`` for a ROS 1 ``.bag``, a ROS 2 bag folder or a ROS 2
    storage file (``.mcap``, ``.db3``); close it when done (contextlib.closing)."""
    rosbags = _rosbags()
    path = Path(path)
    if not path.exists():
        raise BagError(f"--input {path}: no such file or folder")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise BagError(f"--input {path}: a folder without metadata.yaml is not a ROS 2 bag (give the bag's "
                       "folder, a .mcap or .db3 file, or a ROS 1 .bag)")
    if path.is_file() and path.suffix not in BAG_SUFFIXES:
        raise BagError(f"--input {path}: expected a ROS 1 .bag, a ROS 2 bag folder, or a .mcap or .db3 file")
    reader = rosbags.highlevel.AnyReader([path], default_typestore=output_typestore())
    try:
        reader.open()
    except Exception as error:  # rosbags raises its own error per format (truncated, bad magic, bad index)
        raise BagError(f"--input {path}: not a readable bag ({type(error).__name__}: {error}); a file cut "
                       "short or still being recorded has no index yet") from None
    return reader


def image_topics(reader):
    """``{topic: (message type, message count)}`` of the bag's image topics."""
    topics = {}
    for connection in reader.connections:
        if connection.msgtype in IMAGE_TYPES:
            _, count = topics.get(connection.topic, (connection.msgtype, 0))
            topics[connection.topic] = (connection.msgtype, count + connection.msgcount)
    return topics


def image_connections(reader, topic, path):
    """The connections of ``topic``, refused with the bag's image topics listed when it holds no images."""
    found = [c for c in reader.connections if c.topic == topic]
    images = image_topics(reader)
    listed = ", ".join(f"{name} ({kind.rsplit('/', 1)[-1]}, {count})" for name, (kind, count) in images.items())
    listed = listed or "none"
    if not found:
        raise BagError(f"--topic {topic}: not in {path}; its image topics: {listed}")
    if any(c.msgtype not in IMAGE_TYPES for c in found):
        raise BagError(f"--topic {topic} holds {found[0].msgtype}, not sensor_msgs/msg/Image or CompressedImage; "
                       f"the bag's image topics: {listed}")
    return found


class FrameError(UserError):
    """One message that does not decode to an image (counted, named and skipped)."""


def decode_image(message, topic):
    """A BGR uint8 frame from a ``sensor_msgs/msg/Image`` or ``CompressedImage`` message.

    An encoding that rosbags-image cannot convert is a :class:`BagError` (every frame of the topic
    would fail); a message whose data does not decode is a :class:`FrameError`.
    """
    rosbags = _rosbags()
    if hasattr(message, "format"):  # CompressedImage: any format OpenCV decodes (jpeg, png)
        try:
            image = cv2.imdecode(np.frombuffer(message.data, np.uint8), cv2.IMREAD_COLOR) if len(message.data) else None
        except cv2.error:
            image = None
        if image is None:
            raise FrameError(f"{len(message.data)} bytes of {message.format!r} that do not decode")
        return image
    if not message.width or not message.height:
        raise FrameError(f"an empty {message.width}x{message.height} {message.encoding} image")
    try:
        image = rosbags.image.image_to_cvimage(message, "bgr8")
    except (rosbags.image.ImageFormatError, rosbags.image.ImageConversionError) as error:
        raise BagError(f"--topic {topic}: encoding {message.encoding!r} is not supported ({error}); "
                       "supported: bgr8, rgb8, bgra8, rgba8, mono8, mono16, 16-bit colour, yuv422 "
                       "(uyvy), yuv422_yuy2 (yuyv), nv12, nv21, bayer_*") from None
    except (TypeError, ValueError, cv2.error) as error:  # data shorter than height x step, a size OpenCV refuses
        raise FrameError(f"{message.width}x{message.height} {message.encoding} with {len(message.data)} "
                         f"bytes of data ({error})") from None
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    return np.ascontiguousarray(image)


def ros2_header(message, typestore):
    """The input message's header in the output's (ROS 2) type: a ROS 1 header loses only its seq."""
    header_type = typestore.types["std_msgs/msg/Header"]
    time_type = typestore.types["builtin_interfaces/msg/Time"]
    stamp = message.header.stamp
    return header_type(stamp=time_type(sec=int(stamp.sec), nanosec=int(stamp.nanosec)),
                       frame_id=message.header.frame_id)


def image_message(image, encoding, header, typestore):
    """A ``sensor_msgs/msg/Image`` holding a uint8 mono8 (H, W) or bgr8 (H, W, 3) array."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    height, width = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    return typestore.types["sensor_msgs/msg/Image"](
        header=header, height=height, width=width, encoding=encoding, is_bigendian=0, step=width * channels,
        data=image.reshape(-1))


def boundary_message(boundary, header, typestore):
    """The free-space boundary as ``geometry_msgs/msg/PolygonStamped`` in pixels, x = column, y = row:
    the vertices of :func:`boundary_vertices`, left to right."""
    point = typestore.types["geometry_msgs/msg/Point32"]
    polygon = typestore.types["geometry_msgs/msg/Polygon"](
        points=[point(x=float(column), y=float(boundary[column]), z=0.0) for column in boundary_vertices(boundary)])
    return typestore.types["geometry_msgs/msg/PolygonStamped"](header=header, polygon=polygon)


def diagnostics_message(confidence, ground_fraction, header, typestore, unsure_below=None):
    """The frame's confidence as ``diagnostic_msgs/msg/DiagnosticArray`` (what rqt_robot_monitor and
    Foxglove's diagnostics panels read): one status, WARN when the confidence is below ``unsure_below``,
    with the confidence and the ground's share as values."""
    types = typestore.types
    status_type, value_type = types["diagnostic_msgs/msg/DiagnosticStatus"], types["diagnostic_msgs/msg/KeyValue"]
    unsure = unsure_below is not None and confidence < unsure_below
    status = status_type(level=status_type.WARN if unsure else status_type.OK, name="navseg: segmentation",
                         message=("unsure: " if unsure else "") + f"confidence {confidence:.3f}",
                         hardware_id=header.frame_id,
                         values=[value_type(key="confidence", value=f"{confidence:.4f}"),
                                 value_type(key="ground_fraction", value=f"{ground_fraction:.4f}")])
    return types[DIAGNOSTICS_TYPE](header=header, status=[status])


@dataclass(frozen=True)
class OutputTopic:
    """One topic of the output bag; ``msgdef`` and ``digest`` pass a copied topic's definition through."""

    topic: str
    msgtype: str
    msgdef: str | None = None
    digest: str | None = None


class SegmentedBagWriter:
    """A ROS 2 bag (MCAP) written as a series of complete MCAP files, one per segment.

    ``write(topic, timestamp_ns, data)`` takes CDR bytes; ``end_segment()`` closes the current file,
    moves it into the bag and rewrites metadata.yaml (atomically), so the bag on disk is always
    readable and holds every finished segment. ``close()`` ends the last segment. The MCAP files
    are written by foxglove-sdk's native writer: rosbags' pure-Python one copies each message
    several times while holding the GIL, which the model's thread needs.
    """

    def __init__(self, path, topics, typestore):
        self.path = Path(path)
        self.topics = list(topics)
        self.segments = []  # the rosbag2 file information of each finished segment, with its topic counts
        self.writer = self.channels = self.context = None
        self.partial = self.path / ".partial.mcap"  # the segment in progress: lost to a SIGKILL, nothing else
        self._foxglove = _foxglove_mcap()
        self._schemas = {}
        for topic in self.topics:
            msgdef = topic.msgdef if topic.msgdef is not None else typestore.generate_msgdef(topic.msgtype,
                                                                                            ros_version=2)[0]
            self._schemas[topic.topic] = (msgdef, topic.digest or typestore.hash_rihs01(topic.msgtype))
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            raise BagError(f"--output {self.path} exists; remove it or choose another folder "
                           "(a bag is never overwritten)") from None
        except OSError as error:
            raise BagError(f"--output {self.path}: cannot create it ({error.strerror or error})") from None
        self._write_metadata()  # an empty bag that reads, before the first message

    def _open_segment(self):
        foxglove, mcap = self._foxglove
        self.partial.unlink(missing_ok=True)
        self.context = context = foxglove.Context()  # held: a context that is collected closes its channels
        self.writer = foxglove.open_mcap(str(self.partial), context=context,
                                         writer_options=mcap.MCAPWriteOptions(compression=None, profile="ros2"))
        self.channels = {}
        for topic in self.topics:
            msgdef, digest = self._schemas[topic.topic]
            schema = foxglove.Schema(name=topic.msgtype, encoding="ros2msg", data=msgdef.encode())
            self.channels[topic.topic] = foxglove.Channel(
                topic.topic, schema=schema, message_encoding="cdr", context=context,
                metadata={"offered_qos_profiles": "[]", "topic_type_hash": digest})
        self.counts = {topic.topic: 0 for topic in self.topics}
        self.first = self.last = None

    def write(self, topic, timestamp, data):
        if self.writer is None:
            self._open_segment()
        timestamp = int(timestamp)
        self.channels[topic].log(bytes(data), log_time=timestamp)
        self.counts[topic] += 1
        self.first = timestamp if self.first is None else min(self.first, timestamp)
        self.last = timestamp if self.last is None else max(self.last, timestamp)

    def end_segment(self):
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None
        name = f"{self.path.name}_{len(self.segments)}.mcap"
        os.replace(self.partial, self.path / name)
        self.segments.append({"path": name, "start": self.first or 0, "end": self.last or 0,
                              "counts": dict(self.counts)})
        self._write_metadata()

    def _write_metadata(self):
        from io import StringIO

        from ruamel.yaml import YAML  # rosbags' own YAML library: the metadata reads back as it wrote it

        from navseg_keras.lite.core.outputs import write_text_atomic

        stream = StringIO()
        yaml = YAML(typ="safe")
        yaml.default_flow_style = False
        yaml.dump({"rosbag2_bagfile_information": bag_metadata(self.segments, self.topics, self._schemas)}, stream)
        write_text_atomic(self.path / "metadata.yaml", stream.getvalue())

    def close(self):
        self.end_segment()

    def abort(self):
        """Drops the segment in progress (on an error); the finished segments stay readable."""
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - the segment is dropped either way
                pass
            self.writer = None
        self.partial.unlink(missing_ok=True)


def _foxglove_mcap():
    try:
        import foxglove
        import foxglove.mcap
    except ImportError:
        raise BagError(f"writing ROS 2 bags needs foxglove-sdk (its MCAP writer): {EXTRA_HINT}") from None
    return foxglove, foxglove.mcap


def bag_metadata(segments, topics, schemas):
    """The rosbag2 metadata (version 9) of a bag made of ``segments`` (path, start, end, counts each)."""
    counts = {topic.topic: sum(segment["counts"].get(topic.topic, 0) for segment in segments) for topic in topics}
    files = [{"path": s["path"], "starting_time": {"nanoseconds_since_epoch": s["start"]},
              "duration": {"nanoseconds": s["end"] - s["start"]}, "message_count": sum(s["counts"].values())}
             for s in segments]
    written = [s for s in segments if sum(s["counts"].values())]
    start = min((s["start"] for s in written), default=0)
    end = max((s["end"] for s in written), default=0)
    return {
        "version": 9, "storage_identifier": "mcap",
        "relative_file_paths": [s["path"] for s in segments],
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(counts.values()),
        "topics_with_message_count": [
            {"topic_metadata": {"name": topic.topic, "type": topic.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": [], "type_description_hash": schemas[topic.topic][1]},
             "message_count": counts[topic.topic]} for topic in topics],
        "compression_format": "", "compression_mode": "", "files": files, "custom_data": {},
        "ros_distro": "rosbags",
    }


BAG_FORMATS = ("mcap", "sqlite3", "ros1")
ENCODINGS = ("bgr8", "rgb8", "mono8", "yuv422", "jpeg")  # what write_image_bag can write


def _encoded(frame_bgr, encoding):
    """``(data, ros encoding)`` of a BGR frame: raw pixels, or JPEG bytes for a CompressedImage."""
    if encoding == "jpeg":
        ok, data = cv2.imencode(".jpg", frame_bgr)
        return data.reshape(-1), "jpeg"
    if encoding == "bgr8":
        return frame_bgr, encoding
    if encoding == "rgb8":
        return frame_bgr[..., ::-1], encoding
    if encoding == "mono8":
        return cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY), encoding
    if encoding == "yuv422":  # UYVY, as ROS cameras deliver it: U Y0 V Y1 per two pixels
        # OpenCV converts to planar I420 only, in the coefficients its UYVY decoder inverts; even sizes
        height, width = (frame_bgr.shape[0] // 2) * 2, (frame_bgr.shape[1] // 2) * 2
        i420 = cv2.cvtColor(np.ascontiguousarray(frame_bgr[:height, :width]), cv2.COLOR_BGR2YUV_I420)
        u = np.repeat(i420[height:height + height // 4].reshape(height // 2, width // 2), 2, axis=0)
        v = np.repeat(i420[height + height // 4:].reshape(height // 2, width // 2), 2, axis=0)
        uyvy = np.empty((height, width, 2), np.uint8)
        uyvy[..., 1] = i420[:height]
        uyvy[:, 0::2, 0], uyvy[:, 1::2, 0] = u, v
        return uyvy, encoding
    raise BagError(f"encoding {encoding!r}: write_image_bag writes {', '.join(ENCODINGS)}")


def write_image_bag(path, frames, topic="/camera/image_raw", bag_format="mcap", encoding="bgr8", fps=10.0,
                    frame_id="camera", start_ns=1_700_000_000_000_000_000):
    """Writes BGR frames (an iterable of uint8 (H, W, 3) arrays) as an image topic of a new bag.

    ``bag_format``: ``mcap`` or ``sqlite3`` (a ROS 2 bag folder) or ``ros1`` (a ``.bag`` file);
    ``encoding``: a ``sensor_msgs/msg/Image`` encoding of :data:`ENCODINGS`, or ``jpeg`` for a
    ``CompressedImage``. Stamps start at ``start_ns`` and step by 1/``fps``. Returns the count.
    For demos and tests: a video becomes a bag that navseg-bag reads as a robot's recording.
    """
    rosbags = _rosbags()
    if bag_format not in BAG_FORMATS:
        raise BagError(f"bag format {bag_format!r}: expected one of {', '.join(BAG_FORMATS)}")
    ros1 = bag_format == "ros1"
    store = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS1_NOETIC if ros1 else
                                          getattr(rosbags.typesys.Stores, OUTPUT_STORE))
    msgtype = "sensor_msgs/msg/CompressedImage" if encoding == "jpeg" else "sensor_msgs/msg/Image"
    if ros1:
        import rosbags.rosbag1

        writer = rosbags.rosbag1.Writer(path)
    else:
        plugin = getattr(rosbags.rosbag2.StoragePlugin, bag_format.upper())
        writer = rosbags.rosbag2.Writer(path, version=9, storage_plugin=plugin)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    count = 0
    with writer:
        connection = writer.add_connection(topic, msgtype, typestore=store)
        for count, frame in enumerate(frames, 1):
            stamp_ns = start_ns + int(round((count - 1) * 1e9 / fps))
            time_msg = store.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
            header_type = store.types["std_msgs/msg/Header"]
            header = (header_type(seq=count - 1, stamp=time_msg, frame_id=frame_id) if ros1 else
                      header_type(stamp=time_msg, frame_id=frame_id))
            data, ros_encoding = _encoded(np.asarray(frame, np.uint8), encoding)
            if encoding == "jpeg":
                message = store.types[msgtype](header=header, format="jpeg", data=data)
            else:
                data = np.ascontiguousarray(data)
                message = store.types[msgtype](header=header, height=data.shape[0], width=data.shape[1],
                                               encoding=ros_encoding, is_bigendian=0, step=data.strides[0],
                                               data=data.reshape(-1))
            writer.write(connection, stamp_ns, serialize(message, msgtype))
    return count
