"""A live Foxglove view of the segmentation, and MCAP files of the same view that Foxglove opens.

Channels (Foxglove's own schemas, foxglove-sdk): :data:`IMAGE_TOPIC` (``foxglove.CompressedImage``,
the frame as JPEG), :data:`MASK_TOPIC` (``foxglove.RawImage`` mono8, 255 ground, 0 not ground:
scaled for viewing, unlike the bag's 0 / 1 mask) and :data:`BOUNDARY_TOPIC`
(``foxglove.ImageAnnotations``: the free-space boundary as a line strip in pixels, drawn over the
image in Foxglove's Image panel); with a camera, :data:`SCAN_TOPIC` (``foxglove.LaserScan``) and
:data:`GRID_TOPIC` (``foxglove.Grid``, one uint8 ``occupancy`` field) in the ground frame, for the 3D panel. Served over Foxglove's WebSocket protocol at ``HOST:PORT`` and/or
written to an MCAP file.

Publishing never blocks segmentation: :meth:`FoxgloveView.offer` hands the frame to a thread that
holds the newest one; a frame offered while one is still pending replaces it and is counted as
dropped. The server keeps a bounded backlog per client, so a slow viewer costs its own messages.

Needs the ``[foxglove]`` extra (foxglove-sdk); TensorFlow-free.
"""

import time

import cv2

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.masks.freespace import boundary_vertices
from navseg_keras.lite.scan.messages import foxglove_grid, foxglove_scan
from navseg_keras.lite.video.newest import NewestWorker

IMAGE_TOPIC = "/navseg/image"
MASK_TOPIC = "/navseg/mask"
BOUNDARY_TOPIC = "/navseg/boundary"
SCAN_TOPIC = "/navseg/scan"
GRID_TOPIC = "/navseg/grid"
BACKLOG = 64  # messages buffered per WebSocket client before its oldest are dropped
JPEG_QUALITY = 80


class ViewError(UserError):
    """A Foxglove endpoint or file that cannot be used; the message names it."""


def parse_endpoint(text, option="--foxglove"):
    """``HOST:PORT`` (``127.0.0.1:8765``) as ``(host, port)``."""
    host, _, port = str(text).rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ViewError(f"{option} {text}: expected HOST:PORT such as 127.0.0.1:8765")
    return host, int(port)


def _foxglove():
    try:
        import foxglove
        import foxglove.channels
        import foxglove.messages
    except ImportError:
        raise ViewError("the Foxglove view needs foxglove-sdk: pip install 'navseg-keras[foxglove]'") from None
    return foxglove


class FoxgloveView:
    """Publishes frames, masks and boundaries to a Foxglove WebSocket server at ``endpoint``
    (``HOST:PORT``, port 0 for a free one: see :attr:`port`) and/or an MCAP file at ``mcap``."""

    def __init__(self, endpoint=None, mcap=None):
        foxglove = _foxglove()
        if endpoint is None and mcap is None:
            raise ViewError("FoxgloveView needs an endpoint (HOST:PORT), an MCAP file, or both")
        self.context = foxglove.Context()
        self.server = self.writer = None
        self.published = 0
        if endpoint is not None:
            host, port = parse_endpoint(endpoint)
            try:
                self.server = foxglove.start_server(name="navseg", host=host, port=port, context=self.context,
                                                    message_backlog_size=BACKLOG)
            except Exception as error:  # noqa: BLE001 - the SDK raises one type for a taken port or a bad host
                raise ViewError(f"--foxglove {endpoint}: cannot serve there ({error}); the port may be in use: "
                                "choose another, e.g. 127.0.0.1:8766") from None
        if mcap is not None:
            try:
                self.writer = foxglove.open_mcap(str(mcap), allow_overwrite=True, context=self.context)
            except Exception as error:  # noqa: BLE001
                self.close()
                raise ViewError(f"--foxglove-mcap {mcap}: cannot write it ({error})") from None
        channels = foxglove.channels
        self.image = channels.CompressedImageChannel(IMAGE_TOPIC, context=self.context)
        self.mask = channels.RawImageChannel(MASK_TOPIC, context=self.context)
        self.boundary = channels.ImageAnnotationsChannel(BOUNDARY_TOPIC, context=self.context)
        self.scan = self.grid = None  # advertised with the first frame that has a ground view (--camera)
        self._channels = channels
        self._messages = foxglove.messages
        self._worker = NewestWorker(self._publish)

    @property
    def port(self):
        """The port the server listens on (the one chosen when asked for port 0)."""
        return None if self.server is None else self.server.port

    def offer(self, frame_bgr, mask, boundary, timestamp_ns=None, frame_id="camera", ground=None):
        """Hands one frame (and its :class:`~navseg_keras.lite.scan.GroundView`, with a camera) to the
        publishing thread; never waits. ``mask`` is an array, or a Prediction whose mask is read there."""
        self._worker.offer(frame_bgr, mask, boundary, time.time_ns() if timestamp_ns is None else int(timestamp_ns),
                           frame_id, ground)

    @property
    def dropped(self):
        """Frames of the view replaced by a newer one before they were published."""
        return self._worker.dropped

    def _publish(self, frame_bgr, mask, boundary, timestamp_ns, frame_id, ground):
        m = self._messages
        mask = getattr(mask, "mask", mask)  # a stream's lazy Prediction: its frame-sized mask made here
        stamp = m.Timestamp(sec=timestamp_ns // 10**9, nsec=timestamp_ns % 10**9)
        ok, jpeg = cv2.imencode(".jpg", frame_bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        self.image.log(m.CompressedImage(timestamp=stamp, frame_id=frame_id, data=jpeg.tobytes(), format="jpeg"),
                       log_time=timestamp_ns)
        height, width = mask.shape
        self.mask.log(m.RawImage(timestamp=stamp, frame_id=frame_id, width=width, height=height, encoding="mono8",
                                 step=width, data=(mask * 255).astype("uint8").tobytes()), log_time=timestamp_ns)
        points = [m.Point2(x=float(column), y=float(boundary[column])) for column in boundary_vertices(boundary)]
        line = m.PointsAnnotation(timestamp=stamp, type=m.PointsAnnotationType.LineStrip, points=points,
                                  outline_color=m.Color(r=1.0, g=0.1, b=0.1, a=1.0), thickness=3.0)
        self.boundary.log(m.ImageAnnotations(points=[line]), log_time=timestamp_ns)
        if ground is not None:
            if self.scan is None:
                self.scan = self._channels.LaserScanChannel(SCAN_TOPIC, context=self.context)
                self.grid = self._channels.GridChannel(GRID_TOPIC, context=self.context)
            self.scan.log(foxglove_scan(m, ground.scan, stamp), log_time=timestamp_ns)
            if ground.occupancy is not None:
                self.grid.log(foxglove_grid(m, ground.occupancy, ground.grid, stamp, ground.scan.frame_id),
                              log_time=timestamp_ns)
        self.published += 1

    def close(self):
        """Publishes the pending frame, then closes the MCAP file and stops the server."""
        worker = getattr(self, "_worker", None)  # absent when the server or file could not be opened
        if worker is not None:
            worker.close()
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None
