# 5 object(s), motion feedback only, matched to the shipped tamp run: the held-proximity
# tamp recipe with task feedback off (its exploration settings then have no node to
# apply to), so the motion arm and the tamp arm differ only in feedback.task.
extends: 5obj.yaml
feedback:
  task: false
