%YAML:1.0
---
# Written for planarpose's tests in the layout of OpenCV's calibration sample output.
calibration_time: "Mon 01 Jan 2024 10:00:00 AM UTC"
image_width: 1280
image_height: 720
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.1234567890123451e+02, 0., 6.4012500000000000e+02, 0.,
       9.1876543210987654e+02, 3.6025000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.1000000000000000e-01, 4.3000000000000000e-02,
       1.2000000000000000e-03, -7.0000000000000000e-04,
       -5.0000000000000000e-03 ]
avg_reprojection_error: 2.8e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 2
   cols: 1
   dt: f
   data: [ 2.5e-01, 3.1e-01 ]
