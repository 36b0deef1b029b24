# 2D pick-place, 5 object(s), state observations: the no-feedback condition of the
# ablation (paper 4.1), on the same node runtime as the feedback variants that extend
# this file: a task and a motion node as Ray actors, the training actor beside them,
# supervision only from the problem distribution. Budget 90 min.
domain:
  name: pickplace2d
  objects: 5
  clearance: 0.2  # plans pass obstacles 0.2 off, not 0.05: room for π_lo's tracking error (82.5% against 78.5%)
  obstacles: 2  # π_lo sees the 2 nearest other objects from the grasp point
seed: 0
collect:
  action_noise: 0.2  # perturbed execution, clean labels (DART)
train:
  rounds: 30
  batch_size: 256
  time_budget_min: 90
eval:
  episodes: 10  # a failed 5-object episode is 800 steps: the training actor evaluates, so keep it short
runtime:
  kind: ray
  task_nodes: 1
  motion_nodes: 1
  train_steps_per_call: 50
  publish_every: 500
  train_steps_per_plan: 75  # gradient steps per delivered plan, at most
  round_min: 3.0
buffers:
  capacity: 2000000
