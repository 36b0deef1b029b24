"""Where the nodes run: one process round-robin (inline) or Ray actors (ray)."""

from tamprl.runtime.inline import run_inline

__all__ = ["run_inline", "run"]


def run(recipe, run_dir, progress: bool = True, verbose: bool = True, logger=None, trainer=None) -> list[dict]:
    """Train with the recipe's runtime (resuming ``run_dir``); returns the per-round
    history. ``trainer``: one :func:`tamprl.training.make_trainer` already built (the
    CLI builds it first, to report a bad resume before anything starts)."""
    from tamprl.training import make_trainer

    kind = recipe.runtime.kind
    if kind == "ray" and recipe.train.algorithm != "ppo":  # the training actor owns the trainer
        from tamprl.runtime.ray_runtime import run_ray

        return run_ray(recipe, run_dir, progress=progress, verbose=verbose, logger=logger)
    trainer = trainer or make_trainer(recipe, run_dir, progress=progress, verbose=verbose)
    if kind == "rounds" or recipe.train.algorithm == "ppo":
        return trainer.run(logger=logger)
    return run_inline(recipe, run_dir, progress=progress, verbose=verbose, logger=logger, trainer=trainer)
