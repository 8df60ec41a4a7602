# Written by scripts/make_golden_bags.py: how each golden bag was made.
e1_step:
  about: 'E1: push on the box, f_max 50 N -> 12 N at 5 s'
  bytes: 2316980
  commit: d5f8fd4457f1508682e6133c0ee2c23be3555a0f+dirty
  duration: 5.5
  made: '2026-12-15'
  message_count: 24259
  method: mpc
  recorder_params:
  - compression:=zstd
  scenario: e1_force.yaml
  sets: {}
e2_jump:
  about: 'E2: sinusoid tracking, the obstacle jumps onto the path at 3.8 s'
  bytes: 2248810
  commit: d5f8fd4457f1508682e6133c0ee2c23be3555a0f+dirty
  duration: 4.2
  made: '2026-12-15'
  message_count: 18946
  method: mpc
  recorder_params:
  - compression:=zstd
  scenario: e2_obstacle.yaml
  sets: {}
