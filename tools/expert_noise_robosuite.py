"""How far the RoboSuite expert's DART noise takes the arm off its reference, and what
it costs the expert: for each noise setting, the expert's success on seeded problems
and the largest joint's deviation from the tracked reference (all rows, and the first
row of each step of a schema, e.g. where a grasp starts).

Each setting is STD:STEPS:SCHEMAS (the recipe's collect.action_noise,
action_noise_steps and action_noise_schemas, ``all`` for every schema):

    python tools/expert_noise_robosuite.py --objects cereal,milk --problems 6 \\
        --settings 0.05:1:all 0.3:10:moveto --start-of grasp
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402


def _setting(text: str) -> tuple[float, float, tuple[str, ...]]:
    try:
        std, steps, schemas = text.split(":")
        return float(std), float(steps), () if schemas == "all" else tuple(schemas.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--settings {text!r}: expected STD:STEPS:SCHEMAS, e.g. 0.3:10:moveto") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="cereal,milk")
    ap.add_argument("--problems", type=int, default=6)
    ap.add_argument("--seed", type=int, default=5000, help="the first problem's seed")
    ap.add_argument("--settings", type=_setting, nargs="+", default=[_setting("0.05:1:all"), _setting("0.3:10:moveto")])
    ap.add_argument("--start-of", default="grasp", help="the schema whose first rows' deviation gets a column")
    ap.add_argument("--domain", action="append", default=[], metavar="KEY=VALUE",
                    help="a domain setting, as tamprl plan --domain (repeatable)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import numpy as np
    import torch
    from tqdm import tqdm

    from tamprl.cli import domain_options
    from tamprl.data import keys
    from tamprl.domains import make_domain
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    small_net_cpu_mode()
    torch.set_num_threads(1)
    try:
        settings = {"objects": args.objects, **domain_options(argparse.Namespace(), args.domain)}
        domain = make_domain("robosuite-pickplace", settings)
    except Exception as exc:  # a bad --domain or --objects: say which
        sys.exit(f"expert_noise_robosuite: {exc}")
    if args.start_of not in domain.vocabulary.schemas:
        sys.exit(f"--start-of {args.start_of!r}: the schemas are {list(domain.vocabulary.schemas)}")
    solver = make_solver(domain)
    env = domain.make_env(seed=args.seed)

    class Watched(ExpertPolicy):
        """The expert, noting each row's deviation from its tracker's reference."""

        def act(self, td, active=None):
            st = self._envs.get(0)
            if st is not None and st.program is not None and not st.program.done:
                q = td.get(keys.STATE, td.get(keys.OBSERVATION)).reshape(-1)[:7].numpy()
                program = st.program.program
                d = float(np.max(np.abs(q - program.target)))
                self.deviations.append(d)
                if st.program.action.startswith(f"({args.start_of} ") and program.phase == 0 and program.k <= 1:
                    self.starts.append(d)
            return super().act(td, active)

    rows = []
    for std, steps, schemas in args.settings:
        dev, starts, success, lengths = [], [], 0, []
        for k in tqdm(range(args.problems), desc=f"noise {std} over {steps:g} steps", leave=False):
            expert = Watched(solver, action_noise=std, seed=k, noise_steps=steps, noise_schemas=schemas)
            expert.deviations, expert.starts = dev, starts
            roll = env.rollout(env.max_steps, expert, tensordict=env.reset_problem(domain.sample_problem(args.seed + k)),
                               auto_reset=False, break_when_any_done=True)
            success += bool(roll["next", keys.SUCCESS][-1].item())
            lengths.append(roll.shape[0])
        pct = lambda a, p: round(float(np.percentile(a, p)), 4) if a else None  # noqa: E731
        rows.append(dict(std=std, steps=steps, schemas=",".join(schemas) or "all",
                         success=success, problems=args.problems, mean_length=round(float(np.mean(lengths)), 1),
                         deviation_p50=pct(dev, 50), deviation_p90=pct(dev, 90),
                         start_p50=pct(starts, 50), start_p90=pct(starts, 90)))
    if args.json:
        print(json.dumps(dict(objects=args.objects, start_of=args.start_of, rows=rows)))
        return
    print(f"{args.objects}, {args.problems} problems from seed {args.seed}; deviation: the largest joint's from the"
          f" reference (rad); start: the first row of each {args.start_of}")
    print("| std | steps | schemas | expert success | mean length | deviation p50 | p90 | start p50 | p90 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['std']} | {r['steps']:g} | {r['schemas']} | {r['success']}/{r['problems']} | {r['mean_length']} |"
              f" {r['deviation_p50']} | {r['deviation_p90']} | {r['start_p50']} | {r['start_p90']} |")


if __name__ == "__main__":
    main()
