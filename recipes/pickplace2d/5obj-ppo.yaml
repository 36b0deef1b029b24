# PPO baseline at 5 objects (the paper reports none; ours gives 0.0% at 2): the 2-object
# PPO recipe on the 5-object env. Its time budget is at least the CPU time the
# 5-object tamp-feedback recipe gets (2 cores, 90 min).
extends: 2obj-ppo.yaml
domain:
  objects: 5
train:
  time_budget_min: 95
eval:
  episodes: 10  # a failed 5-object episode is 800 steps: keep the per-round check short
