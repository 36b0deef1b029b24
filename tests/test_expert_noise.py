"""The expert's DART noise: independent or correlated over control steps, and only on
the schemas a recipe names."""

import numpy as np
import pytest

from tamprl.recipes import RecipeError, load_recipe
from tamprl.tamp.expert import ExpertPolicy
from tamprl.tamp.run import make_solver
from conftest import domain_2d

SIGMA = 0.2


def _noise(expert, steps: int, rows: int = 4, reset_row0: bool = False, task=None) -> np.ndarray:
    """(steps, rows, A) of executed minus planned controls, planned controls all zero."""
    out = []
    reset = np.zeros(rows, bool)
    reset[0] = reset_row0
    for _ in range(steps):
        out.append(expert.perturb(np.zeros((rows, expert.action_dim), np.float32), new_episode=reset, task=task))
    return np.stack(out)


def _lag1(x: np.ndarray) -> float:
    return float(np.corrcoef(x[:-1], x[1:])[0, 1])


@pytest.fixture(scope="module")
def solver():
    return make_solver(domain_2d(objects=1))


def test_correlated_noise_keeps_its_std_and_drifts_over_steps(solver):
    drift = _noise(ExpertPolicy(solver, action_noise=SIGMA, seed=0, noise_steps=10), 6000)
    white = _noise(ExpertPolicy(solver, action_noise=SIGMA, seed=0), 6000)
    for n in (drift, white):
        assert n[..., 3].max() == n[..., 3].min() == 0.0  # the gripper is not perturbed
        assert abs(n[..., :3].std() / SIGMA - 1) < 0.1  # the same std either way
    rho = np.exp(-1 / 10)
    assert np.allclose([_lag1(drift[:, r, c]) for r in range(4) for c in range(3)], rho, atol=0.05)
    assert np.allclose([_lag1(white[:, r, c]) for r in range(4) for c in range(3)], 0.0, atol=0.06)
    # what moves an arm is the noise summed over steps: 10 steps of drift sum to far more than 10 independent draws
    assert np.abs(drift[:6000 // 10 * 10, 0, 0].reshape(-1, 10).sum(1)).mean() > \
        2 * np.abs(white[:6000 // 10 * 10, 0, 0].reshape(-1, 10).sum(1)).mean()


def test_a_new_episode_draws_its_noise_afresh(solver):
    n = _noise(ExpertPolicy(solver, action_noise=SIGMA, seed=1, noise_steps=10), 4000, reset_row0=True)
    assert abs(_lag1(n[:, 0, 0])) < 0.06  # row 0 starts a new episode every step
    assert _lag1(n[:, 1, 0]) > 0.8  # the others drift on


def test_noise_only_on_the_schemas_named(solver):
    names = solver.domain.vocabulary.schemas
    expert = ExpertPolicy(solver, action_noise=SIGMA, seed=2, noise_steps=5, noise_schemas=(names[1],))
    task = np.array([0, 1, 2, 1])
    n = _noise(expert, 200, task=task)
    assert np.all(n[:, [0, 2]] == 0.0)
    assert np.all(n[:, [1, 3], :3].std(0) > SIGMA / 3)
    with pytest.raises(ValueError, match="unknown schema.*'fly'"):
        ExpertPolicy(solver, action_noise=SIGMA, noise_schemas=("fly",))
    with pytest.raises(ValueError, match="noise_steps must be at least 1"):
        ExpertPolicy(solver, action_noise=SIGMA, noise_steps=0.5)


def test_recipe_names_a_bad_noise_schema_or_correlation():
    with pytest.raises(RecipeError, match=r"collect.action_noise_schemas=\[fly\].*unknown schema 'fly'.*moveto-and-grasp"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["collect.action_noise_schemas=[fly]"])
    with pytest.raises(RecipeError, match="collect.action_noise_steps must be at least 1"):
        load_recipe("recipes/pickplace2d/smoke.yaml", ["collect.action_noise_steps=0"])
    r = load_recipe("recipes/pickplace2d/smoke.yaml", ["collect.action_noise_schemas=[transfer]",
                                                       "collect.action_noise_steps=8"])
    assert r.collect.action_noise_schemas == ["transfer"] and r.collect.action_noise_steps == 8.0


def test_collector_workers_build_their_expert_with_the_recipes_noise():
    from tamprl.data.collection import make_expert
    from tamprl.domains.pickplace2d.config import PickPlace2DConfig

    expert = make_expert("pickplace2d", PickPlace2DConfig(objects=1), 0.2, seed=3, noise_steps=8,
                         noise_schemas=("transfer",))
    assert expert.action_noise == 0.2 and expert.noise_steps == 8.0
    assert [bool(x) for x in expert._noisy] == [n == "transfer" for n in expert.domain.vocabulary.schemas]
