# Generalisation: trained on goals of 1, 2 and 4 objects, tested on goals of 3 (paper 58%).
extends: all.yaml
domain:
  goal_sizes: [1, 2, 4]
  eval_goal_sizes: [3]
