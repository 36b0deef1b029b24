# Generalisation: trained on goals of 1, 2 and 3 objects, tested on all four (paper 60%).
extends: all.yaml
domain:
  goal_sizes: [1, 2, 3]
  eval_goal_sizes: [4]
