"""The scan and the grid as the messages a planner reads: ``sensor_msgs/msg/LaserScan`` on
:data:`SCAN_TOPIC` and ``nav_msgs/msg/OccupancyGrid`` on :data:`GRID_TOPIC` (rosbags' message
classes, serialized to CDR by the bag writer and the Zenoh node), and Foxglove's ``LaserScan``
and ``Grid`` for the live view. Both live in the camera's ground frame (``Camera.frame_id``)."""

import numpy as np

from navseg_keras.lite.scan.grid import UNKNOWN

SCAN_TOPIC = "/navseg/scan"
GRID_TOPIC = "/navseg/grid"
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
GRID_TYPE = "nav_msgs/msg/OccupancyGrid"


def with_frame(header, frame_id, typestore):
    """A copy of ``header`` (the image's stamp) in the ground frame ``frame_id``."""
    return typestore.types["std_msgs/msg/Header"](stamp=header.stamp, frame_id=frame_id)


def laser_scan_message(scan, header, typestore, scan_time=0.0):
    """``sensor_msgs/msg/LaserScan`` of a :class:`~navseg_keras.lite.scan.projection.Scan`; every beam
    at once (a global-shutter frame: ``time_increment`` 0), no intensities."""
    return typestore.types[SCAN_TYPE](
        header=with_frame(header, scan.frame_id, typestore), angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_max), angle_increment=float(scan.angle_increment), time_increment=0.0,
        scan_time=float(scan_time), range_min=float(scan.range_min), range_max=float(scan.range_max),
        ranges=np.asarray(scan.ranges, np.float32), intensities=np.zeros(0, np.float32))


def _pose(typestore, x, y):
    types = typestore.types
    return types["geometry_msgs/msg/Pose"](position=types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                                           orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                             w=1.0))


def occupancy_grid_message(grid, ground_grid, header, typestore, frame_id):
    """``nav_msgs/msg/OccupancyGrid`` of one frame's ``grid`` (the array of
    :meth:`~navseg_keras.lite.scan.grid.GroundGrid.occupancy`)."""
    types = typestore.types
    info = types["nav_msgs/msg/MapMetaData"](
        map_load_time=header.stamp, resolution=float(ground_grid.resolution), width=ground_grid.nx,
        height=ground_grid.ny, origin=_pose(typestore, ground_grid.origin_x, ground_grid.origin_y))
    return types[GRID_TYPE](header=with_frame(header, frame_id, typestore), info=info,
                            data=np.ascontiguousarray(grid, np.int8).reshape(-1))


def ground_messages(ground, header, typestore):
    """``[(topic, message)]`` of a frame's :class:`~navseg_keras.lite.scan.GroundView` (none for None):
    the LaserScan, and the OccupancyGrid where the view has one."""
    if ground is None:
        return []
    messages = [(SCAN_TOPIC, laser_scan_message(ground.scan, header, typestore))]
    if ground.occupancy is not None:
        messages.append((GRID_TOPIC, occupancy_grid_message(ground.occupancy, ground.grid, header, typestore,
                                                            ground.scan.frame_id)))
    return messages


def foxglove_scan(messages, scan, stamp):
    """Foxglove's ``LaserScan`` (``messages`` is ``foxglove.messages``): the same beams, with NaN for
    anything but a return (Foxglove draws finite ranges only)."""
    ranges = np.where(np.isfinite(scan.ranges), scan.ranges, np.nan).astype(float).tolist()
    return messages.LaserScan(timestamp=stamp, frame_id=scan.frame_id, pose=_foxglove_pose(messages, 0.0, 0.0),
                              start_angle=float(scan.angle_min), end_angle=float(scan.angle_max), ranges=ranges,
                              intensities=[])


def foxglove_grid(messages, grid, ground_grid, stamp, frame_id):
    """Foxglove's ``Grid``: one uint8 field, ``occupancy`` (255 unknown, else 0 free .. 100 occupied)."""
    values = np.where(grid == UNKNOWN, 255, grid).astype(np.uint8)
    field = messages.PackedElementField(name="occupancy", offset=0, type=messages.PackedElementFieldNumericType.Uint8)
    return messages.Grid(timestamp=stamp, frame_id=frame_id,
                         pose=_foxglove_pose(messages, ground_grid.origin_x, ground_grid.origin_y),
                         column_count=ground_grid.nx,
                         cell_size=messages.Vector2(x=ground_grid.resolution, y=ground_grid.resolution),
                         row_stride=ground_grid.nx, cell_stride=1, fields=[field], data=values.tobytes())


def _foxglove_pose(messages, x, y):
    return messages.Pose(position=messages.Vector3(x=float(x), y=float(y), z=0.0),
                         orientation=messages.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
