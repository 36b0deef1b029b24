"""tamprl: task-and-motion planning as a teacher for robot policies."""

from tamprl.rendering import configure_headless_gl

configure_headless_gl()  # before anything imports mujoco

__version__ = "0.1.0"
