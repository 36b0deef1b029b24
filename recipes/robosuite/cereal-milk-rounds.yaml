# RoboSuite pick-place, cereal and milk, no feedback on the rounds runtime: the can's
# best recipe (can-nofeedback.yaml) for two objects. Expert rounds with DART noise, then
# training; 2 h of training at most (issue 32's budget for cereal+milk), resumable.
extends: can-nofeedback.yaml
domain:
  objects: cereal,milk
  # π_lo reads the arm, the fingers and the attention (the action's object's block and
  # its kind, domain.object_kind): an action on one object looks the same whatever else
  # stands in the scene. With the whole observation the first pick failed for 15 rounds.
  motion_inputs: robot
  # ...and so the expert's grasp yaw is the one nearest the hand's, whatever stands beside
  # (a neighbour in the way makes refinement retry or replan): 24 of 24 problems still
  # execute (tools/bench_tamp_robosuite.py --domain neighbour_yaw=false)
  neighbour_yaw: false
train:
  rounds: 240
  time_budget_min: 120
eval:
  every: 3  # a failing policy's validation costs as much as a round's expert episodes
