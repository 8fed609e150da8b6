%YAML:1.0
---
calibration_time: "Fri 18 Dec 2026 10:00:00 UTC"
nframes: 25
image_width: 640
image_height: 480
board_width: 9
board_height: 6
square_size: 2.5000000000000001e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.0123400000000004e+02, 0., 3.1950000000000000e+02, 0.,
       5.0098700000000002e+02, 2.3925000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -1.2345000000000000e-01, 2.3450000000000000e-02,
       1.0000000000000000e-04, -2.0000000000000001e-04,
       -3.4500000000000000e-03 ]
avg_reprojection_error: 2.7123456789012345e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 2
   cols: 1
   dt: f
   data: [ 2.51234010e-01, 2.91234004e-01 ]
