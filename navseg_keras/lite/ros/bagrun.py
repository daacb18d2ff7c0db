"""Segments one image topic of a ROS bag into a new ROS 2 bag: the engine of ``navseg-bag``.

Messages stream through in the bag's time order, one at a time (memory stays bounded whatever the
bag's length); the output is a :class:`~navseg_keras.lite.ros.rosbag.SegmentedBagWriter`, readable at
any point. A frame that does not decode is counted, named and skipped.
"""

import queue
import threading
import time
from dataclasses import dataclass, field

import cv2

from navseg_keras.lite.confidence import column_confidence
from navseg_keras.lite.freespace import freespace_boundary
from navseg_keras.lite.outputs import describe_write_error
from navseg_keras.lite.overlay import draw_overlay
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
    boundary_message,
    decode_image,
    diagnostics_message,
    image_connections,
    image_message,
    open_bag,
    output_typestore,
    ros2_header,
)
from navseg_keras.lite.scan.grid import with_inset
from navseg_keras.lite.scan.messages import GRID_TOPIC, GRID_TYPE, SCAN_TOPIC, SCAN_TYPE, ground_messages

MAX_NAMED = 20  # bad frames named in the summary
IMAGE = "sensor_msgs/msg/Image"
POLYGON = "geometry_msgs/msg/PolygonStamped"


@dataclass
class BagStats:
    frames: int = 0  # image messages of the topic read
    segmented: int = 0
    bad: int = 0
    bad_named: list = field(default_factory=list)
    copied: int = 0
    skipped_topics: list = field(default_factory=list)
    io_s: float = 0.0  # reading, decoding, encoding and writing messages (in their own threads)
    model_s: float = 0.0  # segmenting: the predictor, the free-space boundary and the overlay
    started: float = field(default_factory=time.perf_counter)
    interrupted: bool = False
    failure: BaseException | None = None  # the first error of the reader or writer thread

    def summary(self):
        elapsed = time.perf_counter() - self.started
        return {"frames": self.frames, "segmented": self.segmented, "bad_frames": self.bad,
                "bad_named": self.bad_named, "copied_messages": self.copied, "skipped_topics": self.skipped_topics,
                "seconds": round(elapsed, 3), "fps": round(self.segmented / elapsed, 2) if elapsed else 0.0,
                # the share of the run's time beyond segmenting: what bag I/O costs at model speed
                "bag_io_share": round(max(0.0, 1 - self.model_s / elapsed), 4) if elapsed else 0.0,
                "segment_ms_per_frame": round(1000 * self.model_s / self.segmented, 2) if self.segmented else None,
                "io_ms_per_frame": round(1000 * self.io_s / self.segmented, 2) if self.segmented else None,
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
            on_progress=None, stats=None, queue_size=4, on_frame=None, scanner=None):
    """Segments ``topic`` of the bag at ``input_path`` with ``predictor`` into the ROS 2 bag ``output``.

    Writes :data:`MASK_TOPIC`, :data:`OVERLAY_TOPIC` and :data:`BOUNDARY_TOPIC` with each input
    message's header and log time; ``copy_all`` passes every input topic through (the image topic
    too). Reading and decoding run in one thread, encoding and writing in another, so that bag I/O
    overlaps the model; queues of ``queue_size`` keep memory bounded. ``on_progress(done, total)``
    after each frame; ``on_frame(frame_bgr, mask, boundary, timestamp_ns, frame_id)`` hears each
    segmented frame (a live view), with the frame's ground view as a sixth argument when ``scanner``
    (a :class:`~navseg_keras.lite.scan.GroundScanner`) adds /navseg/scan (LaserScan) and /navseg/grid
    (OccupancyGrid) in the camera's ground frame. Returns the summary dict; Ctrl-C ends the run with
    the output closed (``summary["interrupted"]``).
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
        topics = [OutputTopic(MASK_TOPIC, IMAGE), OutputTopic(OVERLAY_TOPIC, IMAGE), OutputTopic(BOUNDARY_TOPIC, POLYGON),
                  OutputTopic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE)]
        if scanner is not None:
            topics += [OutputTopic(SCAN_TOPIC, SCAN_TYPE), OutputTopic(GRID_TOPIC, GRID_TYPE)]
        copied = []
        if copy_all:
            extra, copied = _copied_topics(reader, reader.connections, stats)
            topics += extra
        writer = SegmentedBagWriter(output, topics, typestore)
        decoded, encoded = queue.Queue(queue_size), queue.Queue(queue_size)
        stop = threading.Event()
        threads = [threading.Thread(target=_read, daemon=True, args=(reader, images, copied, topic, max_frames,
                                                                     decoded, stop, stats)),
                   threading.Thread(target=_write, daemon=True, args=(writer, typestore, segment_frames, encoded,
                                                                      stats))]
        for thread in threads:
            thread.start()
        try:
            _segment(predictor, decoded, encoded, total, on_progress, on_frame, stats, scanner)
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            stop.set()
            _drain(decoded)  # a reader blocked on a full queue sees the stop
            encoded.put(_END)
            threads[1].join()
            threads[0].join(timeout=5)
        failure = stats.failure
        if failure is not None:
            writer.abort()
            if isinstance(failure, OSError):  # a full disk, a folder gone: one line, the finished segments kept
                raise BagError(f"{describe_write_error(getattr(failure, 'filename', None) or output, failure)}; "
                               f"{output} holds every segment finished before it") from None
            raise failure
        writer.close()
    finally:
        reader.close()
    if stats.frames and not stats.segmented and not stats.interrupted:
        raise BagError(f"--topic {topic}: none of its {stats.frames} frames decoded ({stats.bad_named[0]})")
    return stats.summary()


_END = object()


def _drain(items):
    while True:
        try:
            items.get_nowait()
        except queue.Empty:
            return


def _put(items, item, stop):
    while not stop.is_set():
        try:
            items.put(item, timeout=0.1)
            return True
        except queue.Full:
            continue
    return False


def _read(reader, images, copied, topic, max_frames, decoded, stop, stats):
    """Reads the bag in time order: ``("frame", ...)`` for each decoded image, ``("copy", ...)`` for
    each message passed through; the first error stops the run (``stats.failure``)."""
    image_ids, copied_ids = {id(c) for c in images}, {id(c) for c in copied}
    connections = images + [c for c in copied if id(c) not in image_ids]
    try:
        for connection, timestamp, raw in reader.messages(connections=connections):
            if stop.is_set():
                break
            start = time.perf_counter()
            if id(connection) in copied_ids:
                data = raw if reader.is2 else reader.typestore.ros1_to_cdr(raw, connection.msgtype)
                stats.io_s += time.perf_counter() - start
                if not _put(decoded, ("copy", connection.topic, timestamp, data), stop):
                    break
                start = time.perf_counter()
            if id(connection) not in image_ids:
                continue
            if max_frames is not None and stats.frames >= max_frames:
                break
            stats.frames += 1
            message = reader.deserialize(raw, connection.msgtype)
            try:
                frame_bgr = decode_image(message, topic)
            except FrameError as error:
                stats.bad += 1
                if len(stats.bad_named) < MAX_NAMED:
                    stats.bad_named.append(f"{topic} message {stats.frames - 1} at {timestamp} ns: {error}")
                continue
            stats.io_s += time.perf_counter() - start
            if not _put(decoded, ("frame", timestamp, message, frame_bgr), stop):
                break
    except BaseException as error:  # noqa: BLE001 - handed to the main thread, which raises it
        stats.failure = error
    finally:
        _put(decoded, _END, stop) or decoded.put(_END)


def _segment(predictor, decoded, encoded, total, on_progress, on_frame, stats, scanner=None):
    while stats.failure is None:
        item = decoded.get()
        if item is _END:
            return
        if item[0] == "copy":
            encoded.put(item)
            continue
        _, timestamp, message, frame_bgr = item
        start = time.perf_counter()
        # cvtColor, not a [..., ::-1] view: resizing the reversed view cost 6 ms a 960x540 frame
        prediction = predictor.predict(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB))
        boundary = freespace_boundary(prediction.mask)
        confidence = float(column_confidence(prediction.ground_probability, boundary).mean())
        ground = (scanner.update(prediction.mask.shape, boundary, prediction.ground_probability)
                  if scanner is not None else None)
        overlay = draw_overlay(frame_bgr, prediction.mask, boundary)
        if ground is not None:
            with_inset(overlay, ground.occupancy)
        stats.model_s += time.perf_counter() - start
        encoded.put(("frame", timestamp, message, prediction.mask, overlay, boundary, ground, confidence))
        stats.segmented += 1
        if on_frame is not None:
            on_frame(frame_bgr, prediction.mask, boundary, timestamp, message.header.frame_id,
                     *(() if ground is None else (ground,)))
        if on_progress is not None:
            on_progress(stats.frames, total)


def _write(writer, typestore, segment_frames, encoded, stats):
    since_segment = 0
    while True:
        item = encoded.get()
        if item is _END:
            return
        if stats.failure is not None:
            continue  # drain: nothing more is written after a failure
        start = time.perf_counter()
        try:
            if item[0] == "copy":
                _, name, timestamp, data = item
                writer.write(name, timestamp, data)
                stats.copied += 1
            else:
                _, timestamp, message, mask, overlay, boundary, ground, confidence = item
                header = ros2_header(message, typestore)
                for name, out in ((MASK_TOPIC, image_message(mask, "mono8", header, typestore)),
                                  (OVERLAY_TOPIC, image_message(overlay, "bgr8", header, typestore)),
                                  (BOUNDARY_TOPIC, boundary_message(boundary, header, typestore)),
                                  (DIAGNOSTICS_TOPIC, diagnostics_message(confidence, float(mask.mean()), header,
                                                                          typestore)),
                                  *ground_messages(ground, header, typestore)):
                    writer.write(name, timestamp, typestore.serialize_cdr(out, out.__msgtype__))
                since_segment += 1
                if since_segment >= segment_frames:
                    writer.end_segment()
                    since_segment = 0
        except BaseException as error:  # noqa: BLE001 - a full disk, a bad message: the main thread raises it
            stats.failure = error
        stats.io_s += time.perf_counter() - start
