"""The paper's asynchronous architecture (section 3.1): task, motion and training nodes.

Each node is a small class with a ``step()`` that does one unit of work and returns
what it did. The nodes only talk through their ports (queues, buffers, a weight
store), so the same classes run round-robin in one process (``runtime: inline``) or
as Ray actors (``runtime: ray``).
"""

from tamprl.nodes.exploration_node import ExplorationNode
from tamprl.nodes.messages import MotionRequest, TaskRequest
from tamprl.nodes.motion_node import MotionNode
from tamprl.nodes.queues import PriorityQueue
from tamprl.nodes.task_node import TaskNode
from tamprl.nodes.training_node import TrainingNode
from tamprl.nodes.weights import WeightStore

__all__ = ["ExplorationNode", "MotionNode", "MotionRequest", "PriorityQueue", "TaskNode", "TaskRequest", "TrainingNode", "WeightStore"]
