"""Which half of a RoboSuite hierarchical policy fails: its π_lo driven by the task
planner instead of its π_hi, on the held-out problems ``tamprl eval`` uses.

    python tools/oracle_task_robosuite.py runs/rs-cm-v2/checkpoint.pt [--episodes 20] \
        [--seed 2000000] [--grasp-delay 8] [--json]

The planner's π_hi keeps an action until its postcondition holds in the simulator (a
grasp also until the arm is at rest and ``--grasp-delay`` steps have passed, a putdown
until the hand has retreated, at most SETTLE_MAX steps more: where the expert's steps
end), then takes the first action of FF's plan from the state the simulator is in. Each
row of the table is one π_hi (the learned one as ``tamprl eval`` runs it, then the
planner's) over the same problems: success rate by robosuite's check, the goal distance
reduced, and the mean length of the successes. Where the planner's row is far above the
learned one, π_hi's choices are what fails; where both are low, π_lo.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402


# the arm at rest: its largest joint moved less than this in a control step (rad)
STILL = 0.005
SETTLE_MAX = 30
RETREATED = 0.75


def retreated(domain, world, action: str) -> bool:
    """The hand at least RETREATED of the putdown's retreat above the placed object's
    grasp point (the approach point is a whole retreat above it)."""
    from tamprl.domains.robosuite_pickplace import scene
    from tamprl.domains.robosuite_pickplace.motion import parse_action

    offset = domain.approach_offset(world, parse_action(action)[1])
    return bool(offset[2] + scene.APPROACH >= RETREATED * scene.APPROACH)


def planner_episode(domain, solver, env, policy, seed: int, grasp_delay: int) -> dict:
    """One episode of ``policy``'s π_lo under the task planner's switching, on the
    problem ``tamprl eval`` gives ``seed``."""
    import torch

    from tamprl.data import keys
    from tamprl.domains.robosuite_pickplace.motion import parse_action
    from tamprl.task.grounded import Plan

    vocab = domain.vocabulary
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([seed])))
    problem = env.problem
    d0 = env.initial_distance()
    goal = problem.goal_facts()
    current, held_for, replans, success, steps, reason = None, 0, 0, False, 0, "time"
    actions = []
    last_q = None
    for steps in range(1, env.max_steps + 1):
        world = domain.world_from_env(env)
        q = world.robot[:7].copy()
        still = last_q is not None and float(np.max(np.abs(q - last_q))) < STILL
        last_q = q
        done = current is None
        if not done and domain.postconditions_hold(world, current):
            # as the expert's steps end: a grasp once the fingers have settled, a putdown
            # once the hand has retreated above the object (at most SETTLE_MAX steps more);
            # an approach or a carry as soon as it arrives, as the execution monitor judges
            held_for += 1
            schema, _ = parse_action(current)
            if schema == "grasp":
                done = held_for > grasp_delay and (still or held_for >= SETTLE_MAX)
            elif schema == "putdown":
                done = retreated(domain, world, current) or held_for >= SETTLE_MAX
            else:
                done = True
        if done:
            plan = solver.task_plan(world, frozenset(), goal)
            replans += 1
            if not isinstance(plan, Plan) or not plan.actions:
                reason = "no plan"
                break
            current, held_for = plan.actions[0], 0
            actions.append(f"{steps}:{current}")
        task, params = vocab.label(current)
        td.set(keys.TASK, torch.tensor(task))
        td.set(keys.TASK_PARAMS, torch.tensor(params))
        td = policy.motion_policy(policy.attention(td))
        td = env.step(td)["next"]
        if bool(td[keys.SUCCESS]):
            success, reason = True, ""
            break
    offset = None
    if not success and current is not None and parse_action(current)[0] == "moveto":
        # where a moveto that never met its postcondition stopped (x, y, z in m)
        off = domain.approach_offset(domain.world_from_env(env), parse_action(current)[1])
        offset = [round(float(v), 4) for v in off]
    return {"seed": seed, "success": success, "steps": steps, "reason": reason, "plans": replans,
            "actions": actions, "last": current, "approach_offset": offset,
            "reduced": 100.0 * (d0 - env.goal_distance()) / max(d0, 1e-9)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2_000_000, help="first held-out problem seed")
    ap.add_argument("--grasp-delay", type=int, default=8,
                    help="steps a grasp runs on after its postcondition holds (the fingers settling)")
    ap.add_argument("--json", action="store_true", help="print every figure as JSON on the last line")
    args = ap.parse_args()
    if args.episodes < 1 or args.grasp_delay < 0:
        raise SystemExit("oracle_task_robosuite: --episodes must be at least 1 and --grasp-delay at least 0")
    warnings.filterwarnings("ignore")
    import torch
    from tqdm import tqdm

    from tamprl.evaluation import evaluate
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.recipes import domain_for_test
    from tamprl.tamp.run import make_solver
    from tamprl.training.checkpoints import load_policy

    small_net_cpu_mode()
    policy, recipe = load_policy(args.checkpoint)
    if recipe.domain_name != "robosuite-pickplace" or recipe.policy.kind != "hierarchical":
        raise SystemExit(f"{args.checkpoint}: needs a hierarchical robosuite-pickplace checkpoint, got "
                         f"domain.name {recipe.domain_name!r}, policy.kind {recipe.policy.kind!r}")
    domain = domain_for_test(recipe, {})
    learned = evaluate(policy, domain, args.episodes, args.seed, progress=True)
    solver = make_solver(domain)
    env = domain.make_env(seed=args.seed, evaluation=True)
    rows = []
    with torch.no_grad():
        for s in tqdm(range(args.seed, args.seed + args.episodes), desc="planner π_hi", leave=False):
            rows.append(planner_episode(domain, solver, env, policy, s, args.grasp_delay))
    ok = [r for r in rows if r["success"]]
    planner = {"success_rate": len(ok) / len(rows), "distance_reduced": float(np.mean([r["reduced"] for r in rows])),
               "mean_length": float(np.mean([r["steps"] for r in ok])) if ok else float("nan"),
               "no_plan": sum(r["reason"] == "no plan" for r in rows)}
    print(f"{args.checkpoint}: {args.episodes} held-out problems from seed {args.seed}")
    print("| π_hi | success | goal distance reduced | mean length (successes) |")
    print("|---|---|---|---|")
    print(f"| learned | {100 * learned.success_rate:.1f}% | {learned.distance_reduced:.1f}% | {learned.mean_length:.0f} |")
    print(f"| task planner | {100 * planner['success_rate']:.1f}% | {planner['distance_reduced']:.1f}% | "
          f"{planner['mean_length']:.0f} |")
    if planner["no_plan"]:
        print(f"(the planner found no plan from the state reached in {planner['no_plan']} episodes)")
    if args.json:
        print(json.dumps({"learned": {"success_rate": learned.success_rate, "distance_reduced": learned.distance_reduced,
                                      "mean_length": learned.mean_length},
                          "planner": planner, "episodes": rows}))


if __name__ == "__main__":
    main()
