# The moved-targets test (paper 4.1) with π_hi kept from absolute positions as π_lo is
# (policy.task_inputs: relative): it reads the robot, the objects and the targets only
# relative to one another (features.relative_progress), with saturating lengths. With
# every goal object's proximity, π_hi's edge failures came right after the first place
# at an edge target, in states it read through positions never seen in training.
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --targets edges
extends: 2obj-centre-goal-proximity.yaml
domain:
  task_inputs: relative
