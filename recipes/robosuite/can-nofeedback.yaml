# RoboSuite pick-place, the can alone, state observations, no feedback: the first
# policy run on the robosuite teacher (issue 32 builds the paper's table from here).
# Networks and rates: the paper's RoboSuite settings (appendix B).
domain:
  name: robosuite-pickplace
  objects: can
seed: 0
collect:
  episodes_per_round: 20
  action_noise: 0.05  # DART on the joint velocities (units of 1 rad/s; 0.1 failed 1 of 3 expert episodes); the clean control is the label
train:
  rounds: 30
  steps_per_round: 400
  batch_size: 256
  time_budget_min: 75
  task_lr: 1.0e-4
  task_l2: 1.0e-4
  motion_lr: 2.0e-4
  motion_l2: 1.0e-5
policy:
  task_hidden: [64, 64]
  motion_hidden: [64, 64]
eval:
  episodes: 20
buffers:
  capacity: 500000
