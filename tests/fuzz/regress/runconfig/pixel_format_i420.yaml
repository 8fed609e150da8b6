camera:
  pixel_format: I420
