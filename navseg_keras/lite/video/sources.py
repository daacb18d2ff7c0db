"""Where a stream's frames come from: a video file, a stream URL, a camera, an image folder or glob,
or any iterable of frames; undecodable frames are yielded as bad frames, a source that stops
delivering as a :class:`SourceEvent`, reopened with growing waits under :class:`Reconnect`."""

import glob
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.datasets import IMAGE_SUFFIXES, read_bgr
from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.core.quiet import stderr_silenced

MAX_FAILED_READS = 25  # failed reads in a row after which a video source counts as stopped
URL_TIMEOUT_MS = 5000  # a stream URL that delivers nothing for this long counts as stopped


class StreamError(UserError):
    """A source or output that cannot be used; the message names it. ``summary`` holds the
    stream's summary when it stopped part-way (an output failed), else None."""

    def __init__(self, message, summary=None):
        super().__init__(message)
        self.summary = summary


@dataclass
class Frame:
    """One decoded frame (``image`` BGR uint8, or None when it could not be decoded) and its name."""

    image: np.ndarray | None
    name: str
    timestamp: float | None = None
    reason: str = ""
    meta: object = None  # what the source knows beyond the image (a bag's message and log time)


@dataclass
class SourceEvent:
    """What a source says between frames: ``kind`` ``"lost"`` (it stopped delivering), ``"back"``
    (it returned after ``seconds``, ``frames`` missed: exact for a file, estimated from the frame
    rate for a live source, None where unknown) or ``"gave_up"``; ``message`` is one line."""

    kind: str
    message: str
    seconds: float = 0.0
    frames: int | None = None


@dataclass
class Reconnect:
    """How a source that stops delivering is retried: reopened after ``first_wait`` seconds, then
    after waits doubling up to ``max_wait``, until it delivers again or, with ``give_up_after``,
    that many seconds have passed since it stopped."""

    give_up_after: float | None = None
    first_wait: float = 0.5
    max_wait: float = 8.0

    def __post_init__(self):
        if self.give_up_after is not None and not self.give_up_after > 0:
            raise StreamError(f"--reconnect-timeout {self.give_up_after}: give a number of seconds above 0 "
                              "(leave it out to retry until the source returns)")
        if not 0 < self.first_wait <= self.max_wait:
            raise StreamError(f"reconnect waits {self.first_wait} .. {self.max_wait} s: expected 0 < first <= max")


def _is_good_frame(frame):
    return (isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
            and frame.shape[0] > 0 and frame.shape[1] > 0 and frame.dtype == np.uint8)


def _describe_bad(frame):
    if not isinstance(frame, np.ndarray):
        return f"not an image array ({type(frame).__name__})"
    return f"array of shape {frame.shape} and dtype {frame.dtype} (expected (H, W, 3) uint8)"


def open_source(source, reconnect=None, stop=None):
    """An iterator of :class:`Frame` (and :class:`SourceEvent`) for ``source``; raises
    :class:`StreamError` for a source that cannot be opened, before any frame is read.

    ``source`` is a video path, a stream URL, a camera index, a folder of images, a glob, or any
    iterable of frames (numpy BGR arrays, used by the tests to inject bad frames, or :class:`Frame`
    objects, e.g. a live ROS 2 subscription). ``reconnect``
    (a :class:`Reconnect`) retries a video, URL or camera that stops delivering; ``stop`` (a
    ``threading.Event``) ends the retries early.
    """
    if not isinstance(source, (str, int, Path)):
        return (f if isinstance(f, (Frame, SourceEvent)) else
                Frame(f, f"frame {i}") if _is_good_frame(f) else Frame(None, f"frame {i}", reason=_describe_bad(f))
                for i, f in enumerate(source))
    text = str(source)
    if not text.strip():
        raise StreamError("--source is empty: give a video file, a stream URL, a camera index, an image folder or a glob")
    stop = stop or threading.Event()
    if text.isdigit():
        def open_camera():
            with stderr_silenced():  # OpenCV logs every backend it tries; the errors here say it once
                return cv2.VideoCapture(int(text))

        capture = open_camera()
        if not capture.isOpened():
            raise StreamError(f"--source {text}: no camera with index {text} can be opened (check the "
                              "device, e.g. ls /dev/video*, and that no other program holds it)")
        return _video_frames(capture, f"camera {text}", open_camera, live=True, reconnect=reconnect, stop=stop)
    if "://" in text:
        shown = re.sub(r"//[^/@]*@", "//", text)  # a password in the URL stays out of logs and summaries

        def open_url():
            with stderr_silenced():
                return cv2.VideoCapture(text, cv2.CAP_FFMPEG, [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, URL_TIMEOUT_MS,
                                                              cv2.CAP_PROP_READ_TIMEOUT_MSEC, URL_TIMEOUT_MS])

        capture = open_url()
        if not capture.isOpened():
            raise StreamError(f"--source {shown}: no stream can be opened there within {URL_TIMEOUT_MS / 1000:g} s "
                              "(check the address and that the sender runs, e.g. ffprobe URL)")
        return _video_frames(capture, shown, open_url, live=True, reconnect=reconnect, stop=stop)
    path = Path(text)
    if path.is_dir() or any(ch in text for ch in "*?["):
        files = sorted(p for p in (path.iterdir() if path.is_dir() else map(Path, glob.glob(text)))
                       if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise StreamError(f"--source {text}: no {'/'.join(IMAGE_SUFFIXES)} images found")
        return _image_frames(files)
    if not path.exists():
        raise StreamError(f"--source {text}: no such file, folder or camera")

    def open_file():
        return cv2.VideoCapture(str(path))

    capture = open_file()
    if not capture.isOpened():
        raise StreamError(f"--source {text}: OpenCV cannot open it as a video (corrupt or unknown codec)")
    return _video_frames(capture, text, open_file, reconnect=reconnect, stop=stop)


def _image_frames(files):
    for file in files:
        image = read_bgr(file)  # decoded as training and evaluation decode it
        yield Frame(image, str(file)) if image is not None else Frame(None, str(file), reason="unreadable image")


def _video_frames(capture, name, reopen, live=False, reconnect=None, stop=None):
    """Frames of an opened ``capture``; ``reopen()`` opens the source again after it stopped."""
    total = -1 if live else int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    fps = capture.get(cv2.CAP_PROP_FPS)
    fps = fps if 0 < fps < 1000 else None
    index, failed = 0, 0  # frames delivered or skipped so far; reads failed since the last good one
    try:
        while True:
            ok, image = capture.read()
            if ok:
                for _ in range(failed):  # reads that failed between two good ones: undecodable frames
                    yield Frame(None, f"{name} frame {index}", reason="undecodable frame")
                    index += 1
                failed = 0
                yield Frame(image, f"{name} frame {index}", capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
                index += 1
                continue
            failed += 1
            if not live:
                if total <= 0 or (failed == 1 and index >= total - 1):
                    if total > 0 or failed >= MAX_FAILED_READS:
                        return  # the end of the file (a header's frame count may be one off)
                    continue
                if index + failed >= total:  # the last frames were undecodable
                    for _ in range(failed):
                        yield Frame(None, f"{name} frame {index}", reason="undecodable frame")
                        index += 1
                    return
                if failed < MAX_FAILED_READS:
                    continue  # a file may still hold frames after an undecodable one
            stopped = (f"{name} stopped delivering after {index} frames"
                       + (" (unplugged, or the stream ended)" if live
                          else f" of the {total} its header announces (truncated, or still being written?)"))
            if reconnect is None:
                yield SourceEvent("lost", stopped + "; --reconnect waits for it to return")
                return
            capture.release()
            yield SourceEvent("lost", stopped + "; reopening it with growing waits (--reconnect)")
            capture, image, gap = _wait_for_source(reopen, None if live else index, reconnect, stop)
            failed = 0
            if image is None:
                if not stop.is_set():
                    yield SourceEvent("gave_up", f"{name} did not return within {reconnect.give_up_after:g} s "
                                                 "(--reconnect-timeout); the outputs hold the frames before it")
                return
            missed = 0 if not live else (round(gap * fps) if fps else None)
            yield SourceEvent("back", f"{name} is back after {gap:.1f} s"
                              + ("" if missed is None else f", {missed} frames missed"), gap, missed)
            yield Frame(image, f"{name} frame {index}", capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
            index += 1
    finally:
        if capture is not None:
            capture.release()


def _wait_for_source(reopen, position, reconnect, stop):
    """Reopens the source with growing waits until it delivers a frame: ``(capture, first image,
    seconds gone)``; ``(None, None, seconds)`` when ``stop`` is set or
    ``reconnect.give_up_after`` has passed. A file resumes at frame ``position``."""
    started = time.monotonic()
    wait = reconnect.first_wait
    while not stop.wait(wait):
        capture = reopen()
        if capture.isOpened():
            if position is not None:
                capture.set(cv2.CAP_PROP_POS_FRAMES, position)
            ok, image = capture.read()
            if ok:
                return capture, image, time.monotonic() - started
        capture.release()
        if reconnect.give_up_after is not None and time.monotonic() - started >= reconnect.give_up_after:
            break
        wait = min(wait * 2, reconnect.max_wait)
        if reconnect.give_up_after is not None:
            wait = max(0.0, min(wait, started + reconnect.give_up_after - time.monotonic()))
    return None, None, time.monotonic() - started


def paced(frames, fps):
    """``frames`` delivered at ``fps``, as a camera would: each waits until its time has come (a frame
    already late passes at once). Replays a file at camera speed for ``navseg stream --realtime``."""
    interval, due = 1.0 / fps, None
    for frame in frames:
        now = time.perf_counter()
        due = now if due is None else due + interval
        if due > now:
            time.sleep(due - now)
        yield frame
