"""The frame pipeline every stream runs on: a reader thread, the model, and one thread per sink.

- The reader thread decodes each frame (the source's ``next()``), resizes it to the model's input
  size and swaps it to RGB there, at the small size, into a buffer of a ring that is reused.
- The caller's thread runs only the model and the post-processing at the model's resolution:
  ground probability, free-space boundary, confidence, the ground scan. The boundary is mapped
  onto the frame's columns (cheap: one value a column); the frame-sized mask is made only when a
  sink asks for it (:meth:`FrameResult.mask`), in that sink's thread.
- Each sink (video, masks, JSON lines, bag, ROS 2, Foxglove) runs in its own thread behind a
  bounded queue, so a slow sink never stalls the model beyond its policy: ``"block"`` keeps every
  frame (the model waits when the queue is full), ``"drop"`` drops the frame for that sink only,
  counted in its ``dropped``.

With ``realtime`` the reader keeps only the newest frame waiting (an older one is dropped and
counted): camera-to-mask latency stays within two model runs plus one frame interval however
slow the model is against the camera.
"""

import queue
import signal
import threading
import time
from dataclasses import dataclass

import cv2
import numpy as np

from navseg_keras.lite.runtime.predictor import check_frame
from navseg_keras.lite.video.frames import FrameResult
from navseg_keras.lite.video.sources import SourceEvent

POLICIES = ("block", "drop")
_END = object()


@dataclass
class Passthrough:
    """A source item that is no frame but goes to the sinks in order (a bag's other topics)."""

    payload: object


class Ring:
    """``count`` preallocated arrays handed out in turn: no allocation per frame. Safe while fewer
    than ``count`` of them are in flight, which the bounded queues guarantee (see ``Engine``)."""

    def __init__(self, shape, dtype, count):
        self.arrays = [np.empty(shape, dtype) for _ in range(count)]
        self._next = 0

    def take(self):
        array = self.arrays[self._next]
        self._next = (self._next + 1) % len(self.arrays)
        return array


class Sink:
    """What a sink implements: ``write(result)`` for each :class:`FrameResult`, ``passthrough(payload)``
    for a :class:`Passthrough` (a bag's copied messages; ignored by default) and ``close()``.
    ``name`` labels it in the summary and in errors; ``policy`` is ``"block"`` or ``"drop"``."""

    name = "sink"
    policy = "block"

    def write(self, result):
        raise NotImplementedError

    def passthrough(self, payload):
        pass

    def close(self):
        pass


class SinkWorker(threading.Thread):
    """Runs one sink in its own thread behind a queue of ``size``; the first failure stops it (the
    queue is drained, nothing more written) and is kept in ``failure`` as a one-line message."""

    def __init__(self, sink, size=8):
        super().__init__(daemon=True, name=f"sink-{sink.name}")
        if sink.policy not in POLICIES:
            raise ValueError(f"sink {sink.name}: policy {sink.policy!r}, expected one of {POLICIES}")
        self.sink, self.items = sink, queue.Queue(size)
        self.written = self.dropped = 0
        self.busy_s = 0.0
        self.failure, self.error = None, None  # the first failure: one line, and the exception itself

    def offer(self, item, stop):
        """Hands ``item`` over by the sink's policy; False when a drop policy dropped it."""
        if self.sink.policy == "drop" and not isinstance(item, Passthrough):
            try:
                self.items.put_nowait(item)
                return True
            except queue.Full:
                self.dropped += 1
                return False
        while not stop.is_set() and self.failure is None:
            try:
                self.items.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def run(self):
        while True:
            item = self.items.get()
            if item is _END:
                break
            if self.failure is not None:
                continue
            start = time.perf_counter()
            try:
                if isinstance(item, Passthrough):
                    self.sink.passthrough(item.payload)
                else:
                    self.sink.write(item)
                    self.written += 1
            except Exception as error:  # noqa: BLE001 - a full disk, a bad message: the run stops on it, named
                self.error = error
                where = f"frame {item.index}" if isinstance(item, FrameResult) else "a copied message"
                self.failure = f"{self.sink.name}: writing {where} failed: {error}; the frames before it are kept"
            self.busy_s += time.perf_counter() - start
        try:
            self.sink.close()
        except Exception as error:  # noqa: BLE001 - as above
            self.error = self.error or error
            self.failure = self.failure or f"{self.sink.name}: closing failed: {error}"

    def finish(self):
        self.items.put(_END)
        self.join()


@dataclass
class FrameIn:
    index: int
    frame: object  # sources.Frame
    model_rgb: np.ndarray
    decode_ms: float
    preprocess_ms: float
    delivered: float


class Engine:
    """Reader thread, model in the caller's thread, sinks in theirs: see the module docstring.

    ``stats`` is a :class:`~navseg_keras.lite.video.runner.StreamStats` (counts, stage times, latency).
    """

    def __init__(self, predictor, sinks=(), stats=None, realtime=False, queue_size=4, sink_queue=8, on_event=None):
        self.predictor, self.stats, self.realtime = predictor, stats, realtime
        self.queue_size = 1 if realtime else queue_size
        self.workers = [SinkWorker(sink, sink_queue) for sink in sinks]
        self.on_event = on_event
        height, width = predictor.input_size
        # in flight at once: the reader's queue, one being filled, one in the model, each sink's queue and
        # the one it writes, a live view's newest and the one it publishes
        self.inputs = Ring((height, width, 3), np.uint8, self.queue_size + sink_queue + 6)
        self.probabilities = Ring((height, width), np.float32, self.queue_size + sink_queue + 6)
        self.stop = threading.Event()

    @property
    def failure(self):
        return next((w.failure for w in self.workers if w.failure is not None), None)

    def _preprocess(self, image):
        height, width = self.predictor.input_size
        out = self.inputs.take()
        image = check_frame(image)
        if image.shape[:2] == (height, width):
            cv2.cvtColor(image, cv2.COLOR_BGR2RGB, dst=out)
        else:  # resized first: the colour swap then touches the small image only (the same pixels)
            cv2.resize(image, (width, height), dst=out, interpolation=cv2.INTER_LINEAR)
            cv2.cvtColor(out, cv2.COLOR_BGR2RGB, dst=out)
        return out

    def _read(self, frames, slots):
        stats, index = self.stats, 0
        try:
            iterator = iter(frames)
            while not self.stop.is_set():
                start = time.perf_counter()  # the source decodes inside next()
                try:
                    frame = next(iterator)
                except StopIteration:
                    break
                if isinstance(frame, SourceEvent):
                    stats.record(frame)
                    if self.on_event is not None:
                        self.on_event(frame.message)
                    continue
                if isinstance(frame, Passthrough):
                    self._hand(slots, frame)
                    continue
                stats.frames_read += 1
                index += 1
                if frame.image is None:
                    stats.count_bad(frame)
                    continue
                decoded = time.perf_counter()
                try:
                    model_rgb = self._preprocess(frame.image)
                except ValueError as error:  # a wrongly shaped array from a custom source: named, skipped
                    frame.reason = str(error)
                    stats.count_bad(frame)
                    continue
                delivered = time.perf_counter()
                self._hand(slots, FrameIn(index - 1, frame, model_rgb, (decoded - start) * 1000,
                                          (delivered - decoded) * 1000, decoded))
        finally:
            slots.put(_END)

    def _hand(self, slots, item):
        if self.realtime and isinstance(item, FrameIn):
            while True:  # keep the newest: a frame still waiting is older than this one
                try:
                    slots.put_nowait(item)
                    return
                except queue.Full:
                    try:
                        stale = slots.get_nowait()
                    except queue.Empty:
                        continue
                    if isinstance(stale, FrameIn):
                        self.stats.dropped_frames += 1
                    else:  # an end or a passthrough is never dropped: put it back and wait
                        slots.put(stale)
                        slots.put(item)
                        return
        while not self.stop.is_set():
            try:
                slots.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def run(self, frames, postprocess, max_frames=None, on_result=None):
        """Runs ``frames`` (an iterable of sources.Frame, SourceEvent or Passthrough) to the end, to
        ``max_frames`` or to a sink's failure; ``on_result(result)`` in this thread after each frame."""
        stats = self.stats
        slots = queue.Queue(self.queue_size)
        reader = threading.Thread(target=self._read, args=(frames, slots), daemon=True, name="reader")
        for worker in self.workers:
            worker.start()
        reader.start()
        window = time.perf_counter()
        interrupted = threading.Event()
        previous = _catch_sigint(interrupted)
        try:
            while self.failure is None and not interrupted.is_set():
                try:
                    item = slots.get(timeout=0.1)
                except queue.Empty:
                    continue
                if item is _END:
                    break
                if isinstance(item, Passthrough):
                    for worker in self.workers:
                        worker.offer(item, self.stop)
                    continue
                t0 = time.perf_counter()
                probability = self.predictor.ground_probability(item.model_rgb[None], self.probabilities.take())
                t1 = time.perf_counter()
                boundary, confidence, ground = postprocess(probability, item.frame.image.shape[:2], stats)
                t2 = time.perf_counter()
                result = FrameResult(item.index, item.frame, item.model_rgb, probability, boundary, confidence,
                                     ground, 1.0 / max(1e-9, t2 - window), item.delivered)
                window = t2
                for worker in self.workers:
                    worker.offer(result, self.stop)
                stats.stage_ms["decode"].add(item.decode_ms)
                stats.stage_ms["preprocess"].add(item.preprocess_ms)
                stats.stage_ms["inference"].add((t1 - t0) * 1000)
                stats.stage_ms["postprocess"].add((t2 - t1) * 1000)
                stats.latency_ms.add((t2 - item.delivered) * 1000)
                stats.add_result(result, t2)
                if on_result is not None:
                    on_result(result)
                if max_frames is not None and stats.frames_processed >= max_frames:
                    break
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            _restore_sigint(previous)
            stats.interrupted |= interrupted.is_set()
            self.stop.set()
            _drain(slots)  # a reader blocked on a full queue sees the stop
            for worker in self.workers:
                worker.finish()
            reader.join(timeout=2)
        for worker in self.workers:
            stats.sinks[worker.sink.name] = {"written": worker.written, "dropped": worker.dropped,
                                             "ms_per_frame": round(1000 * worker.busy_s / worker.written, 3)
                                             if worker.written else None}
        return stats


def _catch_sigint(flag):
    """Makes Ctrl-C set ``flag`` (in the main thread; elsewhere nothing changes) and returns the handler
    it replaced. A flag checked between frames rather than a KeyboardInterrupt raised anywhere: a frame
    is either handed to every sink and counted, or not taken at all."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, lambda *_: flag.set())


def _restore_sigint(previous):
    if previous is not None:
        signal.signal(signal.SIGINT, previous)


def _drain(items):
    while True:
        try:
            items.get_nowait()
        except queue.Empty:
            return
