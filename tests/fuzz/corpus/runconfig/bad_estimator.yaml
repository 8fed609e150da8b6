estimator:
  q_vee: 1
