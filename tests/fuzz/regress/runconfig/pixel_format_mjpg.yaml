camera:
  pixel_format: MJPG
