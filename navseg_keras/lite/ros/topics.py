"""The messages navseg publishes for each frame, serialized: one list for the bag, the ROS 2 node and
the benchmarks, so that every output carries the same topics and types."""

from navseg_keras.lite.masks.overlay import draw_overlay
from navseg_keras.lite.ros.rosbag import (
    BOUNDARY_TOPIC,
    DIAGNOSTICS_TOPIC,
    MASK_TOPIC,
    OVERLAY_TOPIC,
    boundary_message,
    diagnostics_message,
    image_message,
)
from navseg_keras.lite.scan.grid import with_inset
from navseg_keras.lite.scan.messages import ground_messages


def frame_messages(frame_bgr, mask, boundary, header, typestore, confidence=None, ground=None, unsure_below=None,
                   ground_fraction=None, overlay=True):
    """``[(topic, CDR bytes)]`` of one frame: /navseg/mask (mono8, 0 / 1, the frame's size: one byte a
    pixel, no conversion), /navseg/overlay (bgr8, with the grid's inset; left out when ``overlay`` is
    False), /navseg/freespace, /navseg/diagnostics (when there is a ``confidence``), and /navseg/scan and
    /navseg/grid when there is a ``ground`` view."""
    messages = [(MASK_TOPIC, image_message(mask, "mono8", header, typestore))]
    if overlay:
        drawn = draw_overlay(frame_bgr, mask, boundary)
        if ground is not None and ground.occupancy is not None:
            with_inset(drawn, ground.occupancy)
        messages.append((OVERLAY_TOPIC, image_message(drawn, "bgr8", header, typestore)))
    messages.append((BOUNDARY_TOPIC, boundary_message(boundary, header, typestore)))
    if confidence is not None:
        share = float(mask.mean()) if ground_fraction is None else ground_fraction
        messages.append((DIAGNOSTICS_TOPIC, diagnostics_message(confidence, share, header, typestore, unsure_below)))
    messages += ground_messages(ground, header, typestore)
    return [(topic, typestore.serialize_cdr(message, message.__msgtype__)) for topic, message in messages]
