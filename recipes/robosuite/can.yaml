# RoboSuite pick-place, the can alone, state observations, tamp feedback (the paper's
# full system, 4.2): task, motion, exploration and training nodes as Ray actors; motion
# feedback (SCO warm-started from π_lo's rollout) and task feedback (the execution
# monitor's negatives and requests) from weight version 10. Target: >= 99% held out in 1 h.
# Networks and rates: the paper's RoboSuite settings (appendix B).
domain:
  name: robosuite-pickplace
  objects: can
seed: 0
collect:
  action_noise: 0.05  # DART on the joint velocities (units of 1 rad/s); the clean control is the label
train:
  rounds: 60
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
runtime:
  kind: ray
  task_nodes: 1
  motion_nodes: 1
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
  train_steps_per_call: 50
  publish_every: 500
  train_steps_per_plan: 50  # gradient steps per delivered plan, at most
  round_min: 1.0
feedback:
  motion: true
  motion_after: 10
  task: true
  task_after: 10
exploration:
  delay_steps: 8  # the grasp's postcondition holds up to 7 steps before its expert switches (fingers closing)
  stall_steps: 20  # π_lo standing within 2 cm for 20 steps (1 s) with its action unfinished ...
  stall_distance: 0.02  # ... asks for a plan from there
buffers:
  capacity: 500000
