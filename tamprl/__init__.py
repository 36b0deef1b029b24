"""tamprl: task-and-motion planning as a teacher for robot policies.

Importing tamprl changes nothing process-wide: the ``tamprl`` command chooses MuJoCo's
headless GL backend itself (:func:`tamprl.rendering.configure_headless_gl`), and a
script that renders before anything imports mujoco can call it too.
"""

__version__ = "0.1.0"


def load_policy(checkpoint):
    """(policy, recipe) from a run's checkpoint or a shipped policy file."""
    from tamprl.training.checkpoints import load_policy as _load

    return _load(checkpoint)
