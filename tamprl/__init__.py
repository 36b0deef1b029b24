"""tamprl: task-and-motion planning as a teacher for robot policies.

Importing tamprl changes nothing process-wide: the ``tamprl`` command chooses MuJoCo's
headless GL backend itself (:func:`tamprl.rendering.configure_headless_gl`), and a
script that renders before anything imports mujoco can call it too.
"""

__version__ = "0.1.0"


def load_policy(checkpoint):
    """A run's checkpoint or a shipped policy file, ready to act in its domain's own
    simulator API (:class:`tamprl.loaded_policy.LoadedPolicy`): ``env_kwargs``,
    ``reset()``, ``act(observation)``, ``max_steps``; ``.module`` and ``.recipe`` are
    the TorchRL policy and the recipe it was trained with."""
    from tamprl.training.checkpoints import load_policy as _load

    from tamprl.recipes import domain_for_test

    module, recipe = _load(checkpoint)
    domain = domain_for_test(recipe, {})  # what `tamprl eval` tests: full goals, the default targets
    return domain.native_policy(module, recipe)
