"""The one place TensorDict key names live (DESIGN.md)."""

OBSERVATION = "observation"  # state vector
STATE = "state"  # the true state vector, where the observation is noisy (the expert plans from it)
LIDAR = "lidar"
PIXELS = "pixels"
GOAL = "goal"
ACTION = "action"  # control
TASK = "task"  # abstract action type index
TASK_PARAMS = "task_params"  # one index per parameter slot
TASK_LOGITS = "task_logits"
ATTENTION = "attention"  # continuous parameterization from the attention module
DONE = "done"
SUCCESS = "success"
EPISODE = "episode"
PLAN_ID = "plan_id"
PROBLEM_SEED = "problem_seed"
EXPERT_OK = ("info", "expert_ok")  # False where the expert could not plan
EXPERT_ACTION = ("info", "expert_action")  # the clean label when executed actions are perturbed
EXPERT_PLANS = ("info", "expert_plans")  # plans the expert made so far (in its worker)
EXPERT_FAILURES = ("info", "expert_failures")  # of which failed
AFTER_LEARNER = ("info", "after_learner")  # a row of an episode the learner started (tamp/handoff.py)
