"""Sources that stop delivering mid-run: an HTTP MJPEG stream that the test stops and restarts on
127.0.0.1, and a video file cut short while it is read. Bounded in time; no TensorFlow."""

import http.server
import socketserver
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pytest
from conftest import REPO, SHIPPED_INT8

from navseg_keras.lite.runtime import SegmentationRuntime
from navseg_keras.lite.video.runner import Reconnect, StreamError, StreamStats, open_source, run_stream

FPS = 30


class MjpegServer:
    """Serves ``multipart/x-mixed-replace`` JPEG frames at FPS on 127.0.0.1 until stopped; a stopped
    server closes its connections and its port, and ``start`` opens the same port again."""

    def __init__(self):
        self.frames = [cv2.imencode(".jpg", np.full((96, 128, 3), 20 * i, np.uint8))[1].tobytes() for i in range(10)]
        self.port, self.server = 0, None
        self.running = threading.Event()

    def start(self):
        frames, running = self.frames, self.running

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                index = 0
                try:
                    while running.is_set():
                        data = frames[index % len(frames)]
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                         % len(data) + data + b"\r\n")
                        index += 1
                        time.sleep(1 / FPS)
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def log_message(self, *args):
                pass

        class Server(socketserver.ThreadingMixIn, http.server.HTTPServer):
            daemon_threads = True
            allow_reuse_address = True

        self.running.set()
        self.server = Server(("127.0.0.1", self.port), Handler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def stop(self):
        self.running.clear()
        self.server.shutdown()
        self.server.server_close()

    @property
    def url(self):
        return f"http://127.0.0.1:{self.port}/camera.mjpg"


@pytest.fixture
def mjpeg():
    server = MjpegServer()
    server.start()
    yield server
    if server.running.is_set():
        server.stop()


def _stop_then_restart(server, stats, after_frames, gone_seconds):
    def run():
        deadline = time.time() + 60
        while stats.frames_processed < after_frames and time.time() < deadline:
            time.sleep(0.01)
        server.stop()
        if gone_seconds is not None:
            time.sleep(gone_seconds)
            server.start()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_a_stream_url_that_stops_is_named_in_one_line_and_the_outputs_stay_readable(mjpeg, tmp_path):
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    stats, events = StreamStats(), []
    _stop_then_restart(mjpeg, stats, after_frames=10, gone_seconds=None)
    lines = tmp_path / "fs.jsonl"
    with pytest.raises(StreamError, match=r"camera\.mjpg stopped delivering after \d+ frames .*--reconnect") as error:
        run_stream(runtime, mjpeg.url, freespace=lines, stats=stats, on_event=events.append)
    summary = error.value.summary
    assert summary["source_outages"] == 1 and len(events) == 1 and "\n" not in events[0]
    assert summary["frames_processed"] >= 10
    assert len(lines.read_text().splitlines()) == summary["frames_written"] == summary["frames_processed"]


def test_reconnect_resumes_when_the_stream_returns_and_counts_the_gap(mjpeg, tmp_path):
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    stats, events = StreamStats(), []
    _stop_then_restart(mjpeg, stats, after_frames=10, gone_seconds=1.5)
    started = time.time()
    summary = run_stream(runtime, mjpeg.url, max_frames=40, stats=stats, on_event=events.append,
                         reconnect=Reconnect(give_up_after=30, first_wait=0.2, max_wait=1.0))
    assert time.time() - started < 60
    assert summary["frames_processed"] == 40 and summary["source_outages"] == 1
    assert summary["source_stopped"] is None
    assert [event.split()[1:4] for event in events] == [["stopped", "delivering", "after"], ["is", "back", "after"]]
    # The gap runs from the first failed read to the reopen: frames FFmpeg had buffered before the
    # server stopped are processed first, so under load it is shorter than the 1.5 s the server was gone.
    assert 0 < summary["source_gap_seconds"] < 20
    # the stream's frame rate is unknown to FFmpeg's MJPEG reader: the frames missed are counted where known
    assert summary["source_gap_frames"] >= 0


def test_reconnect_gives_up_after_its_timeout_with_one_line(mjpeg, tmp_path):
    result = {}
    stats = StreamStats()
    _stop_then_restart(mjpeg, stats, after_frames=5, gone_seconds=None)
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    started = time.time()
    with pytest.raises(StreamError, match=r"did not return within 1\.5 s") as error:
        run_stream(runtime, mjpeg.url, stats=stats, reconnect=Reconnect(give_up_after=1.5, first_wait=0.2))
    result["seconds"] = time.time() - started
    assert error.value.summary["source_outages"] == 1 and result["seconds"] < 30


def _video(path, count):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (128, 96))
    for i in range(count):
        writer.write(np.full((96, 128, 3), (7 * i) % 255, np.uint8))
    writer.release()
    return path.read_bytes()


def test_a_video_cut_short_is_named_and_with_reconnect_read_on_when_it_is_whole_again(tmp_path):
    path = tmp_path / "recording.avi"
    whole = _video(path, 120)
    path.write_bytes(whole[: len(whole) // 3])  # the header still announces 120 frames
    runtime = SegmentationRuntime(SHIPPED_INT8, num_threads=1)
    with pytest.raises(StreamError, match=r"recording\.avi stopped delivering after \d+ frames of the 120 its header"):
        run_stream(runtime, str(path))

    def restore(message):  # once the stream has met the cut: the recording grows to its full length
        if "stopped delivering" in message:
            threading.Timer(0.5, path.write_bytes, args=(whole,)).start()

    summary = run_stream(runtime, str(path), on_event=restore,
                         reconnect=Reconnect(give_up_after=30, first_wait=0.2, max_wait=0.5))
    assert summary["source_outages"] == 1 and summary["source_gap_frames"] == 0
    assert summary["frames_processed"] == 120 and summary["bad_frames_skipped"] == 0


def test_a_whole_video_ends_without_an_outage(tmp_path):
    path = tmp_path / "whole.avi"
    _video(path, 30)
    summary = run_stream(SegmentationRuntime(SHIPPED_INT8, num_threads=1), str(path))
    assert summary["frames_processed"] == 30 and summary["source_outages"] == 0


def test_the_command_names_a_lost_stream_and_refuses_a_timeout_without_reconnect(mjpeg):
    base = [sys.executable, "-m", "navseg_keras.stream", "--model", str(SHIPPED_INT8), "--threads", "1"]
    result = subprocess.run([*base, "--source", mjpeg.url, "--reconnect-timeout", "2"], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and result.stderr.strip() == (
        "error: --reconnect-timeout acts with --reconnect only: add --reconnect")
    result = subprocess.run([*base, "--source", "http://127.0.0.1:9/none.mjpg"], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and result.stderr.strip().splitlines() == [
        "error: --source http://127.0.0.1:9/none.mjpg: no stream can be opened there within 5 s "
        "(check the address and that the sender runs, e.g. ffprobe URL)"]


def test_a_password_in_a_stream_url_stays_out_of_messages():
    with pytest.raises(StreamError) as error:
        open_source("http://robot:secret@127.0.0.1:9/none.mjpg")
    assert "secret" not in str(error.value) and "http://127.0.0.1:9/none.mjpg" in str(error.value)
