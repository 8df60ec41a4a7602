"""whole_body_controller: the torque QP of the paper (eq. 1-10, section III.C)."""
