%YAML:1.0
---
# A cv2.fisheye calibration: fisheye_model marks the 4 Kannala-Brandt coefficients.
image_width: 1024
image_height: 768
fisheye_model: 1
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 3.3150000000000000e+02, 0., 5.1175000000000000e+02, 0.,
       3.3225000000000000e+02, 3.8350000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 4
   cols: 1
   dt: d
   data: [ 1.1e-02, -3.2e-03, 4.0e-04, -5.0e-05 ]
