# 5 object(s), tamp feedback, with π_hi reading no absolute position
# (policy.task_inputs: relative): the goal-proximity recipe with that key alone. At 2
# objects it took the moved-targets test from 91.0% to 100.0% at the edges; here the
# question is whether inputs that saturate with distance keep π_hi steady in the
# states a push leaves (positions unlike any the teacher showed), where the tamp arm's
# dithering failures came from.
extends: 5obj-tamp-goal-proximity.yaml
domain:
  task_inputs: relative
