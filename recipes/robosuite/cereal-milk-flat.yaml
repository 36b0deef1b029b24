# The cereal+milk ablation's flat imitation: one 2x64 network from observation and goal to
# the control, on the rounds runtime (the TorchRL collectors; a flat policy has no abstract
# actions, so neither feedback loop applies), with the same budget as the other arms.
domain:
  name: robosuite-pickplace
  objects: cereal,milk
seed: 0
collect:
  episodes_per_round: 20
  workers: 2
  action_noise: 0.05
train:
  rounds: 200
  steps_per_round: 1000
  batch_size: 256
  time_budget_min: 120
  motion_lr: 2.0e-4
  motion_l2: 1.0e-5
policy:
  kind: flat
  motion_hidden: [64, 64]
eval:
  episodes: 20
buffers:
  capacity: 1000000
