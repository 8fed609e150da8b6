camera:
  width: 640
  height: 480
