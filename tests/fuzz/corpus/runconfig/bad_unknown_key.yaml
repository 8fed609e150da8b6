camera:
  width: 640
  hieght: 480
