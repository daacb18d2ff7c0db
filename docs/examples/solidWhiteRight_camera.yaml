# The camera of ../shared/videos/solidWhiteRight.mp4 (960x540 dashcam), written by
# python experiments/solidWhiteRight_camera.py --publish: no calibration of it exists, so ranges read with it
# are approximate.
# - Intrinsics: assumed, a 58 degree horizontal field of view, the principal point at the
#   image's centre, no lens distortion (the lane lines are straight in the frames).
# - Pitch: the ego lane's lines in frame 100 meet at row 290.7, the horizon, 21.2 rows
#   below the image's centre.
# - Height: at row 535 the lane is 668 pixels wide, 244.3 rows below the horizon;
#   a 3.66 m US interstate lane puts the lens 1.34 m above the road.
# Replace it with your own camera_calibration output and a measured mount.
image_width: 960
image_height: 540
camera_name: solidWhiteRight_estimate
camera_matrix: {rows: 3, cols: 3, data: [865.9, 0.0, 479.5, 0.0, 865.9, 269.5, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
mount: {height_m: 1.34, pitch_deg: -1.40, roll_deg: 0.0, frame_id: camera_ground}
# a car on a highway: a longer scan and a coarser, larger grid than the defaults for a ground robot
scan: {range_min_m: 2.0, range_max_m: 60.0}
grid: {resolution_m: 0.25, forward_m: 60.0, width_m: 30.0}
