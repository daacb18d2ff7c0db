"""The stream's file outputs as engine sinks: free-space lines, scan lines, mask PNGs, the overlay video.

Each runs in its own thread (navseg_keras.lite.video.engine.SinkWorker). All are kill-safe: every JSON
line is flushed as it is written, each mask is its own PNG, and the video is Matroska or AVI, which
stay playable when the writer is killed before it closes.
"""

import json
import time
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.masks.overlay import draw_overlay
from navseg_keras.lite.scan.grid import with_inset
from navseg_keras.lite.video.engine import Sink
from navseg_keras.lite.video.frames import column_map

VIDEO_SUFFIXES = (".mkv", ".avi")  # containers that stay playable when the writer is killed
# OpenCV's encoders that play in any player, cheapest first (bench/stream_fps.py --codecs measures them)
VIDEO_CODECS = {"mp4v": "mp4v", "mjpg": "MJPG", "xvid": "XVID"}


def scale_boundary(boundary, size, frame_size):
    """A frame's per-column boundary (int rows) for an image of ``size`` (height, width)."""
    height, width = size
    if (height, width) == tuple(frame_size):
        return boundary
    columns = column_map(len(boundary), width)
    return np.rint(boundary[columns] * (height / frame_size[0])).astype(np.int32)


def video_size(text):
    """``--video-size``: ``frame`` (None), ``model`` or ``WIDTHxHEIGHT``, as (height, width) or None."""
    if text in (None, "frame"):
        return None
    if text == "model":
        return "model"
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        width = height = 0
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ValueError(f"--video-size {text}: expected frame, model or WIDTHxHEIGHT (16 to 4096 each), e.g. 640x360")
    return height, width


class JsonLinesSink(Sink):
    """One JSON line a frame, flushed as written (a kill keeps every line before it)."""

    def __init__(self, path, name, line):
        self.name, self.line = name, line
        self.file = open(path, "w")  # an earlier run's file is replaced

    def write(self, result):
        self.file.write(json.dumps(self.line(result)) + "\n")
        self.file.flush()

    def close(self):
        self.file.close()


def freespace_line(result):
    return {"frame": result.index, "timestamp": result.timestamp, "boundary": result.boundary.tolist(),
            "ground_fraction": round(result.ground_fraction, 5), "confidence": round(result.confidence, 4)}


def scan_line(result):
    stamp = result.timestamp if result.timestamp is not None else time.time()
    return {"frame": result.index, **result.ground.scan.json_line(stamp)}


class MasksSink(Sink):
    """One mask PNG a frame at the frame's size (0 / 255), named by its index."""

    name = "masks"

    def __init__(self, folder):
        self.folder = Path(folder)

    def write(self, result):
        path = self.folder / f"{result.index:06d}.png"
        # OpenCV's default PNG settings: 1.3 ms a 960x540 mask; compression level 1 set explicitly took 8.4
        if not cv2.imwrite(str(path), result.mask() * 255):
            raise OSError(f"cannot write {path}")


class VideoSink(Sink):
    """The overlay video: ground, boundary, fps and the grid's inset, at ``size`` ((height, width);
    None: the first frame's size; ``"model"``: the model's input size, drawn on the model's input,
    the cheapest) with ``codec`` (a key of :data:`VIDEO_CODECS`). A frame of another size than the
    first is drawn at the first one's (OpenCV's writer drops it without a word otherwise), counted in
    ``resized``."""

    name = "video"

    def __init__(self, path, fps=25.0, size=None, codec="mp4v"):
        if codec not in VIDEO_CODECS:
            raise ValueError(f"--video-codec {codec}: expected one of {', '.join(VIDEO_CODECS)}")
        self.path, self.fps, self.size, self.codec = Path(path), fps, size, codec
        self.video, self.resized = None, 0

    def _drawn(self, result):
        if self.size == "model":
            image = cv2.cvtColor(result.model_rgb, cv2.COLOR_RGB2BGR)
            mask = result.model_mask.view(np.uint8)
        else:
            size = self.size or (self.video_size if self.video is not None else result.frame_size)
            if tuple(size) == result.frame_size:
                image = result.frame_bgr
            else:  # drawn at the video's size: a frame of another size than the first is counted
                image = cv2.resize(result.frame_bgr, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
                self.resized += self.size is None
            mask = result.mask(size)
        drawn = draw_overlay(image, mask, scale_boundary(result.boundary, image.shape[:2], result.frame_size),
                             result.fps_now)
        if result.ground is not None and result.ground.occupancy is not None:
            with_inset(drawn, result.ground.occupancy)
        return drawn

    def write(self, result):
        drawn = self._drawn(result)
        if self.video is None:
            height, width = drawn.shape[:2]
            self.video_size = (height, width)
            video = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*VIDEO_CODECS[self.codec]), self.fps,
                                    (width, height))
            if not video.isOpened():
                raise OSError(f"OpenCV cannot open {self.path} for writing with {self.codec}")
            self.video = video
        elif drawn.shape[:2] != self.video_size:  # the model's size changed: cannot happen within one stream
            drawn = cv2.resize(drawn, self.video_size[::-1], interpolation=cv2.INTER_AREA)
        self.video.write(drawn)

    def close(self):
        if self.video is not None:
            self.video.release()

