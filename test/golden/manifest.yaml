# Written by scripts/make_golden_bags.py: how each golden bag was made.
e1_step:
  about: 'E1: push on the box, f_max 50 N -> 12 N at 5 s'
  bytes: 1800460
  commit: 5caecceb1e2ad2a51d9752a1de535fa01fb7fe03+dirty
  duration: 5.5
  made: '2026-12-24'
  message_count: 24314
  method: mpc
  recorder_params:
  - compression:=zstd
  scenario: e1_force.yaml
  sets: {}
e2_jump:
  about: 'E2: sinusoid tracking, the obstacle jumps onto the path at 3.8 s'
  bytes: 1551404
  commit: 5caecceb1e2ad2a51d9752a1de535fa01fb7fe03+dirty
  duration: 4.2
  made: '2026-12-24'
  message_count: 18988
  method: mpc
  recorder_params:
  - compression:=zstd
  scenario: e2_obstacle.yaml
  sets: {}
