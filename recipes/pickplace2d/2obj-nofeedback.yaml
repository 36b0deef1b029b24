# 2D pick-place, 2 objects, state observations, no feedback (issue 3 target: >= 85% in <= 60 min; 40 rounds take about 18 min).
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
buffers:
  capacity: 1000000
