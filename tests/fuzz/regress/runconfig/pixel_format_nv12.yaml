camera:
  pixel_format: NV12
