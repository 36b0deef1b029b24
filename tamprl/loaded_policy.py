"""A shipped policy as something that acts: what ``tamprl.load_policy`` returns.

Scripts drive a checkpoint in the simulator's own API without knowing tamprl's
TensorDicts; each domain says what that API is (``Domain.native_policy``). The default
here is the domain's TorchRL env: ``act`` takes and returns its TensorDicts, so
``env.rollout(policy.max_steps, policy)`` works too.
"""

from __future__ import annotations

import torch


class LoadedPolicy:
    """``module``: the trained TensorDictModule; ``recipe``: the recipe it was trained
    with; ``domain``: its domain with the standard test's settings (``tamprl eval``'s:
    full goals, the default targets)."""

    def __init__(self, module, recipe, domain):
        self.module = module
        self.recipe = recipe
        self.domain = domain
        self._max_steps: int | None = None

    @property
    def env_kwargs(self) -> dict:
        """Keyword arguments of the env ``make_env`` builds (plain data)."""
        return self.domain.env_kwargs(evaluation=True)

    def make_env(self, seed: int = 0):
        """The domain's TorchRL env, as evaluation builds it."""
        return self.domain.make_env(seed=seed, evaluation=True)

    @property
    def max_steps(self) -> int:
        """Control steps an episode gets."""
        if self._max_steps is None:
            self._max_steps = int(self.make_env().max_steps)
        return self._max_steps

    def reset(self) -> None:
        """Call at each episode's start (adapters with state clear it)."""

    @torch.no_grad()
    def act(self, observation):
        """The env's TensorDict -> the same TensorDict with the policy's action."""
        return self.module(observation)

    def __call__(self, tensordict):
        return self.act(tensordict)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(domain={self.domain.name!r}, max_steps={self.max_steps})"
