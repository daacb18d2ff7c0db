"""Segments one image topic of a ROS bag into a new ROS 2 bag: the engine of ``navseg-bag``.

Messages stream through in the bag's time order, one at a time (memory stays bounded whatever the
bag's length), on the frame pipeline of :mod:`navseg_keras.lite.video.engine`: reading and decoding in its
reader thread, the model in the caller's, encoding and writing in the bag sink's thread. The output
is a :class:`~navseg_keras.lite.ros.rosbag.SegmentedBagWriter`, readable at any point. A frame that
does not decode is counted, named and skipped.
"""

import time

from navseg_keras.lite.core.outputs import describe_write_error
from navseg_keras.lite.ros.rosbag import (
    BOUNDARY_TOPIC,
    DIAGNOSTICS_TOPIC,
    DIAGNOSTICS_TYPE,
    MASK_TOPIC,
    OVERLAY_TOPIC,
    BagError,
    FrameError,
    OutputTopic,
    SegmentedBagWriter,
    decode_image,
    image_connections,
    open_bag,
    output_typestore,
    ros2_header,
)
from navseg_keras.lite.ros.topics import frame_messages
from navseg_keras.lite.scan.messages import GRID_TOPIC, GRID_TYPE, SCAN_TOPIC, SCAN_TYPE
from navseg_keras.lite.video.engine import Engine, Passthrough, Sink
from navseg_keras.lite.video.frames import PostProcess
from navseg_keras.lite.video.runner import StreamStats
from navseg_keras.lite.video.sources import Frame

IMAGE = "sensor_msgs/msg/Image"
POLYGON = "geometry_msgs/msg/PolygonStamped"


class BagStats(StreamStats):
    """The stream's counts plus what a bag adds: messages copied, topics left out, reading time."""

    def __init__(self):
        super().__init__()
        self.copied, self.skipped_topics, self.read_s = 0, [], 0.0
        self.failure = None  # an error reading the bag, raised once the run has stopped

    def summary(self):
        elapsed = time.perf_counter() - self.started
        stages = self.stage_ms
        model_s = (stages["inference"].total + stages["postprocess"].total) / 1000
        segmented = self.frames_processed
        writer = self.sinks.get("bag", {})
        io_s = self.read_s + (writer.get("ms_per_frame") or 0) * writer.get("written", 0) / 1000
        return {"frames": self.frames_read, "segmented": segmented, "bad_frames": self.bad_frames,
                "bad_named": list(self.bad_frame_names), "copied_messages": self.copied,
                "skipped_topics": self.skipped_topics,
                "seconds": round(elapsed, 3), "fps": round(segmented / elapsed, 2) if elapsed else 0.0,
                # the share of the run's time beyond the model's thread: what bag I/O costs at model speed
                "bag_io_share": round(max(0.0, 1 - model_s / elapsed), 4) if elapsed else 0.0,
                "segment_ms_per_frame": round(1000 * model_s / segmented, 2) if segmented else None,
                "io_ms_per_frame": round(1000 * io_s / segmented, 2) if segmented else None,
                "interrupted": self.interrupted}


def format_summary(summary):
    lines = [f"frames {summary['frames']}, segmented {summary['segmented']}, bad {summary['bad_frames']}, "
             f"copied messages {summary['copied_messages']}; {summary['fps']} fps over {summary['seconds']} s"]
    if summary["segmented"]:
        lines.append(f"per frame: segmenting {summary['segment_ms_per_frame']} ms; bag I/O {summary['io_ms_per_frame']} ms "
                     f"in its own threads, {100 * summary['bag_io_share']:.1f}% of the run's time beyond segmenting")
    lines += [f"bad frame: {name}" for name in summary["bad_named"]]
    lines += [f"not copied: {name}" for name in summary["skipped_topics"]]
    if summary["interrupted"]:
        lines.append("interrupted: the output bag holds every frame segmented before it")
    return "\n".join(lines)


def _copied_topics(reader, connections, stats):
    """Output topics that pass the input's other topics through, in ROS 2 definitions."""
    topics, kept = {}, []
    for connection in connections:
        try:
            msgdef, _ = reader.typestore.generate_msgdef(connection.msgtype, ros_version=2)
            digest = reader.typestore.hash_rihs01(connection.msgtype)
        except Exception as error:  # noqa: BLE001 - a type the bag does not define: named and left out
            stats.skipped_topics.append(f"{connection.topic} ({connection.msgtype}: {error})")
            continue
        topics.setdefault(connection.topic, OutputTopic(connection.topic, connection.msgtype, msgdef, digest))
        kept.append(connection)
    return list(topics.values()), kept


def run_bag(predictor, input_path, topic, output, copy_all=False, segment_frames=50, max_frames=None,
            on_progress=None, stats=None, queue_size=4, on_frame=None, scanner=None, overlay=True):
    """Segments ``topic`` of the bag at ``input_path`` with ``predictor`` into the ROS 2 bag ``output``.

    Writes :data:`MASK_TOPIC` (at the input's size), :data:`OVERLAY_TOPIC` (unless ``overlay`` is
    False), :data:`BOUNDARY_TOPIC` and :data:`DIAGNOSTICS_TOPIC` with each input message's header
    and log time; ``copy_all`` passes every input topic through (the image topic too). Queues of
    ``queue_size`` keep memory bounded. ``on_progress(done, total)`` after each frame;
    ``on_frame(frame_bgr, mask, boundary, timestamp_ns, frame_id)`` hears each segmented frame
    (a live view), with the frame's ground
    view as a sixth argument when ``scanner`` (a :class:`~navseg_keras.lite.scan.GroundScanner`) adds
    /navseg/scan (LaserScan) and /navseg/grid (OccupancyGrid) in the camera's ground frame. Returns
    the summary dict; Ctrl-C ends the run with the output closed (``summary["interrupted"]``).
    """
    if segment_frames < 1:
        raise BagError(f"--segment-frames {segment_frames}: give at least 1")
    if max_frames is not None and max_frames < 1:
        raise BagError(f"--max-frames {max_frames}: give at least 1 (leave it out for every frame)")
    stats = BagStats() if stats is None else stats
    typestore = output_typestore()
    reader = open_bag(input_path)
    try:
        images = image_connections(reader, topic, input_path)
        total = sum(c.msgcount for c in images)
        if max_frames is not None:
            total = min(total, max_frames)
        topics = [OutputTopic(MASK_TOPIC, IMAGE), OutputTopic(BOUNDARY_TOPIC, POLYGON),
                  OutputTopic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE)]
        if overlay:
            topics.insert(1, OutputTopic(OVERLAY_TOPIC, IMAGE))
        if scanner is not None:
            topics += [OutputTopic(SCAN_TOPIC, SCAN_TYPE), OutputTopic(GRID_TOPIC, GRID_TYPE)]
        copied = []
        if copy_all:
            extra, copied = _copied_topics(reader, reader.connections, stats)
            topics += extra
        writer = SegmentedBagWriter(output, topics, typestore)
        sink = BagSink(writer, typestore, segment_frames, stats, overlay)
        engine = Engine(predictor, [sink], stats, queue_size=queue_size, sink_queue=queue_size)

        def on_result(result):
            if on_frame is not None:
                message, timestamp = result.frame.meta
                on_frame(result.frame_bgr, result.mask(), result.boundary, timestamp,
                         message.header.frame_id, *(() if result.ground is None else (result.ground,)))
            if on_progress is not None:
                on_progress(stats.frames_read, total)

        engine.run(_bag_frames(reader, images, copied, topic, max_frames, stats), PostProcess(scanner=scanner),
                   on_result=on_result)
        error = engine.workers[0].error or stats.failure
        if error is not None:
            writer.abort()
            if isinstance(error, OSError):  # a full disk, a folder gone: one line, the finished segments kept
                raise BagError(f"{describe_write_error(getattr(error, 'filename', None) or output, error)}; "
                               f"{output} holds every segment finished before it") from None
            raise error
        writer.close()
    finally:
        reader.close()
    if stats.frames_read and not stats.frames_processed and not stats.interrupted:
        raise BagError(f"--topic {topic}: none of its {stats.frames_read} frames decoded ({stats.bad_frame_names[0]})")
    return stats.summary()


def _bag_frames(reader, images, copied, topic, max_frames, stats):
    """The bag in time order: a :class:`Frame` for each image message (None where it does not decode,
    its message and log time as ``meta``), a :class:`Passthrough` for each message copied."""
    image_ids, copied_ids = {id(c) for c in images}, {id(c) for c in copied}
    connections = images + [c for c in copied if id(c) not in image_ids]
    frames = 0
    try:
        for connection, timestamp, raw in reader.messages(connections=connections):
            start = time.perf_counter()
            if id(connection) in copied_ids:
                data = raw if reader.is2 else reader.typestore.ros1_to_cdr(raw, connection.msgtype)
                stats.read_s += time.perf_counter() - start
                yield Passthrough((connection.topic, timestamp, data))
                start = time.perf_counter()
            if id(connection) not in image_ids:
                continue
            if max_frames is not None and frames >= max_frames:
                return
            frames += 1
            name = f"{topic} message {frames - 1} at {timestamp} ns"
            message = reader.deserialize(raw, connection.msgtype)
            try:
                frame_bgr = decode_image(message, topic)
            except FrameError as error:
                yield Frame(None, name, reason=str(error))
                continue
            stats.read_s += time.perf_counter() - start
            yield Frame(frame_bgr, name, timestamp / 1e9, meta=(message, timestamp))
    except Exception as error:  # noqa: BLE001 - a broken bag mid-way: the main thread raises it
        stats.failure = error


class BagSink(Sink):
    """Encodes each frame's topics (:func:`~navseg_keras.lite.ros.topics.frame_messages`) and writes
    them, and the copied messages, into the output bag, a segment every ``segment_frames`` frames."""

    name = "bag"

    def __init__(self, writer, typestore, segment_frames, stats, overlay=True):
        self.writer, self.typestore, self.segment_frames = writer, typestore, segment_frames
        self.stats, self.overlay, self.since_segment = stats, overlay, 0

    def passthrough(self, payload):
        name, timestamp, data = payload
        self.writer.write(name, timestamp, data)
        self.stats.copied += 1

    def write(self, result):
        message, timestamp = result.frame.meta
        header = ros2_header(message, self.typestore)
        for name, data in frame_messages(result.frame_bgr, result.mask(), result.boundary, header, self.typestore,
                                         result.confidence, result.ground, ground_fraction=result.ground_fraction,
                                         overlay=self.overlay):
            self.writer.write(name, timestamp, data)
        self.since_segment += 1
        if self.since_segment >= self.segment_frames:
            self.writer.end_segment()
            self.since_segment = 0
