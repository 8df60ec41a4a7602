# Written by scripts/make_golden_bags.py: how each golden bag was made.
e1_step:
  about: 'E1: push on the box, f_max 50 N -> 12 N at 5 s'
  bytes: 1804608
  commit: 4a5e2be9261af2a52de7563ea9b12f7e98b57d96+dirty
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
  bytes: 1569426
  commit: 4a5e2be9261af2a52de7563ea9b12f7e98b57d96+dirty
  duration: 4.2
  made: '2026-12-15'
  message_count: 18946
  method: mpc
  recorder_params:
  - compression:=zstd
  scenario: e2_obstacle.yaml
  sets: {}
