# The cereal+milk ablation, motion feedback only (SCO warm-started from π_lo's rollout).
extends: cereal-milk.yaml
feedback:
  task: false
