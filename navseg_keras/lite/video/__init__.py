"""The frame pipeline: sources (video, URL, camera, image folder), the engine (reader thread, model,
one thread per sink), the sinks (overlay video, masks, free-space and scan lines), one frame's
result, and ``run_stream`` with its stats and summary. ROS bags and topics plug in from ``ros/``."""
