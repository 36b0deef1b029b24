# 5 object(s), tamp feedback (motion and task feedback together) with π_hi reading the
# held object's distance to its goal target (policy.held_proximity), as the fifth
# task-feedback run: the two recipes differ only in feedback.motion.
extends: 5obj-noprox-tamp.yaml
domain:
  held_proximity: true
