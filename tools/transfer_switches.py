"""Where the expert's transfers hand over to place, against where the exploration
monitor says a transfer is done (the carried object within TRANSFER_DONE_TOL of its
target): on a run's saved buffers, or on fresh noisy expert episodes.

    python tools/transfer_switches.py --run RUN_DIR
    python tools/transfer_switches.py --expert 30 [--objects 5] [--noise 0.2] [--seed 3000] [--no-servo]

``--run``: the object's distance to its target at every transfer→place switch of
``buffers/task`` and ``buffers/explore_task`` (object still held), the labels of the
held rows near the target, and the held "place" negatives by distance (the states
where the monitor called π_hi's switch premature). ``--expert``: the same switch
distances on noisy expert episodes, their success and rows; ``--no-servo`` sets
``execute.SERVO_STEPS = 0``, the expert before the transfer servo.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

BINS = (0.0, 0.03, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3, 1.0, np.inf)


def _held_gaps(td, n: int):
    """Per row: the schema, whether the row's object parameter is held, and that
    object's distance to the row's target parameter (targets read off the goal)."""
    from tamprl.data import keys
    from tamprl.domains.pickplace2d.env import decode_world

    schema = td[keys.TASK].reshape(-1).numpy()
    params = td[keys.TASK_PARAMS].reshape(len(schema), -1).numpy()
    obs, goal = td[keys.OBSERVATION].numpy(), td[keys.GOAL].numpy()
    held = np.zeros(len(schema), bool)
    gap = np.full(len(schema), np.inf)
    for i in np.where(schema > 0)[0]:  # transfer and place rows name a target
        w = decode_world(obs[i], n, goal[i])
        held[i] = w.held == params[i, 0]
        gap[i] = float(np.hypot(*(w.obj_pos[params[i, 0]] - w.targets[params[i, 1]])))
    return schema, held, gap


def _switches(schema, held, gap, plan_id=None):
    from tamprl.domains.pickplace2d.features import SCHEMA_INDEX

    s = (schema[1:] == SCHEMA_INDEX["place-and-retreat"]) & (schema[:-1] == SCHEMA_INDEX["transfer"])
    if plan_id is not None:
        s &= plan_id[1:] == plan_id[:-1]
    i = np.where(s)[0] + 1
    return gap[i[held[i]]]


def _print_switches(name: str, g: np.ndarray) -> None:
    from tamprl.domains.pickplace2d.execute import TRANSFER_DONE_TOL

    pct = np.percentile(g, [10, 50, 90, 99]) if len(g) else [np.nan] * 4
    print(f"{name:<14}{len(g):>9}{100 * np.mean(g > TRANSFER_DONE_TOL) if len(g) else np.nan:>15.1f}%"
          + "".join(f"{p:>8.3f}" for p in pct))


def _header() -> None:
    print(f"{'source':<14}{'switches':>9}{'object > tol':>16}{'p10':>8}{'p50':>8}{'p90':>8}{'p99':>8}")


def from_run(run_dir: str, n: int) -> None:
    from tamprl.data import buffers as B
    from tamprl.data import keys

    loaded = {}
    for name in ("task", "explore_task", "neg"):
        path = os.path.join(run_dir, "buffers", name)
        if not B.saved(path):
            raise SystemExit(f"transfer_switches: {path} holds no saved buffer")
        buf = B.load_buffer(path, 2_000_000, 256)
        td = buf.storage.get(slice(0, len(buf)))
        loaded[name] = (td, _held_gaps(td, n))
    print(f"# {run_dir}: object-to-target distance at each held transfer->place switch")
    _header()
    for name in ("task", "explore_task"):
        td, (schema, held, gap) = loaded[name]
        _print_switches(name, _switches(schema, held, gap, td[keys.PLAN_ID].reshape(-1).numpy()))
    print("\n# held rows by object-to-target distance: labels (buffers), and 'place' negatives")
    print(f"{'distance':<14}{'task: transfer':>16}{'place':>8}{'explore: transfer':>19}{'place':>8}{'neg: place':>12}")
    rows = []
    for name in ("task", "explore_task", "neg"):
        td, (schema, held, gap) = loaded[name]
        closed = td[keys.OBSERVATION][:, 4].numpy() > 0.5
        rows.append((schema, held & (closed | (name == "neg")), gap))
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        cells = []
        for k, (schema, ok, gap) in enumerate(rows):
            b = ok & (gap >= lo) & (gap < hi)
            cells += [int((b & (schema == 2)).sum())] if k == 2 else [int((b & (schema == 1)).sum()), int((b & (schema == 2)).sum())]
        print(f"{f'{lo:.2f}-{hi:.2f}':<14}{cells[0]:>16}{cells[1]:>8}{cells[2]:>19}{cells[3]:>8}{cells[4]:>12}")


def from_expert(problems: int, n: int, noise: float, seed: int, servo: bool) -> None:
    from tamprl.data import buffers as B
    from tamprl.domains import make_domain
    from tamprl.domains.pickplace2d import execute
    from tamprl.domains.pickplace2d.expert_episode import expert_episode
    from tamprl.domains.pickplace2d.world import goal_satisfied
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    if not servo:
        execute.SERVO_STEPS = 0  # ActionProgram reads it per action: the expert before the servo
    domain = make_domain("pickplace2d", {"objects": n, "clearance": 0.2})
    solver = make_solver(domain, "ff", None)
    expert = ExpertPolicy(solver, action_noise=noise, seed=seed)
    env = domain.make_env(seed=seed)
    gaps, ok, rows = [], 0, 0
    for s in range(seed, seed + problems):
        problem = domain.sample_problem(s)
        task, _ = B.supervision(expert_episode(env, expert, problem), domain.observation_keys)
        ok += goal_satisfied(env.sim.object_positions(), problem.goal, problem.world.targets)
        rows += len(task)
        gaps.append(_switches(*_held_gaps(task, n)))
    print(f"# noisy expert: {n} objects, problems {seed}..{seed + problems - 1}, noise {noise}, "
          f"servo {'on' if servo else 'off'}: {ok}/{problems} episodes reach the goal, {rows} labelled rows")
    _header()
    _print_switches("expert", np.concatenate(gaps))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", help="a run directory with buffers/task, explore_task and neg")
    src.add_argument("--expert", type=int, metavar="PROBLEMS", help="noisy expert episodes on this many problems")
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--noise", type=float, default=0.2, help="DART noise (the recipes' collect.action_noise)")
    ap.add_argument("--seed", type=int, default=3000, help="first problem seed (and the noise seed)")
    ap.add_argument("--no-servo", action="store_true", help="the expert without the transfer servo")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    if args.run:
        from tamprl.training.checkpoints import load_policy

        _, recipe = load_policy(os.path.join(args.run, "checkpoint.pt"))
        from_run(args.run, recipe.domain.objects)
    else:
        from_expert(args.expert, args.objects, args.noise, args.seed, not args.no_servo)


if __name__ == "__main__":
    main()
