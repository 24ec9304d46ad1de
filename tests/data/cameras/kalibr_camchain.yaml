cam0:
  T_cam_imu:
  - [0.015, -0.99988, 0.0041, -0.0216]
  - [0.99956, 0.015, 0.0257, -0.0647]
  - [-0.0258, 0.0038, 0.99966, 0.0098]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.2834, 0.0739, 0.00019, 1.76e-05]
  distortion_model: radtan
  intrinsics: [458.625, 457.25, 367.125, 248.375]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
  timeshift_cam_imu: -8.1e-05
cam1:
  T_cn_cnm1:
  - [0.99999, 0.00223, 0.00376, -0.11007]
  - [-0.00232, 0.99995, 0.00998, 0.00039]
  - [-0.00374, -0.00999, 0.99994, -0.00085]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [0.0034, -0.0021, 0.00055, -0.00011]
  distortion_model: equidistant
  intrinsics: [190.875, 190.5, 254.75, 256.25]
  resolution: [512, 512]
  rostopic: /cam1/image_raw
cam2:
  camera_model: omni
  intrinsics: [0.8, 833.0, 830.3, 373.8, 253.7]
  distortion_model: radtan
  distortion_coeffs: [-0.335, 0.132, 0.00056, 0.00058]
  resolution: [752, 480]
  rostopic: /cam2/image_raw
