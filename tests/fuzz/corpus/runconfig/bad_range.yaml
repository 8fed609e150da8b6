camera:
  width: 100000
