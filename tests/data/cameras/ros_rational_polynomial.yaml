image_width: 1920
image_height: 1080
camera_name: wide
camera_matrix:
  rows: 3
  cols: 3
  data: [1012.5, 0, 959.5, 0, 1013.75, 539.5, 0, 0, 1]
distortion_model: rational_polynomial
distortion_coefficients:
  rows: 1
  cols: 8
  data: [0.5, -0.04, 0.0003, -0.0002, 0.001, 0.9, 0.02, 0.003]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [1012.5, 0, 959.5, 0, 0, 1013.75, 539.5, 0, 0, 0, 1, 0]
