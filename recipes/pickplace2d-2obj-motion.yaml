# 2 object(s), motion feedback (paper 3.3): after 10 weight versions every refinement
# starts from a rollout of the current π_lo and stays near it.
extends: pickplace2d-2obj-nofeedback.yaml
feedback:
  motion: true
  motion_after: 10
