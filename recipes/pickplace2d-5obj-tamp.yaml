# 5 object(s), tamp feedback: motion and task feedback together (the paper's full system).
extends: pickplace2d-5obj-motion.yaml
feedback:
  task: true
  task_after: 10
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
