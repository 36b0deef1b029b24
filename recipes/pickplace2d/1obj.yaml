# 1 object(s), tamp feedback: motion and task feedback together (the paper's full system).
extends: 1obj-motion.yaml
feedback:
  task: true
  task_after: 10
train:
  rounds: 10  # validation is at 100% from the first minute; the shipped checkpoint is round 9
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
