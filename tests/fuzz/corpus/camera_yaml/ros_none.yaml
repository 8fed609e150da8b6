image_width: 320
image_height: 240
camera_matrix: {rows: 3, cols: 3, data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}
distortion_model: none
distortion_coefficients: {rows: 1, cols: 0, data: []}
