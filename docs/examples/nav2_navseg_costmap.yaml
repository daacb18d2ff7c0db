# A Nav2 local costmap whose obstacle layer reads navseg's virtual laser scan.
#
#   navseg stream --model saved_models/navseg_general_int8.tflite --ros2 zenoh \
#       --input-topic /camera/image_raw --camera my_camera.yaml
#
# publishes /navseg/scan (sensor_msgs/msg/LaserScan) in the frame named by the camera file's
# mount.frame_id (camera_ground by default): on the ground below the lens, x forward, z up.
# Publish where that frame sits on the robot, e.g. for a lens 0.30 m ahead of base_footprint:
#
#   ros2 run tf2_ros static_transform_publisher --x 0.30 --frame-id base_footprint --child-frame-id camera_ground
#
# Merge this under your nav2_params.yaml (the keys are Nav2 Jazzy's; Humble's are the same).
local_costmap:
  local_costmap:
    ros__parameters:
      global_frame: odom
      robot_base_frame: base_link
      rolling_window: true
      width: 6
      height: 6
      resolution: 0.05
      update_frequency: 10.0
      publish_frequency: 5.0
      plugins: ["navseg_layer", "inflation_layer"]
      navseg_layer:
        plugin: "nav2_costmap_2d::ObstacleLayer"
        enabled: true
        observation_sources: navseg_scan
        navseg_scan:
          topic: /navseg/scan
          data_type: "LaserScan"
          marking: true
          clearing: true
          # +inf is "no return" (the ground reaches the horizon or range_max): clear along the whole beam.
          # -inf (an obstacle nearer than the camera sees the ground) and NaN (unsure) are dropped.
          inf_is_valid: true
          # the scan lies on the ground plane (z = 0 in camera_ground): keep it past rounding in the transforms
          min_obstacle_height: -0.10
          max_obstacle_height: 2.0
          # within the scan's range_max (camera file, scan.range_max_m; 10 m by default)
          obstacle_max_range: 8.0
          raytrace_max_range: 9.0
      inflation_layer:
        plugin: "nav2_costmap_2d::InflationLayer"
        inflation_radius: 0.45
        cost_scaling_factor: 3.0
