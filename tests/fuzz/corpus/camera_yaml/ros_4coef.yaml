# calibration of the front camera
camera_matrix:
  data:
    - 500
    - 0
    - 319.5
    - 0
    - 501
    - 239.5
    - 0
    - 0
    - 1
image_height: 480  # pixels
image_width: 640
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 4, data: [-0.1, 0.01, 1e-3, -2E-4]}
