camera:
  width: [640
