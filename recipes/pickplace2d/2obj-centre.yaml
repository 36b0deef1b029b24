# The moved-targets generalization test (paper 4.1): train with the targets on a ring in
# the middle of the free space, then test with them at the edges:
#   tamprl eval RUN/checkpoint.pt --episodes 200 --seed 2000000 --targets edges
# Both policies are kept from reading where the targets were in training: π_lo reads
# only the attention (relative displacements) and the gripper flag, π_hi's target slot
# starts from the held object's goal target.
extends: 2obj.yaml
domain:
  targets: centre
  motion_inputs: relative
  target_prior: true
