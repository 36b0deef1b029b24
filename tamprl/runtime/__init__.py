"""Where the nodes run: one process round-robin (inline) or Ray actors (ray)."""

from tamprl.runtime.inline import run_inline

__all__ = ["run_inline", "run"]


def run(recipe, run_dir, progress: bool = True, verbose: bool = True, logger=None, trainer=None) -> list[dict]:
    """Train with the recipe's runtime (resuming ``run_dir``); returns the per-round history."""
    from tamprl.train import Trainer

    if recipe.train.algorithm == "ppo":
        from tamprl.baselines.ppo import PPOTrainer

        trainer = trainer or PPOTrainer(recipe, run_dir, progress=progress, verbose=verbose)
        return trainer.run(logger=logger)
    kind = recipe.runtime.kind
    if kind == "ray":  # the training actor owns the Trainer
        from tamprl.runtime.ray_runtime import run_ray

        return run_ray(recipe, run_dir, progress=progress, verbose=verbose, logger=logger)
    trainer = trainer or Trainer(recipe, run_dir, progress=progress, verbose=verbose)
    if kind == "rounds":
        return trainer.run(logger=logger)
    return run_inline(recipe, run_dir, progress=progress, verbose=verbose, logger=logger, trainer=trainer)
