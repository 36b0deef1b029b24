# The held-out goal-size test (paper 4.2): 4 objects, goals that move 1, 2 or 4 of them
# in training; test on goals that move 3:
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --goal-sizes 3
extends: 5obj-noprox-tamp.yaml
domain:
  objects: 4
  goal_sizes: [1, 2, 4]
