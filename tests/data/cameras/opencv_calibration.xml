<?xml version="1.0"?>
<!-- Written for planarpose's tests in the layout of OpenCV's FileStorage XML. -->
<opencv_storage>
<image_width>1280</image_width>
<image_height>720</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    9.1234567890123451e+02 0. 6.4012500000000000e+02 0.
    9.1876543210987654e+02 3.6025000000000000e+02 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -2.1000000000000000e-01 4.3000000000000000e-02 1.2000000000000000e-03
    -7.0000000000000000e-04 -5.0000000000000000e-03</data></distortion_coefficients>
</opencv_storage>
