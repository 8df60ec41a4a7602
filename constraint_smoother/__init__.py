"""constraint_smoother: MPC smoothing of previewed discontinuous bounds (paper eq. 12-21)."""
