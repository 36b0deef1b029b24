# 2D pick-place, 1 object, state observations, no feedback (issue 3 target: >= 95%).
domain:
  name: pickplace2d
  objects: 1
seed: 0
collect:
  episodes_per_round: 20
  action_noise: 0.2  # perturbed execution, clean labels (DART)
train:
  rounds: 8
  steps_per_round: 400
  batch_size: 256
  time_budget_min: 40
eval:
  episodes: 20
buffers:
  capacity: 500000
