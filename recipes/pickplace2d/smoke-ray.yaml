# The node architecture (paper 3.1) on Ray: task, motion, exploration and training nodes
# as actors (a local Ray instance starts), motion and task feedback after two weight
# versions. About 2 minutes.
domain:
  name: pickplace2d
  objects: 1
seed: 0
collect:
  action_noise: 0.2
train:
  rounds: 2
  batch_size: 128
  time_budget_min: 5
eval:
  episodes: 5
runtime:
  kind: ray
  task_nodes: 1
  motion_nodes: 1
  train_steps_per_call: 25
  publish_every: 100
  round_min: 0.5
feedback:
  motion: true
  motion_after: 2
  task: true  # an exploration node under the execution monitor (appendix A)
  task_after: 2
buffers:
  capacity: 50000
