frontend:
  patch_win: 10
