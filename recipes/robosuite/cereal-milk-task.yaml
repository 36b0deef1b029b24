# The cereal+milk ablation, task feedback only (the exploration node's negatives and requests).
extends: cereal-milk.yaml
feedback:
  motion: false
