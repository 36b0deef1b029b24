"""The policy kinds a recipe's ``policy.kind`` names, in a plain registry: each builder
takes the domain (what the policies read, sized from its env's specs) and the
recipe's ``policy`` section."""

from __future__ import annotations

from typing import Callable

from tamprl.policies.flat import FlatPolicy
from tamprl.policies.hierarchical import HierarchicalPolicy
from tamprl.policies.motion_policy import AttentionModule, MotionPolicy
from tamprl.policies.task_policy import TaskPolicy

POLICY_KINDS: dict[str, Callable] = {}


def register_policy_kind(name: str):
    def add(builder: Callable):
        POLICY_KINDS[name] = builder
        return builder

    return add


def build_policy(recipe, domain=None):
    """The recipe's policy (``policy.kind``) for its domain (built from the recipe when
    not given)."""
    domain = recipe.make_domain() if domain is None else domain
    kind = recipe.policy.kind
    if kind not in POLICY_KINDS:
        raise ValueError(f"policy.kind {kind!r} is unknown; known: {', '.join(POLICY_KINDS)}")
    return POLICY_KINDS[kind](domain, recipe.policy)


def _dims(domain, keys_) -> list[int]:
    return [domain.key_dim(k) for k in keys_]


def _action_dim(domain) -> int:
    return int(domain.action_spec().shape[-1])


@register_policy_kind("hierarchical")
def hierarchical(domain, cfg) -> HierarchicalPolicy:
    """π_lo ∘ attention ∘ π_hi (paper 3.2)."""
    inputs, vocab = domain.policy_inputs(), domain.vocabulary
    layout = None
    if cfg.task_net == "objects":
        if inputs.task_objects is None:
            raise ValueError(f"policy.task_net 'objects': domain {domain.name!r} does not say where its "
                             f"observation holds each object (PolicyInputs.task_objects); use 'mlp'")
        layout = inputs.task_objects
    task = TaskPolicy(
        inputs.task_keys, _dims(domain, inputs.task_keys), len(vocab.schemas), vocab.slot_sizes, vocab.slot_used,
        tuple(cfg.task_hidden), goal_features=inputs.task_features, goal_features_dim=inputs.task_features_dim,
        input_scales=inputs.task_scales, logit_prior=inputs.logit_prior, slot_rule=inputs.slot_rule,
        object_layout=layout,
    )
    motion = MotionPolicy(
        inputs.motion_keys, _dims(domain, inputs.motion_keys), inputs.attention_dim, _action_dim(domain),
        len(vocab.schemas), tuple(cfg.motion_hidden), input_scales=inputs.motion_scales,
        observation_entries=inputs.motion_entries, entry_scales=inputs.motion_entry_scales,
        objects=vocab.slot_sizes[vocab.object_slot] if inputs.motion_per_object else 1, object_slot=vocab.object_slot,
    )
    return HierarchicalPolicy(task, AttentionModule(inputs.attention), motion)


@register_policy_kind("flat")
def flat(domain, cfg) -> FlatPolicy:
    """One MLP from the observation to the control (the imitation baseline)."""
    inputs = domain.policy_inputs()
    return FlatPolicy(inputs.flat_keys, _dims(domain, inputs.flat_keys), _action_dim(domain), tuple(cfg.task_hidden),
                      input_scales=inputs.flat_scales)


@register_policy_kind("gaussian")
def gaussian(domain, cfg):
    """A tanh-Gaussian actor on the flat inputs (the PPO baseline)."""
    from tamprl.policies.gaussian import gaussian_actor

    keys_ = domain.policy_inputs().flat_keys
    return gaussian_actor(keys_, sum(_dims(domain, keys_)), _action_dim(domain), tuple(cfg.motion_hidden))
