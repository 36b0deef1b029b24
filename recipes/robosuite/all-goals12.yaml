# Generalisation to held-out goals (paper 4.2): all four objects in the scene, trained on
# goals that name 1 or 2 of them, tested on goals of 3 (paper 48%).
extends: all.yaml
domain:
  goal_sizes: [1, 2]
  eval_goal_sizes: [3]
