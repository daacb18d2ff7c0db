# navseg-128 on KITTI Road (training/image_2 + gt_image_2 road masks). KITTI publishes ground
# truth for its training set only: this config validates on it too; hold out a folder of your
# own (folder:PATH with train/ and val/) for an honest score. Transfer from Cityscapes with
#   python -m navseg_keras.train --config kitti_road_navseg --init-from runs/cityscapes_navseg/best.keras
model:
  name: navseg
  width: 128
data:
  dataset: kitti_road:data/kitti_road
  input_size: 624x184
train:
  epochs: 60
  batch_size: 8
  learning_rate: 0.001
  run_dir: runs/kitti_road_navseg
