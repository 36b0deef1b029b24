# The moved-targets test (paper 4.1) with π_hi also reading every goal object's
# distance to its target (policy.goal_proximity): which objects are done, in the same
# units at any layout. At the edges the held-proximity run's main failure was π_hi
# flipping between grasping and placing an object already on its target.
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --targets edges
extends: 2obj-centre-proximity.yaml
domain:
  goal_proximity: true
