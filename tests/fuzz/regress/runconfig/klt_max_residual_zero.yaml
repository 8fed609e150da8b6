frontend:
  klt_max_residual: 0
