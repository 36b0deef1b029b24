"""tamprl: task-and-motion planning as a teacher for robot policies."""

__version__ = "0.1.0"
