# 5 object(s), task feedback (paper appendix A): after 10 weight versions an exploration
# node rolls the policy out under the execution monitor, collects negative examples
# and sends the states where π_hi goes wrong back to Q_task.
extends: 5obj-noprox-nofeedback.yaml
feedback:
  task: true
  task_after: 10
runtime:
  sample_prob: 0.5  # fresh problems half the time, so base supervision keeps coming
exploration:
  push_tolerance: 0.1  # π_lo pushing another object ends the rollout ...
  push_backup: 3  # ... and asks for a plan from 3 steps before the contact
  push_recovery: true  # ... and one from the contact itself: the way out
  stall_steps: 20  # π_lo standing still 20 steps with its action unfinished: a plan from there
  episodes_per_plan: 0.5  # as the tamp recipe: a 5-object monitored rollout costs about what a plan does
