"""Real-time ground segmentation on a video stream, with overlay and free-space output.

SOURCE is a video file, a stream URL (``rtsp://``, ``http://`` MJPEG), a camera index (``0``), an
image folder or a glob (``'frames/*.png'``). It runs on the frame pipeline of
:mod:`navseg_keras.lite.video.engine`: decoding and resizing in a reader thread, the model and the
post-processing at the model's resolution in the caller's thread, each output in its own thread
behind a bounded queue. With ``realtime`` only the newest frame waits for the model (an older one
is dropped and counted) rather than falling behind a live source. Bad frames
(undecodable video frames, unreadable files, empty or wrongly shaped arrays) are counted, named
and skipped.

A source that stops delivering (a camera unplugged, a stream gone, a file that ends before the
frame count its header announces) is reported in one line; without :class:`Reconnect` the stream
ends there with its outputs closed, with it the source is reopened with growing waits and the
stream resumes when it returns, the gap counted in seconds and frames. Memory stays bounded
however long the stream runs: the statistics keep running sums and the last
:data:`SAMPLES_KEPT` samples, not every frame's.

Outputs are kill-safe: the overlay video is Matroska (a killed stream leaves a playable file of
what was written; an MP4 without its closing index is not playable), each free-space line is
flushed as it is written, and each mask is its own PNG. An output that cannot be written stops
the stream with an error naming it; what was written before is kept.

The command-line entry point is ``python -m navseg_keras.stream``.
"""

import collections
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.outputs import OutputError, check_output_dir, check_output_file
from navseg_keras.lite.masks.overlay import draw_overlay
from navseg_keras.lite.scan.grid import with_inset
from navseg_keras.lite.video.engine import Engine
from navseg_keras.lite.video.frames import PostProcess
from navseg_keras.lite.video.sinks import (
    VIDEO_CODECS,
    VIDEO_SUFFIXES,
    JsonLinesSink,
    MasksSink,
    VideoSink,
    freespace_line,
    scan_line,
)
from navseg_keras.lite.video.sources import (  # noqa: F401  (the stream's sources, re-exported for its callers)
    Frame,
    Reconnect,
    SourceEvent,
    StreamError,
    open_source,
)

STAGES = ("decode", "preprocess", "inference", "postprocess")
MAX_NAMED = 20  # bad frames and source events named in the summary
SAMPLES_KEPT = 10_000  # per statistic: the window its percentiles are taken over


class RecentSamples:
    """A running count and mean of every sample, and the last ``keep`` samples for percentiles:
    bounded memory however long the stream runs. Safe to read from another thread."""

    def __init__(self, keep=SAMPLES_KEPT):
        self._recent = collections.deque(maxlen=keep)
        self._lock = threading.Lock()
        self.count, self.total = 0, 0.0

    def add(self, value):
        with self._lock:
            self._recent.append(value)
            self.count += 1
            self.total += value

    def mean(self):
        return self.total / self.count if self.count else None

    def recent(self, newest=None):
        """The kept samples, oldest first; with ``newest``, only the last ``newest`` of them."""
        with self._lock:
            values = list(self._recent)
        return values if newest is None else values[len(values) - min(newest, len(values)):]

    def percentile(self, q):
        values = self.recent()
        return float(np.percentile(values, q)) if values else None


@dataclass
class StreamStats:
    frames_read: int = 0
    frames_processed: int = 0
    bad_frames: int = 0
    bad_frame_names: list = field(default_factory=list)  # "name: reason", the first MAX_NAMED
    dropped_frames: int = 0
    frames_written: int = 0
    frames_resized: int = 0  # overlay frames of another size than the first, resized to it in the video
    stage_ms: dict = field(default_factory=lambda: {s: RecentSamples() for s in STAGES})
    latency_ms: RecentSamples = field(default_factory=RecentSamples)  # frame delivered -> mask ready
    started: float = field(default_factory=time.perf_counter)
    first_frame_s: float | None = None
    flicker: RecentSamples = field(default_factory=lambda: RecentSamples(keep=1))
    confidence: RecentSamples = field(default_factory=RecentSamples)  # per frame, navseg_keras.lite.masks.confidence
    unsure_below: float | None = None  # frames whose confidence is below this are counted
    unsure_frames: int = 0
    interrupted: bool = False
    source_outages: int = 0
    source_gap_seconds: float = 0.0
    source_gap_frames: int = 0
    source_events: list = field(default_factory=list)  # the first MAX_NAMED messages
    source_stopped: str | None = None  # why the source ended early, when it did and did not return
    sinks: dict = field(default_factory=dict)  # per sink: frames written, dropped, ms a frame (its own thread)

    def add_result(self, result, now):
        """Counts one segmented frame (the engine calls it once the sinks have it)."""
        self.confidence.add(result.confidence)
        if self.unsure_below is not None and result.confidence < self.unsure_below:
            self.unsure_frames += 1
        self.frames_processed += 1
        if self.first_frame_s is None:
            self.first_frame_s = now - self.started

    def count_bad(self, frame):
        self.bad_frames += 1
        if len(self.bad_frame_names) < MAX_NAMED:
            self.bad_frame_names.append(f"{frame.name}: {frame.reason}")

    def record(self, event):
        if len(self.source_events) < MAX_NAMED:
            self.source_events.append(event.message)
        if event.kind == "lost":
            self.source_outages += 1
            self.source_stopped = event.message
        elif event.kind == "back":
            self.source_stopped = None
            self.source_gap_seconds += event.seconds
            self.source_gap_frames += event.frames or 0
        else:
            self.source_stopped = event.message

    def summary(self):
        elapsed = time.perf_counter() - self.started
        stages = {s: {"mean_ms": _rounded(v.mean()), "p90_ms": _rounded(v.percentile(90))}
                  for s, v in self.stage_ms.items()}
        return {
            "frames_read": self.frames_read, "frames_processed": self.frames_processed,
            "frames_written": self.frames_written,
            "frames_resized": self.frames_resized,
            "bad_frames_skipped": self.bad_frames, "bad_frames": list(self.bad_frame_names),
            "frames_dropped": self.dropped_frames, "stages": stages,
            "end_to_end_fps": round(self.frames_processed / elapsed, 2) if elapsed > 0 else 0.0,
            "model_only_fps": round(1000.0 / stages["inference"]["mean_ms"], 2)
            if stages["inference"]["mean_ms"] else None,
            "seconds_to_first_frame": None if self.first_frame_s is None else round(self.first_frame_s, 3),
            "mean_flicker": _rounded(self.flicker.mean(), 5),
            "confidence": {"mean": _rounded(self.confidence.mean(), 4), "p10": _rounded(self.confidence.percentile(10), 4),
                           "min": _rounded(min(self.confidence.recent(), default=None), 4),
                           "unsure_below": self.unsure_below, "unsure_frames": self.unsure_frames,
                           "unsure_share": round(self.unsure_frames / self.frames_processed, 4)
                           if self.unsure_below is not None and self.frames_processed else None},
            "latency_ms": {"p50": _rounded(self.latency_ms.percentile(50)),
                           "p99": _rounded(self.latency_ms.percentile(99))},
            "interrupted": self.interrupted,
            "source_outages": self.source_outages,
            "source_gap_seconds": round(self.source_gap_seconds, 3),
            "source_gap_frames": self.source_gap_frames,
            "source_events": list(self.source_events),
            "source_stopped": self.source_stopped,
            "sinks": dict(self.sinks),
        }


def _rounded(value, digits=3):
    return None if value is None else round(float(value), digits)


def format_summary(summary):
    lines = [f"frames read {summary['frames_read']}, processed {summary['frames_processed']}, "
             f"written {summary['frames_written']}, bad skipped {summary['bad_frames_skipped']}, "
             f"dropped {summary['frames_dropped']}"
             + (f", resized to the first frame's size {summary['frames_resized']}" if summary.get("frames_resized") else "")]
    for name in summary["bad_frames"]:
        lines.append(f"  skipped {name}")
    if summary["bad_frames_skipped"] > len(summary["bad_frames"]):
        lines.append(f"  ... and {summary['bad_frames_skipped'] - len(summary['bad_frames'])} more")
    if summary.get("source_outages"):
        lines.append(f"  source stopped {summary['source_outages']} time(s), gone {summary['source_gap_seconds']} s "
                     f"in all, {summary['source_gap_frames']} frames missed")
    for stage, values in summary["stages"].items():
        if values["mean_ms"] is not None:
            lines.append(f"  {stage:<12} mean {values['mean_ms']:8.2f} ms   p90 {values['p90_ms']:8.2f} ms")
    for name, sink in summary.get("sinks", {}).items():
        if sink["ms_per_frame"] is not None:
            lines.append(f"  {'out: ' + name:<12} mean {sink['ms_per_frame']:8.2f} ms   (own thread; "
                         f"{sink['written']} written, {sink['dropped']} dropped)")
    lines.append(f"end-to-end {summary['end_to_end_fps']} fps; model only {summary['model_only_fps']} fps; "
                 f"first frame after {summary['seconds_to_first_frame']} s; mean flicker {summary['mean_flicker']}")
    confidence = summary.get("confidence") or {}
    if confidence.get("mean") is not None:
        lines.append(f"confidence mean {confidence['mean']}, p10 {confidence['p10']}, min {confidence['min']}"
                     + (f"; below {confidence['unsure_below']} in {confidence['unsure_frames']} frames "
                        f"({100 * confidence['unsure_share']:.1f}% of the time)" if confidence["unsure_below"] is not None
                        else ""))
    return "\n".join(lines)


def check_outputs(output=None, masks_dir=None, freespace=None, scan=None):
    """Refuses, before any frame is read, outputs that cannot be written (naming the path and the fix)."""
    if output is not None:
        output = Path(output)
        if output.suffix.lower() not in VIDEO_SUFFIXES:
            raise StreamError(f"--output {output}: write Matroska ({output.with_suffix('.mkv')}) or AVI; an "
                              f"{output.suffix or 'unsuffixed'} file is unplayable if the stream is killed before "
                              "it closes (convert afterwards, e.g. ffmpeg -i out.mkv -c copy out.mp4)")
    try:
        if output is not None:
            check_output_file(output, "--output")
        if freespace is not None:
            check_output_file(freespace, "--freespace")
        if scan is not None:
            check_output_file(scan, "--scan")
        if masks_dir is not None:
            check_output_dir(masks_dir, "--masks")
    except OutputError as error:
        raise StreamError(str(error)) from None
    if masks_dir is not None:
        earlier = sorted(p.name for p in Path(masks_dir).glob("[0-9]*.png"))
        if earlier:  # its numbered files would mix with this run's: refuse rather than blend two runs
            raise StreamError(f"--masks {masks_dir}: holds {len(earlier)} masks of an earlier run ({earlier[0]}, ...); "
                              "empty the folder or choose another one")


def run_stream(predictor, source, output=None, masks_dir=None, freespace=None, smooth=None, realtime=False,
               show=False, max_frames=None, queue_size=4, on_frame=None, reconnect=None, on_event=None, stats=None,
               scanner=None, scan=None, temperature=1.0, unsure_below=None, video_size=None, video_codec="mp4v",
               sinks=()):
    """Segments every frame of ``source`` with ``predictor`` (a :class:`~navseg_keras.lite.runtime.predictor.Predictor`)
    on the frame pipeline (:mod:`navseg_keras.lite.video.engine`).

    Returns the summary dict (see :class:`StreamStats`). Raises :class:`StreamError` for a source
    or output that cannot be used (before the first frame), when writing an output fails, or when
    the source stopped delivering and did not return (its ``summary`` holds what was done; the
    outputs are closed and hold every frame before it). ``reconnect`` (a :class:`Reconnect`)
    waits for a stopped source; ``on_event(message)`` hears each source event as it happens;
    ``stats`` (a :class:`StreamStats`) lets a caller watch the counts while the stream runs.
    ``scanner`` (a :class:`~navseg_keras.lite.scan.GroundScanner`) puts each frame's boundary on the
    ground plane: its scan is written to ``scan`` (JSON lines), its grid drawn into the overlay video's
    corner, and both handed to ``on_frame(index, frame_bgr, prediction, boundary, ground=...)`` as
    the keyword ``ground`` (a :class:`~navseg_keras.lite.scan.GroundView`; not passed without a scanner).
    ``on_frame`` runs in the model's thread: its ``prediction`` makes the frame-sized mask only when
    read, so a listener should hand it to its own thread (as the ROS 2 and Foxglove outputs do).
    Each frame's confidence (:func:`~navseg_keras.lite.masks.confidence.column_confidence` of the boundary,
    at ``temperature``) goes into its free-space line and the summary, which counts the frames below
    ``unsure_below``. The overlay video is drawn at ``video_size`` (None: the frame's; ``"model"``;
    or (height, width)) with ``video_codec`` (:data:`~navseg_keras.lite.video.sinks.VIDEO_CODECS`);
    ``sinks`` adds :class:`~navseg_keras.lite.video.engine.Sink` objects of the caller's.
    """
    if smooth is not None and not 0.0 <= smooth < 1.0:
        raise StreamError(f"--smooth {smooth}: expected ALPHA in [0, 1)")
    if max_frames is not None and max_frames < 1:
        raise StreamError(f"--max-frames {max_frames}: give at least 1 (leave it out for every frame)")
    if not temperature > 0 or (unsure_below is not None and not 0 < unsure_below <= 1):
        raise StreamError(f"--temperature {temperature} must be above 0 and --unsure-below {unsure_below} in (0, 1]")
    if scan is not None and scanner is None:
        raise StreamError("--scan needs --camera: the camera's calibration and mount put the boundary in metres")
    if video_codec not in VIDEO_CODECS:
        raise StreamError(f"--video-codec {video_codec}: expected one of {', '.join(VIDEO_CODECS)}")
    check_outputs(output, masks_dir, freespace, scan)
    stats = StreamStats() if stats is None else stats
    stats.unsure_below = unsure_below
    engine_sinks = []
    try:
        if scan is not None:
            engine_sinks.append(JsonLinesSink(scan, "scan", scan_line))
        if freespace is not None:
            engine_sinks.append(JsonLinesSink(freespace, "freespace", freespace_line))
        if masks_dir is not None:
            engine_sinks.append(MasksSink(masks_dir))
        if output is not None:
            engine_sinks.append(VideoSink(output, size=video_size, codec=video_codec))
    except OSError as error:
        for sink in engine_sinks:
            sink.close()
        raise StreamError(f"cannot open an output: {error}") from None
    engine = Engine(predictor, engine_sinks + list(sinks), stats, realtime, queue_size, on_event=on_event)
    frames = open_source(source, reconnect, engine.stop)

    def on_result(result):
        if on_frame is not None:
            # the ground view only with a camera: callbacks written for four arguments keep working
            on_frame(result.index, result.frame_bgr, result.prediction(), result.boundary,
                     **({} if result.ground is None else {"ground": result.ground}))
        if show:
            drawn = draw_overlay(result.frame_bgr, result.mask(), result.boundary, result.fps_now)
            _show(with_inset(drawn, result.ground.occupancy) if result.ground is not None else drawn)

    engine.run(frames, PostProcess(smooth, temperature, scanner), max_frames,
               on_result if on_frame is not None or show else None)
    video = next((s for s in engine_sinks if isinstance(s, VideoSink)), None)
    stats.frames_resized = video.resized if video is not None else 0
    written = [w.written for w in engine.workers[:len(engine_sinks)]]
    stats.frames_written = min(written) if written else 0
    if engine.failure is not None:
        raise StreamError(engine.failure, stats.summary())
    if stats.source_stopped is not None and not stats.interrupted and (
            max_frames is None or stats.frames_processed < max_frames):
        raise StreamError(stats.source_stopped, stats.summary())
    if stats.frames_read == 0 and not stats.interrupted:
        raise StreamError(f"--source {source}: yielded no frames (an empty video, folder or glob, or a camera "
                          "that delivered nothing); check the source")
    if stats.frames_processed == 0 and not stats.interrupted:
        raise StreamError(f"--source {source}: none of its {stats.frames_read} frames decoded (the first: "
                          f"{stats.bad_frame_names[0] if stats.bad_frame_names else 'unknown'}); nothing was segmented",
                          stats.summary())
    return stats.summary()


def _show(image):
    try:
        cv2.imshow("navseg", image)
        if cv2.waitKey(1) & 0xFF in (27, ord("q")):
            raise KeyboardInterrupt
    except cv2.error:
        raise StreamError("--show needs an OpenCV build with a GUI (opencv-python, not the headless "
                          "wheel) and a display; use --output instead") from None
