"""Shared fixtures and helpers of the test suite.

Markers (``pytest -m "not slow"`` is the quick run):
- ``slow``: trains, or rolls out many episodes (seconds to minutes each);
- ``ray``: starts a Ray instance;
- ``results``: evaluates shipped checkpoints on seeded held-out problems.
"""

from __future__ import annotations

import pytest

from tamprl.rendering import configure_headless_gl

# The tests render (pixels): choose MuJoCo's headless backend before anything imports
# mujoco, as the tamprl command does for itself.
configure_headless_gl()


def make_recipe(domain: str = "pickplace2d", **sections):
    """A validated recipe from sections given as dicts: ``make_recipe(objects=2,
    train={"rounds": 1})``; keys that are not sections go to the domain's section."""
    from tamprl.recipes import Recipe, recipe_from_dict
    import dataclasses

    names = {f.name for f in dataclasses.fields(Recipe)}
    section = {"name": domain, **{k: v for k, v in sections.items() if k not in names}}
    return recipe_from_dict({"domain": section, **{k: v for k, v in sections.items() if k in names}}, "<test>")


def domain_2d(**settings):
    """The 2D domain with these settings (``objects``, ``clearance``, ...)."""
    from tamprl.domains import make_domain

    return make_domain("pickplace2d", settings)


@pytest.fixture
def recipe():
    return make_recipe


@pytest.fixture(scope="session")
def solver_2d():
    """A TAMP solver on the 2D domain's default settings (plans any object count)."""
    from tamprl.tamp.run import make_solver

    return make_solver(domain_2d())


def pytest_collection_modifyitems(config, items):
    # Under pytest-xdist (the README's test command runs two workers with --dist
    # loadgroup), every Ray test runs on one worker, one after another: the kill test
    # finds its actors by process title and would find another Ray test's.
    for item in items:
        if item.get_closest_marker("ray"):
            item.add_marker(pytest.mark.xdist_group("ray"))
