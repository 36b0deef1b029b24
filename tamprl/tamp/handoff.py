"""Expert labels on the states the learner visits: the learner drives the start of an
episode, then the expert plans from where it left the robot and finishes it.

Plain demonstrations only show the expert's own states. A policy that arrives 2-3 cm
off a grasp, or with its wrist turned, meets states no row taught (the cereal+milk
run's failures). DAgger (Ross et al. 2011) labels the learner's states with the
expert's action; a TAMP expert's action comes from a plan, so here the expert takes
over and executes its plan from the learner's state, and only its rows are kept.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from tamprl.data import keys
from tamprl.seeds import derive

LEARNER_FILE = "learner-policy.pt"  # in the run directory: the policy the collectors' learners load


class LearnerLead(TensorDictModuleBase):
    """An :class:`~tamprl.tamp.expert.ExpertPolicy` whose episodes, a ``share`` of them,
    start with the learner at the controls for a uniform 1..``max_steps`` steps. Their
    rows carry ``after_learner``: the collector puts the expert's ones in the
    exploration buffers, which ``train.mix`` gives their share of every batch (a round's
    few thousand rows would be lost in the base buffers' hundreds of thousands).

    The learner is the shipped-policy file at ``learner_path``, read again at an
    episode's start whenever the trainer has replaced it (collector workers live in
    other processes, so weights travel by file). Before the first file exists every
    episode is the expert's."""

    def __init__(self, expert, learner_path: str | Path, share: float, max_steps: int, seed: int = 0):
        super().__init__()
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"collect.policy_lead must be in [0, 1], got {share}")
        if max_steps < 1:
            raise ValueError(f"collect.policy_lead_steps must be >= 1, got {max_steps}")
        self.expert = expert
        self.path = Path(learner_path)
        self.share, self.max_steps = float(share), int(max_steps)
        self._rng = np.random.default_rng(derive(seed, "learner-lead"))
        self._learner = None
        self._stamp = None
        self._lead: dict[int, int] = {}  # env row -> steps the learner drives this episode
        self.in_keys, self.out_keys = list(expert.in_keys), [*expert.out_keys, keys.AFTER_LEARNER]
        self.led_steps = 0  # rows the learner drove (their transitions are not kept)

    def _refresh(self) -> None:
        from tamprl.training.checkpoints import DamagedCheckpoint, load_policy

        try:
            st = self.path.stat()
        except FileNotFoundError:
            return
        stamp = (st.st_mtime_ns, st.st_size)
        if stamp == self._stamp:
            return
        try:
            self._learner, _ = load_policy(self.path)
        except (DamagedCheckpoint, FileNotFoundError) as exc:  # mid-replacement: keep the last one
            print(f"learner lead: {exc}; keeping the previous learner", file=sys.stderr)
            return
        self._stamp = stamp

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        steps = tensordict.get("step_count").reshape(-1).cpu().numpy()
        starts = np.flatnonzero(steps == 0)
        if len(starts):
            self._refresh()
        for b in starts:
            lead = 0
            if self._learner is not None and self._rng.random() < self.share:
                lead = int(self._rng.integers(1, self.max_steps + 1))
            self._lead[int(b)] = lead
            self.expert.restart(int(b))
        led = np.array([steps[b] < self._lead.get(b, 0) for b in range(len(steps))])
        out = self.expert.act(tensordict, active=~led)
        after = torch.tensor([self._lead.get(b, 0) > 0 for b in range(len(steps))])
        out.set(keys.AFTER_LEARNER, after.reshape(out.batch_size))
        if led.any():
            shape = out.batch_size
            with torch.no_grad():
                learner = self._learner(out.select(*self._learner.in_keys, strict=False).clone())
            action = out.get(keys.ACTION).reshape(len(steps), -1).clone()
            mask = torch.from_numpy(led)
            action[mask] = learner.get(keys.ACTION).reshape(len(steps), -1)[mask].to(action.dtype)
            out.set(keys.ACTION, action.reshape(*shape, -1))
            self.led_steps += int(led.sum())
        return out
