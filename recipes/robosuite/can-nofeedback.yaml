# RoboSuite pick-place, the can alone, state observations, no feedback: expert rounds
# with DART noise, then training (the no-feedback baseline of issue 32's table).
# Networks and rates: the paper's RoboSuite settings (appendix B).
domain:
  name: robosuite-pickplace
  objects: can
seed: 0
collect:
  episodes_per_round: 20
  workers: 2
  action_noise: 0.05  # DART on the joint velocities (units of 1 rad/s; 0.1 failed 1 of 3 expert episodes); the clean control is the label
train:
  rounds: 60
  steps_per_round: 1000
  batch_size: 256
  time_budget_min: 60
  task_lr: 1.0e-4
  task_l2: 1.0e-4
  motion_lr: 2.0e-4
  motion_l2: 1.0e-5
policy:
  task_hidden: [64, 64]
  motion_hidden: [64, 64]
eval:
  episodes: 20
  workers: 2  # a failing policy's 20 episodes took up to 75 s on one core
buffers:
  capacity: 500000
