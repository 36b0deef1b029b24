# Flat imitation baseline (paper 4.1: 21% at 1 object, 1.5% at 2): one MLP from observation + LIDAR + goal to control, same data and budget as the hierarchical recipe.
domain:
  name: pickplace2d
  objects: 2
seed: 0
collect:
  episodes_per_round: 20
  action_noise: 0.2  # perturbed execution, clean labels (DART)
  workers: 2  # collector processes (MultiSyncCollector)
train:
  rounds: 40
  steps_per_round: 500
  batch_size: 256
  time_budget_min: 60
eval:
  episodes: 20
policy:
  kind: flat
buffers:
  capacity: 1000000
