frontend:
  klt_win: 4
