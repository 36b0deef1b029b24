# RoboSuite pick-place, cereal and milk, no feedback on the rounds runtime: the can's
# best recipe (can-nofeedback.yaml) for two objects, with what the second object needed
# (docs/experiments/robosuite.md). Expert rounds with DART noise, then training; 2 h of
# training at most (issue 32's budget for cereal+milk), resumable.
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
  # the attention gives the wrist turn to the nearest grasp yaw: at 45 degrees off the
  # milk's faces the expert's turn flips sign, and a network averaged it into none
  grasp_turn: true
policy:
  # π_hi: one network shared by the objects; the flat MLP's choice for one object turned
  # on where the other stood (held-out switch rows 82.2% against 76.9%)
  task_net: objects
collect:
  # π_lo learns to hold where an approach or a carry arrived (data/arrival.py)
  arrival_rows: 3
  # DAgger with a takeover from round 25 (once the policy places objects): in 30% of the
  # episodes the learner drives up to 200 steps, then the expert plans from there
  policy_lead: 0.3
  policy_lead_steps: 200
  policy_lead_from: 25
train:
  rounds: 240
  time_budget_min: 120
  mix: [0.8, 0.2, 0.0]  # the learner-started episodes' rows: 20% of each batch
eval:
  every: 3  # a failing policy's validation costs as much as a round's expert episodes
