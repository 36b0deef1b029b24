"""Recipes: every shipped file loads, a variant differs from its parent only where it
says, and a bad key or value is refused naming the file (or the command-line override)
and the key, the domain's keys as ``domain.<key>``."""

from dataclasses import asdict
from pathlib import Path

import pytest

from tamprl.recipes import RecipeError, load_recipe

SMOKE = "recipes/pickplace2d/smoke.yaml"


def test_every_robosuite_recipe_loads():
    paths = sorted(Path("recipes/robosuite").rglob("*.yaml"))
    assert paths
    for p in paths:
        r = load_recipe(p)  # raises RecipeError naming the file and key on a bad one
        assert r.domain_name == "robosuite-pickplace" and r.domain.object_names, p
    with pytest.raises(RecipeError, match=r"domain.stop_decel must be in \[0, 100\] .* got -1.0"):
        load_recipe(paths[0], ["domain.stop_decel=-1.0"])


def test_every_shipped_recipe_loads_and_the_ablations_differ_where_they_say():
    """Each file under recipes/pickplace2d/ is a valid recipe (a typo in one an
    experiment extends would only show at its launch), and a variant changes only what
    its comment says; the domain's keys compare as ("domain", key)."""
    paths = sorted(Path("recipes/pickplace2d").rglob("*.yaml"))
    assert len(paths) >= 20
    recipes = {str(p.relative_to("recipes")): load_recipe(p) for p in paths}  # raises RecipeError, naming the file, on a bad one
    assert {r.domain_name for r in recipes.values()} == {"pickplace2d"}
    parent = asdict(recipes["pickplace2d/5obj-task.yaml"])

    def changed(variant: dict, base: dict = parent) -> set:
        keys_ = {(section, k) for section in base if isinstance(base[section], dict)
                 for k in base[section] if base[section][k] != variant[section][k]}
        return keys_ | {(key, None) for key in base if not isinstance(base[key], dict) and base[key] != variant[key]}

    goon, polish = (asdict(recipes[f"pickplace2d/experiments/5obj-task-{x}.yaml"]) for x in ("goon", "polish"))
    assert changed(goon) == {("exploration", "push_ends_rollout")} and not goon["exploration"]["push_ends_rollout"]
    assert changed(polish) == {("train", "polish_min")} and polish["train"]["polish_min"] == 5
    # the tamp arm of the same: motion feedback on (motion_after only applies with it)
    tamp = asdict(recipes["pickplace2d/5obj.yaml"])
    assert changed(tamp) == {("feedback", "motion"), ("feedback", "motion_after")} and tamp["feedback"]["motion"]
    # the motion arm: the tamp arm with task feedback off
    motion = asdict(recipes["pickplace2d/5obj-motion.yaml"])
    assert changed(motion) == {("feedback", "motion"), ("feedback", "motion_after"), ("feedback", "task")}
    assert motion["feedback"]["motion"] and not motion["feedback"]["task"]
    # the no-feedback arm of the same: both off, the task arm with task feedback off (motion_after
    # is the motion recipe's, inert with motion feedback off)
    none = asdict(recipes["pickplace2d/5obj-nofeedback.yaml"])
    assert changed(none) == {("feedback", "task"), ("feedback", "motion_after")} and not none["feedback"]["motion"] and not none["feedback"]["task"]
    # the moved-targets recipe with the held object's proximity: that key alone
    centre = asdict(recipes["pickplace2d/2obj-centre-proximity.yaml"])
    assert changed(centre, asdict(recipes["pickplace2d/2obj-centre.yaml"])) == {("domain", "held_proximity")}
    assert centre["domain"]["held_proximity"] and centre["domain"]["targets"] == "centre"
    # and with every goal object's proximity too: that key alone on top
    both = asdict(recipes["pickplace2d/2obj-centre-goal-proximity.yaml"])
    assert changed(both, centre) == {("domain", "goal_proximity")} and both["domain"]["goal_proximity"]
    rel = asdict(recipes["pickplace2d/2obj-centre-relative.yaml"])
    assert changed(rel, both) == {("domain", "task_inputs")} and rel["domain"]["task_inputs"] == "relative"
    five = asdict(recipes["pickplace2d/experiments/5obj-tamp-goal-proximity.yaml"])
    assert changed(five, tamp) == {("domain", "goal_proximity")} and five["domain"]["goal_proximity"]
    # PPO at 5 objects: the 2-object PPO recipe on the 5-object env, with the longer budget
    ppo2, ppo5 = (asdict(recipes[f"pickplace2d/{n}obj-ppo.yaml"]) for n in (2, 5))
    assert changed(ppo5, ppo2) == {("domain", "objects"), ("train", "time_budget_min"), ("eval", "episodes")}
    assert ppo5["train"]["time_budget_min"] >= 90 and ppo5["train"]["algorithm"] == "ppo"
    assert (ppo2["domain"]["objects"], ppo5["domain"]["objects"]) == (2, 5)
    five_rel = asdict(recipes["pickplace2d/experiments/5obj-tamp-relative.yaml"])
    assert changed(five_rel, five) == {("domain", "task_inputs")} and five_rel["domain"]["task_inputs"] == "relative"


def test_recipe_errors_name_file_and_key(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text("domain:\n  name: pickplace2d\n  objects: 1\ntrain:\n  stpes_per_round: 3\n")
    with pytest.raises(RecipeError, match=r"typo.yaml: unknown key train.stpes_per_round"):
        load_recipe(bad)
    bad.write_text("domain:\n  name: pickplace2d\n  objects: two\n")
    with pytest.raises(RecipeError, match=r"typo.yaml: domain.objects must be int, got 'two'"):
        load_recipe(bad)
    bad.write_text("domain:\n  name: pickplace2d\n  objets: 2\n")
    with pytest.raises(RecipeError, match=r"typo.yaml: unknown key domain.objets"):
        load_recipe(bad)
    bad.write_text("domain:\n  name: kitchen\n")
    with pytest.raises(RecipeError, match="unknown domain 'kitchen'"):
        load_recipe(bad)
    with pytest.raises(RecipeError, match="recipe not found"):
        load_recipe(tmp_path / "nope.yaml")
    r = load_recipe(SMOKE, ["train.rounds=7", "train.task_lr=0.01", "domain.targets=edges"])
    assert r.train.rounds == 7 and r.train.task_lr == 0.01 and r.domain.targets == "edges"
    # an override's error names the override, not the file
    with pytest.raises(RecipeError, match="command-line override 'train.roundz=3': unknown key train.roundz; known: "):
        load_recipe(SMOKE, ["train.roundz=3"])
    with pytest.raises(RecipeError, match="command-line override 'domain.input_scale=log': "
                                          "domain.input_scale must be one of per-entry, uniform, got 'log'"):
        load_recipe(SMOKE, ["domain.input_scale=log"])
    with pytest.raises(RecipeError, match="gaussian .PPO. policy scales its inputs uniformly"):
        load_recipe("recipes/pickplace2d/1obj-ppo.yaml", ["domain.input_scale=per-entry"])
    with pytest.raises(RecipeError, match="exploration.stall_steps must be >= 0 and exploration.stall_distance > 0, "
                                          "got 20 and 0.0"):
        load_recipe(SMOKE, ["exploration.stall_steps=20", "exploration.stall_distance=0"])
    with pytest.raises(RecipeError, match="exploration.delay_steps_by_schema must be a mapping, got 3"):
        load_recipe(SMOKE, ["exploration.delay_steps_by_schema=3"])
    with pytest.raises(RecipeError, match="exploration.delay_steps_by_schema.moveto must be int, got 'x'"):
        load_recipe(SMOKE, ["exploration.delay_steps_by_schema={moveto: x}"])
    with pytest.raises(RecipeError, match="exploration.delay_steps_by_schema.moveto must be >= 0, got -1"):
        load_recipe(SMOKE, ["exploration.delay_steps_by_schema={moveto: -1}"])
    with pytest.raises(RecipeError, match=r"domain.clearance must be in \[0, 0.3\) .* got 0.35"):
        load_recipe(SMOKE, ["domain.clearance=0.35"])
    with pytest.raises(RecipeError, match="unknown key planner"):  # the planner section is gone: domain.clearance
        load_recipe(SMOKE, ["planner.clearance=0.1"])
    from tamprl.domains.pickplace2d.predicates import SAFETY

    assert load_recipe(SMOKE).domain.clearance == SAFETY  # the recipe default is the domain's


def test_an_old_layout_file_naming_an_unknown_domain_is_blamed_on_the_file(tmp_path):
    """A recipe file in the layout from before the domain section (``domain: NAME``) is
    still read (upgraded); an unknown name there must name the file like every other
    error of a file."""
    bad = tmp_path / "typo.yaml"
    bad.write_text("domain: kitchen\n")
    with pytest.raises(RecipeError, match="unknown domain 'kitchen'") as err:
        load_recipe(bad)
    assert str(err.value).startswith(f"{bad}: "), str(err.value)


@pytest.mark.parametrize("override,message", [
    ("train.rounds=0", "train.rounds must be at least 1, got 0"),
    ("eval.episodes=0", "eval.episodes must be at least 1, got 0"),
    ("eval.seed=5", "eval.seed must be >= 1000000 (training problems use the seeds below it), got 5"),
    ("seed=-1", "seed must be >= 0, got -1"),
    ("domain.objects=9", "domain.objects must be 1 to"),
    ("domain.eval_goal_sizes=[2]", "domain.eval_goal_sizes must lie in 1..objects (1)"),
    ("runtime.task_nodes=2", "runtime.task_nodes: not read under runtime.kind 'rounds'"),
    ("collect.policy_lead=1.5", "collect.policy_lead must be in [0, 1] (a share of the episodes), got 1.5"),
    ("collect.policy_lead_steps=0", "collect.policy_lead_steps must be at least 1, got 0"),
])
def test_recipe_values_the_runtime_would_misread_are_refused(override, message):
    """What validation refuses since the domain refactor: zero rounds or episodes,
    evaluation seeds among the training ones, keys the chosen runtime ignores; each
    error names the override that set the key."""
    with pytest.raises(RecipeError) as err:
        load_recipe(SMOKE, [override])
    assert f"command-line override {override!r}: " in str(err.value) and message in str(err.value), str(err.value)


def test_keys_a_node_runtime_ignores_are_refused(tmp_path):
    """collect.workers, collect.episodes_per_round and train.steps_per_round are the
    rounds runtime's: under runtime.kind inline they are errors, naming the file."""
    bad = tmp_path / "inline.yaml"
    bad.write_text("domain:\n  name: pickplace2d\n  objects: 1\nruntime:\n  kind: inline\ncollect:\n  workers: 2\n")
    with pytest.raises(RecipeError, match="inline.yaml: collect.workers: not read under runtime.kind 'inline'"):
        load_recipe(bad)
