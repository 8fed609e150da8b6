extrinsics:
  p_bc: [1, 2]
