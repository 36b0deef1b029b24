# The all-noisy condition (paper 4.2): all four objects, Gaussian noise on the policies'
# observations with a standard deviation of 1% of each entry's initial range. The expert
# plans from the true state. Target: >= 75% held out.
extends: all.yaml
domain:
  observation_noise: 0.01
