image_width: 640
image_height: 480
camera_matrix: {rows: 3, cols: 3, data: [230, 0, 320, 0, 230, 240, 0, 0, 1]}
distortion_model: equidistant
distortion_coefficients: {rows: 1, cols: 4, data: [0.01, -0.002, 0.0003, -0.00004]}
