# 2 object(s), tamp feedback: motion and task feedback together (the paper's full system).
extends: 2obj-motion.yaml
feedback:
  task: true
  task_after: 10
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
exploration:
  push_tolerance: 0.1  # π_lo pushing another object ends the rollout ...
  push_backup: 3  # ... and asks for a plan from 3 steps before the contact
