image_width: 320
resolution: [320, 240]
