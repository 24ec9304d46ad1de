image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [ 476.25, 0, 351.5,
          0, 478.75, 209.125,
          0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.3125, 0.0925, -0.00041, 0.00035, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 402.5, 0, 349.25, 0, 0, 447.75, 205.5, 0, 0, 0, 1, 0]
