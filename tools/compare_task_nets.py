"""Retrain π_hi offline on a run's saved task rows and compare π_hi trunks
(``policy.task_net``) on plans they never saw: a question about π_hi's generalisation
answered on the same data, without a training run per setting.

    python tools/compare_task_nets.py RUN_DIR [--nets mlp,objects] [--steps 20000] [--lr LR] \
        [--held-out 0.2] [--seed 0] [--json]
    python tools/compare_task_nets.py --recipe RECIPE.yaml --buffer BUFFER_DIR ...

The rows are split by plan (``plan_id``): a share ``--held-out`` of the plans is held out.
Each trunk trains from the same seed with the recipe's Adam settings (``train.task_lr``
unless ``--lr``, ``train.task_l2``, ``train.batch_size``). Printed per trunk: accuracy on
the held-out rows (the action type, and type with object) and on the held-out rows where
the label changes and the row before each change, where π_hi's timing is decided.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402


def split_rows(plan, task, params, held_out: float, seed: int):
    """(train rows, held-out rows, held-out switch rows) as index arrays."""
    import numpy as np

    plans = np.unique(plan)
    k = max(1, int(round(len(plans) * held_out)))
    if k >= len(plans):
        raise SystemExit(f"--held-out {held_out}: {len(plans)} plans leave none to train on")
    test = np.isin(plan, np.random.default_rng(seed).choice(plans, k, replace=False))
    change = np.r_[True, (task[1:] != task[:-1]) | (params[1:] != params[:-1]) | (plan[1:] != plan[:-1])]
    switch = change | np.r_[change[1:], True]
    return np.flatnonzero(~test), np.flatnonzero(test), np.flatnonzero(test & switch)


def fit_and_score(recipe, rows, net: str, steps: int, lr: float, split, seed: int) -> dict:
    import numpy as np
    import torch

    from tamprl.data import keys
    from tamprl.objectives.task_imitation import TaskImitationLoss
    from tamprl.policies.kinds import build_policy

    r = dataclasses.replace(recipe, policy=dataclasses.replace(recipe.policy, task_net=net))
    torch.manual_seed(seed)
    tp = build_policy(r).task_policy
    loss = TaskImitationLoss(tp)
    opt = torch.optim.Adam(tp.parameters(), lr=lr, weight_decay=recipe.train.task_l2)
    train, test, switch = split
    g = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        batch = rows[torch.from_numpy(train)[torch.randint(len(train), (recipe.train.batch_size,), generator=g)]]
        out = loss(batch)
        opt.zero_grad()
        out["loss_task"].backward()
        opt.step()
    task, obj = rows[keys.TASK].numpy(), rows[keys.TASK_PARAMS][:, 0].numpy()

    def accuracy(idx):
        b = rows[torch.from_numpy(idx)]
        with torch.no_grad():
            t, p = tp.choose(b, tp.logits(b))
        ok_type = t.numpy() == task[idx]
        return float(ok_type.mean()), float((ok_type & (p[:, 0].numpy() == obj[idx])).mean())

    (tt, ta), (st, sa) = accuracy(test), accuracy(switch)
    return {"net": net, "steps": steps, "lr": lr, "seconds": time.perf_counter() - t0,
            "held_out_type": tt, "held_out_action": ta, "switch_type": st, "switch_action": sa}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", nargs="?", help="a run directory with checkpoint.pt and buffers/task")
    ap.add_argument("--recipe", help="instead of a run directory: the recipe ...")
    ap.add_argument("--buffer", help="... and a saved task buffer")
    ap.add_argument("--nets", default="mlp,objects", help="policy.task_net settings, comma separated")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--lr", type=float, default=0.0, help="Adam's learning rate (default: the recipe's train.task_lr)")
    ap.add_argument("--held-out", type=float, default=0.2, help="share of the plans held out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    args = ap.parse_args()
    from tamprl.recipes import TASK_NETS

    nets = [n.strip() for n in args.nets.split(",") if n.strip()]
    if not nets or any(n not in TASK_NETS for n in nets):
        raise SystemExit(f"--nets {args.nets!r}: policy.task_net must be 'mlp' or 'objects'")
    warnings.filterwarnings("ignore")
    import torch

    from tamprl.data import buffers as B
    from tamprl.data import keys
    from tamprl.recipes import load_recipe
    from tamprl.training.checkpoints import CHECKPOINT, load_policy

    if (args.run_dir is None) == (args.recipe is None and args.buffer is None):
        raise SystemExit("give a run directory, or --recipe and --buffer")
    if args.run_dir is not None:
        run = Path(args.run_dir)
        _, recipe = load_policy(run / CHECKPOINT)
        buffer = run / "buffers" / "task"
    else:
        if not (args.recipe and args.buffer):
            raise SystemExit("--recipe and --buffer go together")
        recipe, buffer = load_recipe(args.recipe), Path(args.buffer)
    _, parts = B.saved_rows(buffer)  # checked against its metadata, read only
    rows = torch.cat(parts) if len(parts) > 1 else parts[0]
    if keys.PLAN_ID not in rows.keys():
        raise SystemExit(f"{buffer}: no {keys.PLAN_ID} column, so its rows cannot be split by plan")
    split = split_rows(rows[keys.PLAN_ID].numpy(), rows[keys.TASK].numpy(), rows[keys.TASK_PARAMS][:, 0].numpy(),
                       args.held_out, args.seed)
    print(f"{buffer}: {len(rows)} rows; held out {len(split[1])} rows of {args.held_out:.0%} of the plans, "
          f"{len(split[2])} at a switch or before one")
    lr = args.lr or recipe.train.task_lr
    results = []
    print(f"{'trunk':8} {'steps':>7} {'lr':>8} {'s':>6} {'held-out type':>14} {'action':>8} {'switch type':>12} {'action':>8}")
    for net in nets:
        res = fit_and_score(recipe, rows, net, args.steps, lr, split, args.seed)
        results.append(res)
        print(f"{net:8} {args.steps:7d} {lr:8.1e} {res['seconds']:6.0f} {res['held_out_type']:14.2%} "
              f"{res['held_out_action']:8.2%} {res['switch_type']:12.2%} {res['switch_action']:8.2%}", flush=True)
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
