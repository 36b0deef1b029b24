# 5 object(s), task feedback with the held object's proximity (the best 5-object recipe),
# and the budget's last 5 minutes polish: training alone on everything collected, the
# learning rates decaying to 5% (train.polish_min). On the sixth run's buffers offline,
# 20,000 such steps took 86.3% to 88.0% on 300 held-out episodes (constant rates: 87.0%).
extends: pickplace2d-5obj-task-proximity.yaml
train:
  polish_min: 5
