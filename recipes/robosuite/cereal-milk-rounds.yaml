# RoboSuite pick-place, cereal and milk, no feedback on the rounds runtime: the can's
# best recipe (can-nofeedback.yaml) for two objects. Expert rounds with DART noise, then
# training; 2 h of training at most (issue 32's budget for cereal+milk), resumable.
extends: can-nofeedback.yaml
domain:
  objects: cereal,milk
train:
  rounds: 240
  time_budget_min: 120
