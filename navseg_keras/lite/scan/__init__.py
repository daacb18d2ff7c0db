"""The camera as a sensor a planner reads: the free-space boundary on the ground plane, as a
LaserScan and an OccupancyGrid (camera model and mount, projection, grid, messages); TensorFlow-free."""

from navseg_keras.lite.scan.camera import Camera, CameraError
from navseg_keras.lite.scan.camera_files import load_camera
from navseg_keras.lite.scan.projection import Scan
from navseg_keras.lite.scan.scanner import GroundScanner, GroundView

__all__ = ["Camera", "CameraError", "GroundScanner", "GroundView", "Scan", "load_camera"]
