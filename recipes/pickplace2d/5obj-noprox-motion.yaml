# 5 object(s), motion feedback (paper 3.3): after 10 weight versions every refinement
# starts from a rollout of the current π_lo and stays near it.
extends: 5obj-noprox-nofeedback.yaml
feedback:
  motion: true
  motion_after: 10
