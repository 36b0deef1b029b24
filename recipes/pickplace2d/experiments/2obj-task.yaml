# 2 object(s), task feedback (paper appendix A): after 10 weight versions an exploration
# node rolls the policy out under the execution monitor, collects negative examples
# and sends the states where π_hi goes wrong back to Q_task.
extends: ../2obj-nofeedback-nodes.yaml
feedback:
  task: true
  task_after: 10
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
exploration:
  push_tolerance: 0.1  # π_lo pushing another object ends the rollout ...
  push_backup: 3  # ... and asks for a plan from 3 steps before the contact
