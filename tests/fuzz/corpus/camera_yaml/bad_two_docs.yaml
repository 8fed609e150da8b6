image_width: 320
image_height: 240
camera_matrix: {data: [250, 0, 160, 0, 250, 120, 0, 0, 1]}
---
a: 1
