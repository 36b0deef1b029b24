# 5 object(s), tamp feedback, with π_hi also reading every goal object's distance to
# its target (policy.goal_proximity) on top of the held object's: the shipped tamp
# recipe with that key alone. Of the tamp arm's 41 failures on 400 held-out episodes,
# 13 were π_hi dithering between actions, all after a push (README, the ablation).
extends: ../5obj.yaml
domain:
  goal_proximity: true
