# 1 object(s), task feedback (paper appendix A): after 10 weight versions an exploration
# node rolls the policy out under the execution monitor, collects negative examples
# and sends the states where π_hi goes wrong back to Q_task.
extends: ../1obj-nofeedback-nodes.yaml
feedback:
  task: true
  task_after: 10
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
