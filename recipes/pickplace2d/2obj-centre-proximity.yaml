# The moved-targets test (paper 4.1) on today's code, with π_hi also reading the held
# object's distance to its goal target (policy.held_proximity, the 5-object runs' key).
# It is a distance, not a position, so it means the same at the edges:
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --targets edges
extends: 2obj-centre.yaml
domain:
  held_proximity: true
