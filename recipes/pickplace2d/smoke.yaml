# The whole pipeline in about a minute on 2 cores: expert collection with a TorchRL
# Collector, memmap buffers, π_hi/π_lo training, held-out evaluation, checkpoint, plot.
domain:
  name: pickplace2d
  objects: 1
seed: 0
collect:
  episodes_per_round: 6
train:
  rounds: 2
  steps_per_round: 150
  batch_size: 128
eval:
  episodes: 5
buffers:
  capacity: 20000
