# 5 object(s), no feedback, matched to the other held-proximity arms: the held-proximity
# tamp recipe with motion and task feedback off (the no-feedback arm of
# pickplace2d-5obj-nofeedback.yaml predates the transfer servo and has no proximity input).
extends: 5obj.yaml
feedback:
  motion: false
  task: false
