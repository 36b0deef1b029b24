# The moved-targets generalization test (paper 4.1): train with the targets on a ring in
# the middle of the free space, then test with them at the edges:
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --targets edges
extends: pickplace2d-2obj-tamp.yaml
env:
  targets: centre
