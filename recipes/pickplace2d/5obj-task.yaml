# 5 object(s), task feedback, and π_hi reads the held object's distance to its goal
# target at the scale of the transfer postcondition (features.held_proximity): the
# fourth task-feedback run's main transfer failure was π_hi not switching to place
# with the object 0.01-0.07 from its target.
extends: 5obj-noprox-task.yaml
domain:
  held_proximity: true
