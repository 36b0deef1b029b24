# 2D pick-place, 1 object(s), state observations: the no-feedback condition of the
# ablation (paper 4.1), on the same node runtime as the feedback variants that extend
# this file: a task and a motion node as Ray actors, the training actor beside them,
# supervision only from the problem distribution. Budget 30 min.
domain:
  name: pickplace2d
  objects: 1
seed: 0
collect:
  action_noise: 0.2  # perturbed execution, clean labels (DART)
train:
  rounds: 30
  batch_size: 256
  time_budget_min: 30
eval:
  episodes: 20
runtime:
  kind: ray
  task_nodes: 1
  motion_nodes: 1
  train_steps_per_call: 50
  publish_every: 500
  train_steps_per_plan: 30  # gradient steps per delivered plan, at most
  round_min: 1.0
buffers:
  capacity: 500000
