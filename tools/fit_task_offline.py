"""Fit π_hi offline on a run's saved task buffer and compare policy settings on
held-out plans: a minute of supervised learning instead of a training run, for
questions about π_hi's inputs (here ``domain.input_scale``).

    python tools/fit_task_offline.py RUN_DIR/buffers/task --objects 5 --steps 4000 \
        [--input-scale uniform,per-entry] [--seed 0]

Rows are split 90/10 by plan id (every tenth plan held out). Each setting trains with the
recipe defaults (Adam, lr 1e-3, weight decay 4e-4, batch 256) from the same seed and
sees the same batches. The table gives held-out loss and accuracy: the whole action,
its type, and a transfer's object and target slots.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import warnings  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("buffer", help="a saved task buffer, e.g. RUN_DIR/buffers/task")
    ap.add_argument("--objects", type=int, required=True)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--input-scale", default="uniform,per-entry", help="settings to compare, comma separated")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import torch
    from tqdm import tqdm

    from tamprl.data import buffers as B
    from tamprl.data import keys
    from tamprl.domains.pickplace2d.config import INPUT_SCALES
    from tamprl.domains.pickplace2d.features import SCHEMA_INDEX
    from tamprl.objectives import TaskImitationLoss
    from tamprl.policies.cpu import small_net_cpu_mode
    from tamprl.policies.kinds import build_policy
    from tamprl.recipes import recipe_from_dict

    small_net_cpu_mode()
    settings = [s.strip() for s in args.input_scale.split(",") if s.strip()]
    for s in settings:
        if s not in INPUT_SCALES:
            raise SystemExit(f"--input-scale {s!r}: known settings are {', '.join(INPUT_SCALES)}")
    data = B.load_buffer(args.buffer)
    data = data[: len(data)]
    held_out = (data[keys.PLAN_ID].reshape(-1) % 10) == 0
    train, val = data[~held_out], data[held_out]
    print(f"# {args.buffer}: {len(data)} rows, {len(train)} train / {len(val)} held out, {args.steps} steps")
    print(f"{'input_scale':<12}{'val loss':>10}{'action acc':>12}{'type acc':>10}{'transfer obj':>14}{'transfer targ':>15}")
    for setting in settings:
        torch.manual_seed(args.seed)
        recipe = recipe_from_dict({"domain": {"name": "pickplace2d", "objects": args.objects, "input_scale": setting}},
                                  "fit_task_offline")
        pol = build_policy(recipe).task_policy
        loss = TaskImitationLoss(pol)
        t = recipe.train
        opt = torch.optim.Adam(pol.parameters(), lr=t.task_lr, weight_decay=t.task_l2)
        g = torch.Generator().manual_seed(args.seed)
        for _ in tqdm(range(args.steps), desc=setting, leave=False):
            batch = train[torch.randint(0, len(train), (t.batch_size,), generator=g)]
            out = loss(batch)["loss_task"]
            opt.zero_grad()
            out.backward()
            opt.step()
        with torch.no_grad():
            res = loss(val)
            task, params = val[keys.TASK].long(), val[keys.TASK_PARAMS].long()
            logits = pol.logits(val)
            type_acc = (pol.heads(logits)[0].argmax(-1) == task).float().mean().item()
            forced = pol.heads(logits, task)
            tr = task == SCHEMA_INDEX["transfer"]
            obj = (forced[1].argmax(-1)[tr] == params[tr, 0]).float().mean().item()
            targ = (forced[2].argmax(-1)[tr] == params[tr, 1]).float().mean().item()
        r = (res["loss_task"].item(), res["accuracy_task"].item(), type_acc, obj, targ)
        print(f"{setting:<12}{r[0]:>10.4f}{100 * r[1]:>11.1f}%{100 * r[2]:>9.1f}%{100 * r[3]:>13.1f}%{100 * r[4]:>14.1f}%")


if __name__ == "__main__":
    main()
