"""Benchmark a motion node's plan execution: ``expert_episode`` against ``env.rollout``.

Refines one plan per seeded problem, then executes it with the DART-noised expert
both ways (``env.rollout`` with the expert as its policy, the reference, and the NumPy
loop in ``tamprl.domains.pickplace2d.expert_episode``), each followed by the split
into the task and motion rows the buffers take. MuJoCo, the expert's tracking and the
rows are the same both ways (``tests/test_collection.py``); the table gives medians
over repeats of the time a step, the rows per plan, and the ratio, the rollout's time
over the loop's.

    python tools/bench_expert_episode.py --objects 1,2,5 --problems 10 --repeats 3
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="1,2,5")
    ap.add_argument("--problems", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=0.2, help="DART action noise (the recipes' collect.action_noise)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch
    from tqdm import tqdm

    from tamprl.data import buffers as B
    from tamprl.domains import make_domain
    from tamprl.domains.pickplace2d.expert_episode import expert_episode
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    small_net_cpu_mode()
    torch.set_num_threads(1)
    rows_out = []
    for n in [int(x) for x in args.objects.split(",")]:
        domain = make_domain("pickplace2d", {"objects": n})  # the expert's domain: its objects are the env's
        solver = make_solver(domain, "ff", None)
        env = domain.make_env(seed=args.seed)
        plans = []
        for i in tqdm(range(args.problems), desc=f"{n} objects: refining", leave=False):
            problem = domain.sample_problem(args.seed + i)
            sol = solver.solve(problem, seed=args.seed + i)
            if sol.solved:
                plans.append((problem, sol.steps))

        def run(fast: bool) -> tuple[float, int]:
            steps = rows = 0
            t0 = time.perf_counter()
            for k, (problem, refined) in enumerate(plans):
                expert = ExpertPolicy(solver, action_noise=args.noise, seed=k)
                expert.follow(refined)
                if fast:
                    roll = expert_episode(env, expert, problem)
                else:
                    roll = env.rollout(env.max_steps, expert, tensordict=env.reset_problem(problem),
                                       auto_reset=False, break_when_any_done=True)
                task_td, _ = B.supervision(roll, domain.observation_keys)
                steps += roll.shape[0]
                rows += len(task_td)
            return (time.perf_counter() - t0) / max(steps, 1) * 1e3, rows

        times = {False: [], True: []}
        rows = {}
        for _ in tqdm(range(args.repeats), desc=f"{n} objects: executing", leave=False):
            for fast in (False, True):
                ms, rows[fast] = run(fast)
                times[fast].append(ms)
        slow, fast = statistics.median(times[False]), statistics.median(times[True])
        rows_out.append({"objects": n, "plans": len(plans), "rows_per_plan": rows[True] / max(len(plans), 1),
                         "same_rows": rows[True] == rows[False], "rollout_ms_per_step": slow,
                         "episode_ms_per_step": fast, "ratio": slow / fast})
    print(f"# plan execution, DART noise {args.noise}, medians of {args.repeats} repeats, one thread")
    print(f"{'objects':>7} {'plans':>5} {'rows/plan':>9} {'same rows':>9} {'env.rollout ms/step':>19} "
          f"{'expert_episode ms/step':>22} {'rollout / episode':>17}")
    for r in rows_out:
        print(f"{r['objects']:>7} {r['plans']:>5} {r['rows_per_plan']:>9.1f} {str(r['same_rows']):>9} "
              f"{r['rollout_ms_per_step']:>19.3f} {r['episode_ms_per_step']:>22.3f} {r['ratio']:>16.2f}x")
    if args.json:
        print(json.dumps(rows_out))


if __name__ == "__main__":
    main()
