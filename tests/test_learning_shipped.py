"""The shipped 2D checkpoints: they load on a fresh clone with the recipes they were
trained with (their recipes are in the layout from before the domain section, upgraded
on load), and they evaluate on seeded held-out problems the way the README says.

A rollout of a trained policy is chaotic: float32 kernels round differently from one
x86-64 CPU to another (seen on an AMD EPYC), so an action switch may come a step
earlier and an episode near the edge may go the other way. The evaluations therefore
assert bounds that leave one or two episodes to rounding below what these seeds gave
when measured (the figures the old exact assertions pinned), never which seeds fail or
how long a failure ran."""

import numpy as np
import pytest
import torch

from learning_helpers import CHECKPOINTS, evaluate_with_failures, shipped
from tamprl.data import keys
from tamprl.evaluation import evaluate
from tamprl.training.checkpoints import load_policy

# the checkpoints these tests evaluate, and what their recipes must say
RECIPES = {
    "1obj-nofeedback": dict(objects=1), "2obj-nofeedback": dict(objects=2), "2obj-motion-early": dict(objects=2),
    "2obj-tamp-early": dict(objects=2), "1obj": dict(objects=1),
    # the final 2-object policy: obstacle features, trained with the push watch
    "2obj": dict(objects=2, obstacles=2),
    "5obj-tamp-early": dict(objects=5, motion=True, task=True),
    "5obj": dict(objects=5, motion=True, task=True, obstacles=2, held_proximity=True, clearance=0.2),
    "5obj-noprox-nofeedback": dict(objects=5, motion=False, task=False, obstacles=2, clearance=0.2),
    "5obj-noprox-task": dict(objects=5, motion=False, task=True),
    "5obj-task": dict(objects=5, task=True, held_proximity=True),
    "5obj-motion": dict(objects=5, motion=True, task=False, held_proximity=True),
    "5obj-nofeedback": dict(objects=5, motion=False, task=False, held_proximity=True),
    "5obj-tamp-goal-proximity": dict(objects=5, motion=True, task=True, goal_proximity=True, held_proximity=True),
    "4obj-goals124": dict(objects=4, goal_sizes=[1, 2, 4]),
    "2obj-centre": dict(objects=2, targets="centre", motion_inputs="relative", target_prior=True, held_proximity=False),
    "2obj-centre-proximity": dict(objects=2, targets="centre", motion_inputs="relative", target_prior=True,
                                  held_proximity=True),
    "2obj-centre-goal-proximity": dict(objects=2, targets="centre", goal_proximity=True, held_proximity=True),
    "2obj-centre-relative": dict(objects=2, targets="centre", task_inputs="relative", motion_inputs="relative",
                                 goal_proximity=True),
}


@pytest.mark.results
def test_shipped_checkpoints_load_with_the_recipes_they_were_trained_with():
    """Deterministic: each checkpoint's recipe (the old layout, upgraded) says what
    the README says of it, and its weights fit the policy that recipe builds."""
    for name, want in RECIPES.items():
        policy, recipe = load_policy(CHECKPOINTS / f"{name}.pt")
        assert recipe.domain_name == "pickplace2d" and recipe.policy.kind == "hierarchical", name
        for key, value in want.items():
            section = recipe.feedback if key in ("motion", "task") else recipe.domain
            assert getattr(section, key) == value, (name, key, getattr(section, key))
        state = torch.load(CHECKPOINTS / f"{name}.pt", weights_only=False)["policy"]
        assert {k: v.shape for k, v in policy.state_dict().items()} == {k: v.shape for k, v in state.items()}, name
    _, r = load_policy(CHECKPOINTS / "2obj.pt")
    assert r.exploration.push_tolerance > 0
    _, r = load_policy(CHECKPOINTS / "5obj.pt")
    assert r.exploration.push_tolerance > 0 and r.exploration.push_recovery and r.exploration.stall_steps == 20
    _, r = load_policy(CHECKPOINTS / "5obj-noprox-task.pt")
    assert r.exploration.push_recovery and r.exploration.episodes_per_plan == 0.5


def _full_length(domain, failed) -> bool:
    """Every failure ran to the step limit (an episode ends early only on success)."""
    limit = domain.make_env(seed=0, evaluation=True).max_steps
    return all(length == limit for _, length in failed)


@pytest.mark.results
@pytest.mark.slow
@pytest.mark.parametrize("name", ["1obj-nofeedback", "2obj-nofeedback", "2obj-motion-early", "2obj-tamp-early",
                                  "1obj", "2obj"])
def test_shipped_checkpoint_evaluates_on_a_fresh_clone(name):
    """1 and 2 objects, 95-100% on 200-300 held out (README); these 10 seeded problems
    all succeed as measured; the bound leaves two to rounding."""
    policy, recipe, domain = shipped(name)
    res = evaluate(policy, domain, 10, seed=2_000_000)  # seeded: the same 10 held-out problems every run
    assert res.success_rate >= 0.8 and res.distance_reduced > 75


@pytest.mark.results
@pytest.mark.slow
@pytest.mark.parametrize("name,seed,at_least,distance", [
    # the interim tamp-feedback policy (71.5% on 200): 4 of these 6 measured
    ("5obj-tamp-early", 2_000_000, 3, 50),
    # the shipped tamp policy with the held object's proximity (91.0% on 200, 90.3% on 300): 5 of 6 measured
    ("5obj", 2_000_042, 4, 60),
    # the no-feedback arm of the older ablation (62.0% on 200): 3 of 6 measured, failures are
    # transfers at the target with π_hi never switching to place (what task feedback is for)
    ("5obj-noprox-nofeedback", 2_000_000, 2, 35),
    # the task-feedback arm of the older ablation (86.5% on 200): 5 of 6 measured
    ("5obj-noprox-task", 2_000_004, 4, 60),
    # the fifth task-feedback run, with the held object's proximity (90.0% on 200): 4 of 6 measured
    ("5obj-task", 2_000_020, 3, 60),
    # the matched arms without task feedback (motion feedback 89.0% on 400, none 85.75%): 5 and 4 of 6 measured
    ("5obj-motion", 2_000_023, 4, 55),
    ("5obj-nofeedback", 2_000_023, 3, 45),
    # the tamp arm with every goal object's proximity too (88.0% on 400): 5 of 6 measured
    ("5obj-tamp-goal-proximity", 2_000_000, 4, 60),
])
def test_shipped_5_object_checkpoint_evaluates(name, seed, at_least, distance):
    """Six seeded held-out 5-object problems: at least one success fewer than measured
    (a bound well under the README's rate), the distance reduced above the measured
    figure less what one more failure costs, and every failure an episode that ran to
    the step limit."""
    policy, recipe, domain = shipped(name)
    assert recipe.domain.objects == 5
    res, failed = evaluate_with_failures(policy, domain, 6, seed)
    assert res.success_rate >= at_least / 6 - 1e-9, (name, res, failed)
    assert res.distance_reduced > distance, (name, res)
    assert _full_length(domain, failed), failed


@pytest.mark.results
@pytest.mark.slow
def test_shipped_goal_size_checkpoint_solves_a_held_out_size():
    """The policy trained on goals naming 1, 2 or 4 of 4 objects (62.0% on 200 goals
    naming 3, README; these 6 seeded size-3 problems all succeed as measured); the
    3-object goals reach the policy as goal vectors with one object all zero."""
    policy, recipe, domain = shipped("4obj-goals124", eval_goal_sizes=[3])
    assert recipe.domain.goal_sizes == [1, 2, 4] and domain.config.for_evaluation().goal_sizes == [3]
    problem = domain.sample_problem(2_000_010, evaluation=True)
    assert len(problem.goal) == 3
    res = evaluate(policy, domain, 6, seed=2_000_010)
    assert res.success_rate >= 0.5 and res.distance_reduced > 55, res


@pytest.mark.results
@pytest.mark.slow
def test_shipped_moved_targets_checkpoints_reach_the_edges():
    """The policies trained with targets on the centre ring (94.5% on 200 with targets at
    the edges, README), the second also reading the held object's proximity: edge
    problems 2000000-2000005 all succeed as measured; at most one may go."""
    for name in ("2obj-centre", "2obj-centre-proximity"):
        policy, recipe, domain = shipped(name, targets="edges")
        assert recipe.domain.targets == "centre" and domain.config.targets == "edges"
        res = evaluate(policy, domain, 6, seed=2_000_000)
        assert res.success_rate >= 5 / 6 - 1e-9 and res.distance_reduced > 75, (name, res)


@pytest.mark.results
@pytest.mark.slow
def test_shipped_relative_task_inputs_checkpoint_reaches_the_edges_where_goal_proximity_fails():
    """The centre-trained policy with π_hi reading no absolute position (100% of 200 at
    the edges, README) against the same policy reading positions and every goal
    object's proximity (99.5% on the centre layout, 91.0% at the edges): on edge
    problems 2000000-2000005 the relative one solves nearly all (6 measured), the
    other fails some (3 measured: a transfer chosen with nothing held, after the first
    place at the right edge) that the relative one solves."""
    policy, recipe, domain = shipped("2obj-centre-relative", targets="edges")
    rel, rel_failed = evaluate_with_failures(policy, domain, 6, 2_000_000)
    assert rel.success_rate >= 5 / 6 - 1e-9 and rel.distance_reduced > 75, rel
    policy, recipe, domain = shipped("2obj-centre-goal-proximity", targets="edges")
    gp, gp_failed = evaluate_with_failures(policy, domain, 6, 2_000_000)
    assert 1 <= len(gp_failed) <= 4 and gp.success_rate < rel.success_rate, (gp_failed, rel_failed)
    assert {s for s, _ in gp_failed} - {s for s, _ in rel_failed}  # some that only the position-free π_hi solves
    assert _full_length(domain, gp_failed)


@pytest.mark.results
@pytest.mark.slow
def test_numpy_policy_follows_the_torch_policy_and_evaluates_alike():
    """Evaluation's NumPy snapshot writes what the torch policy writes, state by state
    along a torch rollout (5 objects, 2 obstacle slots; to float32 rounding); a batch
    goes to torch; seeded evaluations through both agree but for rounding (an episode
    near the edge may go the other way on another CPU, lengths to a few steps); and the
    trace a failure analysis reads is, array for array, the one env.rollout records for
    the same NumPy policy (the NumPy loop steps the env by env.advance)."""
    from tamprl.domains.pickplace2d.failures import classify
    from tamprl.domains.pickplace2d.policy_numpy import NumpyHierarchicalPolicy
    from tamprl.evaluation import EpisodeTrace

    policy, recipe, domain = shipped("5obj-noprox-task")
    fast = NumpyHierarchicalPolicy(policy, 5)
    assert isinstance(domain.fast_policy(policy), NumpyHierarchicalPolicy)
    env = domain.make_env(seed=0, evaluation=True)
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([2_000_004])))
    with torch.no_grad():
        roll = env.rollout(120, policy, tensordict=td, auto_reset=False)
    changes = 0
    for t in range(roll.shape[0]):
        state = roll[t].select(keys.OBSERVATION, keys.LIDAR, keys.GOAL).clone()
        got = fast(state.clone())
        for k in (keys.TASK, keys.TASK_PARAMS):
            assert torch.equal(got[k], roll[t][k]), (t, k)
        for k in (keys.TASK_LOGITS, keys.ATTENTION, keys.ACTION):
            assert torch.allclose(got[k], roll[t][k], atol=1e-5), (t, k)
        changes += t > 0 and not torch.equal(roll[t][keys.TASK], roll[t - 1][keys.TASK])
    assert changes >= 1  # the rollout crossed an action switch
    batch = roll[:4].select(keys.OBSERVATION, keys.LIDAR, keys.GOAL).clone()
    assert torch.allclose(fast(batch.clone())[keys.ACTION], roll[:4][keys.ACTION], atol=1e-5)

    # problems 2000004-2000009 (86.5% on 200; 5 of these 6 measured either way)
    traced = []
    numpy_res = evaluate(policy, domain, 6, 2_000_004, on_failure=lambda trace, problem: traced.append((trace, problem)))
    torch_res, torch_failed = evaluate_with_failures(policy, domain, 6, 2_000_004, fast=False)
    numpy_failed = {problem.seed for _, problem in traced}
    assert numpy_res.success_rate >= 4 / 6 - 1e-9 and torch_res.success_rate >= 4 / 6 - 1e-9
    assert len(numpy_failed ^ {s for s, _ in torch_failed}) <= 1  # rounding may flip one episode, not more
    if numpy_failed == {s for s, _ in torch_failed}:
        assert numpy_res.mean_length == pytest.approx(torch_res.mean_length, abs=5.0)
        assert numpy_res.distance_reduced == pytest.approx(torch_res.distance_reduced, abs=1.0)
    # tracing failures changes no episode
    plain = evaluate(policy, domain, 6, 2_000_004)
    assert (plain.success_rate, plain.mean_length, plain.distance_reduced) == (
        numpy_res.success_rate, numpy_res.mean_length, numpy_res.distance_reduced)

    # a failure's trace against env.rollout of the same NumPy policy (further seeds if these 6 had none)
    seed = 2_000_010
    while not traced and seed < 2_000_046:
        evaluate(policy, domain, 6, seed, on_failure=lambda trace, problem: traced.append((trace, problem)))
        seed += 6
    assert traced, "no failure in 42 held-out episodes of a policy measured at 86.5%"
    trace, problem = traced[0]
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([problem.seed])))
    with torch.no_grad():
        roll = env.rollout(env.max_steps, NumpyHierarchicalPolicy(policy, 5), tensordict=td, auto_reset=False,
                           break_when_any_done=True)
    reference = EpisodeTrace.from_rollout(roll)
    assert len(trace) == len(reference) == env.max_steps
    for field in ("task", "params", "obs"):
        assert np.array_equal(getattr(trace, field), getattr(reference, field)), field
    assert classify(trace, problem, 5) == classify(reference, env.problem, 5)


@pytest.mark.results
def test_an_evaluation_pool_runs_the_same_problems_in_worker_processes():
    """Two worker processes share the episodes: the same seeded problems come back in
    order, with failures' traces and problems for the analysis, and outcomes that agree
    with one process's but for rounding (each worker steps its own env)."""
    from tamprl.eval_pool import EvalPool

    policy, recipe, domain = shipped("5obj-noprox-task")
    serial_failed, pool_failed = [], []
    serial = evaluate(policy, domain, 6, 2_000_004,
                      on_failure=lambda trace, problem: serial_failed.append(problem.seed))
    with EvalPool(2) as pool:
        got = evaluate(policy, domain, 6, 2_000_004, pool=pool, recipe=recipe,
                       on_failure=lambda trace, problem: pool_failed.append((trace, problem)))
        again = evaluate(policy, domain, 6, 2_000_004, pool=pool, recipe=recipe)  # the workers are reused
    assert got.episodes == again.episodes == 6
    assert got.success_rate >= 4 / 6 - 1e-9 and serial.success_rate >= 4 / 6 - 1e-9
    seeds = [problem.seed for _, problem in pool_failed]
    assert seeds == sorted(seeds) and set(seeds) <= set(range(2_000_004, 2_000_010))
    assert len(set(seeds) ^ set(serial_failed)) <= 1  # rounding may flip one episode, not more
    assert all(len(trace) > 0 and trace.obs.shape[0] == len(trace) + 1 for trace, _ in pool_failed)
    assert again.success_rate == got.success_rate
    with pytest.raises(ValueError, match="recipe="):
        evaluate(policy, domain, 2, 2_000_004, pool=pool)
