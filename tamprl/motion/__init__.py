"""Motion refinement by sequential convex optimization."""

from tamprl.motion.config import SCOConfig
from tamprl.motion.sco import SCOResult, SCOSolver, TrajectoryProblem

__all__ = ["SCOConfig", "SCOResult", "SCOSolver", "TrajectoryProblem"]
