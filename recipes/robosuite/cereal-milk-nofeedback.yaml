# The cereal+milk ablation (paper 4.2), no feedback: the tamp recipe with both loops off,
# so only the problem distribution supervises (same runtime and budget).
extends: cereal-milk.yaml
feedback:
  motion: false
  task: false
