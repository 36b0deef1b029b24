# PPO baseline (paper 4.1: 12% at 1 object, 0% at 2): TorchRL's ClipPPOLoss with GAE on
# the same env, a tanh-Gaussian policy from observation + LIDAR + goal, the dense reward
# (object progress + reaching progress + success bonus). Its time budget is at least the
# CPU time the tamp-feedback recipe gets (2 cores, 30 min).
domain:
  name: pickplace2d
  objects: 2
  reward: shaped
seed: 0
collect:
  workers: 2  # env processes (MultiSyncCollector)
train:
  algorithm: ppo
  rounds: 1000
  time_budget_min: 35
eval:
  episodes: 20
policy:
  kind: gaussian
