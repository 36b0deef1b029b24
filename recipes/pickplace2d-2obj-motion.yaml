# 2D pick-place, 2 objects, with motion feedback (paper 3.3) on the Ray node runtime:
# a task node and a motion node as actors, training in the driver; after 10 weight
# versions each refinement starts from a rollout of the current π_lo.
domain: pickplace2d
objects: 2
seed: 0
collect:
  action_noise: 0.2  # perturbed execution, clean labels (DART)
train:
  rounds: 25
  batch_size: 256
  time_budget_min: 60
eval:
  episodes: 20
runtime:
  kind: ray
  task_nodes: 1
  motion_nodes: 1
  train_steps_per_call: 50
  publish_every: 500
  train_steps_per_plan: 30  # about the no-feedback recipe's 500 steps per 20 episodes
  round_min: 1.0
feedback:
  motion: true
  motion_after: 10
buffers:
  capacity: 1000000
