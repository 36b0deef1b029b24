# 5 object(s), task feedback with the held object's proximity (the best 5-object recipe),
# and the budget's last 5 minutes polish: training alone on everything collected, the
# learning rates decaying to 5% (train.polish_min). On the sixth run's buffers offline
# (tools/polish_offline.py), 20,000 such steps took 86.3% to 88.3% on 300 held-out
# episodes (constant rates: 87.0%). The run: 88.7% on 300 against 87.0% for its own
# policy before the polish, 87.5% on 400 for both: within noise, not better than the
# fifth run (89.0% on 300).
extends: ../5obj-task.yaml
train:
  polish_min: 5
