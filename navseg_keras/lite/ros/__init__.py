"""ROS without a ROS install: bags in and out (rosbag, bagrun), live ROS 2 topics over Zenoh
(ros2_zenoh) and the live Foxglove view (foxglove_view). TensorFlow-free, like all of lite/."""
