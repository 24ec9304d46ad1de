image_width: 848
image_height: 800
camera_name: tracking_fisheye
camera_matrix:
  rows: 3
  cols: 3
  data: [286.25, 0.0, 424.5, 0.0, 286.5, 400.25, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.0105, 0.0475, -0.0445, 0.0085]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [286.25, 0.0, 424.5, 0.0, 0.0, 286.5, 400.25, 0.0, 0.0, 0.0, 1.0, 0.0]
