"""Every registered domain through the whole pipeline, on its default settings:
plan, refine, execute, env specs, an expert in a TorchRL Collector, each policy kind's
forward pass, one training step and a short evaluation. A new domain passes this with
no change outside its own folder and the registry."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.domains import Domain, known_domains, make_domain
from tamprl.recipes import recipe_from_dict
from tamprl.seeds import EVAL_SEED_START
from tamprl.tamp.run import make_solver

SEEDS = (0, 1, 2)  # a majority must solve and execute: planners are seeded, physics is not bit-stable across CPUs


@pytest.fixture(scope="module", params=known_domains())
def domain(request) -> Domain:
    return make_domain(request.param)


@pytest.fixture(scope="module")
def solved(domain):
    """(problem, solution) for each seed."""
    solver = make_solver(domain)
    return [(p, solver.solve(p, seed=s)) for s in SEEDS for p in [domain.sample_problem(s)]]


def test_problems_are_seeded(domain):
    a, b = domain.sample_problem(7), domain.sample_problem(7)
    assert a.goal == b.goal and a.goal_facts() == b.goal_facts() and len(a.goal_facts()) > 0
    assert domain.sample_problem(7, evaluation=True).goal_facts()


def test_plan_refine_execute(domain, solved):
    ok = 0
    for problem, sol in solved:
        if not sol.solved:
            continue
        assert sol.steps and all(np.isfinite(s.traj).all() for s in sol.steps)
        assert sol.stats.sco_iterations > 0 and sol.stats.refinements >= len(sol.steps)
        run = domain.execute_plan(problem, sol.steps)
        assert run.control_steps > 0
        ok += bool(run.success)
    assert ok * 2 > len(SEEDS), f"{ok} of {len(SEEDS)} seeded problems solved and executed"


def test_vocabulary_labels_every_planned_action(domain, solved):
    vocab = domain.vocabulary
    assert vocab.slot_used.shape == (len(vocab.schemas), len(vocab.slots))
    for _, sol in solved:
        for action in sol.actions:
            task, params = vocab.label(action)
            assert 0 <= task < len(vocab.schemas)
            assert vocab.name(task, params) == action
            used = vocab.slot_used[task]
            assert all(0 <= p < n for p, n, u in zip(params, vocab.slot_sizes, used) if u)


def test_env_specs_and_the_observation_round_trip(domain):
    env = domain.make_env(seed=0)
    check_env_specs(env)
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([3])))
    for k in domain.observation_keys:
        assert k in td.keys() and domain.key_dim(k) == td[k].shape[-1]
    problem = domain.problem_from_observation(td[keys.OBSERVATION].numpy(), td[keys.GOAL].numpy(), 3)
    assert problem.goal == domain.sample_problem(3).goal
    world = domain.world_from_env(env)
    assert domain.preconditions_hold(world, make_solver(domain).solve(domain.sample_problem(3), seed=3).actions[0])
    assert np.isfinite(domain.robot_point(td[keys.OBSERVATION].numpy())).all()
    # the progress measure: at reset the goal distance is the initial one, and positive
    assert env.initial_distance() > 0 and abs(env.goal_distance() - env.initial_distance()) < 1e-6


def test_expert_in_a_collector_fills_the_datasets(domain):
    from torchrl.collectors import Collector

    from tamprl.tamp.expert import ExpertPolicy

    env = domain.make_env(seed=0)
    expert = ExpertPolicy(make_solver(domain), seed=0)
    collector = Collector(env, expert, frames_per_batch=env.max_steps, total_frames=env.max_steps,
                          auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    task, motion = B.supervision(batch, domain.observation_keys)
    assert len(task) > 0 and len(motion) == len(task)
    assert motion[keys.ACTION].shape[-1] == domain.action_spec().shape[-1]
    assert motion[keys.ATTENTION].shape[-1] > 0
    assert (motion[keys.ACTION].abs() <= 1.0).all()


@pytest.fixture(scope="module")
def rows(domain):
    """A seeded expert episode's supervision rows."""
    from tamprl.tamp.expert import ExpertPolicy

    env = domain.make_env(seed=0)
    frames = domain.expert_episode(env, ExpertPolicy(make_solver(domain), seed=0), domain.sample_problem(0))
    return B.supervision(frames, domain.observation_keys)


@pytest.mark.parametrize("kind", ["hierarchical", "flat", "gaussian"])
def test_every_policy_kind_acts_in_the_env(domain, kind):
    from tamprl.policies.kinds import build_policy

    recipe = recipe_from_dict({"domain": {"name": domain.name},
                               "policy": {"kind": kind},
                               "train": {"algorithm": "ppo" if kind == "gaussian" else "imitation"}}, "<test>")
    policy = build_policy(recipe, domain)
    env = domain.make_env(seed=0)
    with torch.no_grad():
        out = policy(env.reset())
    assert out[keys.ACTION].shape == env.action_spec.shape
    assert env.action_spec.is_in(out[keys.ACTION].clamp(-1, 1))


def test_one_training_step_and_a_short_evaluation(domain, rows):
    from tamprl.evaluation import evaluate
    from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
    from tamprl.policies.kinds import build_policy

    task_rows, motion_rows = rows
    recipe = recipe_from_dict({"domain": {"name": domain.name}}, "<test>")
    policy = build_policy(recipe, domain)
    batch_t = task_rows[:64].clone()
    batch_t.set("negative", torch.zeros(len(batch_t), dtype=torch.bool))
    losses = [TaskImitationLoss(policy.task_policy)(batch_t)["loss_task"],
              MotionImitationLoss(policy.motion_policy)(motion_rows[:64].clone())["loss_motion"]]
    total = sum(losses)
    total.backward()
    grads = [p.grad for p in policy.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    res = evaluate(policy.eval(), domain, 2, EVAL_SEED_START)
    assert res.episodes == 2 and 0.0 <= res.success_rate <= 1.0 and np.isfinite(res.distance_reduced)
    reference = evaluate(policy, domain, 2, EVAL_SEED_START, fast=False)  # through the torch modules
    assert reference.episodes == 2 and np.isfinite(reference.distance_reduced)
