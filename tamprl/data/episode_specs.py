"""The entries every tamprl env shares beside its domain's own: the problem seed (also
the reset state), the step count, the success flag, the reward and the done flags.
One definition, so the collectors, buffers and evaluation see the same keys in every
domain."""

from __future__ import annotations

import numpy as np
import torch
from torchrl.data import Categorical, Composite, Unbounded

from tamprl.data import keys
from tamprl.seeds import training_problem_seed


def set_episode_specs(env, observation: dict) -> None:
    """Sets ``env``'s observation spec (the domain's ``observation`` entries plus the
    shared ones), state, reward and done specs; the action spec is the domain's."""
    env.observation_spec = Composite({
        **observation,
        keys.PROBLEM_SEED: Unbounded((1,), dtype=torch.int64),
        "step_count": Unbounded((1,), dtype=torch.int64),
        keys.SUCCESS: Categorical(2, (1,), dtype=torch.bool),
    })
    env.state_spec = Composite({keys.PROBLEM_SEED: Unbounded((1,), dtype=torch.int64)})
    env.reward_spec = Unbounded((1,), dtype=torch.float32)
    env.full_done_spec = Composite(
        done=Categorical(2, (1,), dtype=torch.bool),
        terminated=Categorical(2, (1,), dtype=torch.bool),
        truncated=Categorical(2, (1,), dtype=torch.bool),
    )


def episode_entries(seed: torch.Tensor, steps: int, success: bool, truncated: bool) -> dict:
    """The shared entries of one step's TensorDict (success terminates, the step limit truncates)."""
    return {
        keys.PROBLEM_SEED: seed.clone(),
        "step_count": torch.tensor([steps]),
        keys.SUCCESS: torch.tensor([success]),
        "done": torch.tensor([success or truncated]),
        "terminated": torch.tensor([success]),
        "truncated": torch.tensor([truncated]),
    }


def reset_seed(tensordict, rng: np.random.Generator) -> int:
    """The problem seed a reset asks for (a ``problem_seed`` entry >= 0), else a fresh
    training seed from ``rng`` (never one of evaluation's)."""
    if tensordict is not None and keys.PROBLEM_SEED in tensordict.keys():
        s = int(tensordict[keys.PROBLEM_SEED].reshape(-1)[0])
        if s >= 0:
            return s
    return training_problem_seed(rng)

