# 5 object(s), task feedback with held proximity, and a caught push no longer ends the
# monitored rollout: it requests its plans (the state before the contact and the
# contact itself) and the rollout goes on, so the stall watch sees where π_lo gets
# stuck after a push. The fifth task-feedback run's 48 failures on 400 held-out
# episodes all pushed an object, and most then stood still, while its exploration
# caught 1,962 pushes and only 13 stalls: the rollouts ended before the stalls.
# Measured (88b087d): 388 stalls caught, 87.0% on 200 held out, 87.3% on 400 (the
# fifth run: 90.0%, 88.0%), with no fewer grasps that never close: not better.
extends: ../5obj-task.yaml
exploration:
  push_ends_rollout: false
