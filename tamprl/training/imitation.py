"""The imitation trainer: the expert's supervision into π_hi and π_lo."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from tamprl.data import buffers as B
from tamprl.data.arrival import ArrivalHold
from tamprl.data.collection import SupervisionCollector
from tamprl.data.run_log import RunLog
from tamprl.data.sampling import StorageSampler
from tamprl.data import keys
from tamprl.eval_pool import EvalPool
from tamprl.evaluation import evaluate
from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
from tamprl.policies import HierarchicalPolicy
from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.policies.kinds import build_policy
from tamprl.recipes import Recipe
from tamprl.seeds import derive
from tamprl.tamp.handoff import LEARNER_FILE
from tamprl.training.checkpoints import BEFORE_POLISH, CHECKPOINT, atomic_save, read_checkpoint, save_policy
from tamprl.training.ema import WeightAverage
from tamprl.training.reporting import EVAL_ROW_KEYS, log_round, plot_history, round_line

ROUND_OWN = ("round", "wall_s")  # history-row keys a round's end sets itself
POLISH_CHUNK = 100  # gradient steps between learning-rate updates and clock checks


def polished(history: list[dict]) -> bool:
    """Whether a run's last history row is its polish (a resumed run does not polish twice)."""
    return bool(history) and "polish_steps" in history[-1]


def adam(params, lr: float, weight_decay: float) -> torch.optim.Adam:
    # fused: one kernel over all parameters instead of ~10 tensor ops per parameter;
    # on these small nets the optimizer step is 3x cheaper (0.3 vs 1.0 ms for π_lo).
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


class ImitationTrainer:
    """Imitation of the TAMP expert (paper 3.2, appendix B): each round a TorchRL
    ``Collector`` runs the expert and extends the task and motion buffers, then π_hi
    and π_lo train on them, then the policy is evaluated on held-out seeded problems.
    Buffers and checkpoints are written atomically after every round, so a killed run
    resumes where its last round ended. The node runtimes drive the same object
    (``fit``, ``end_round``) from their training node."""

    def __init__(self, recipe: Recipe, run_dir: str | Path, progress: bool = True, verbose: bool = True):
        self.recipe = recipe
        self.run_dir = Path(run_dir)
        self.progress = progress  # progress bars
        self.verbose = verbose  # one summary line per round
        small_net_cpu_mode()
        torch.manual_seed(recipe.seed)
        self.domain = recipe.make_domain()
        self.policy = build_policy(recipe, self.domain)
        if isinstance(self.policy, HierarchicalPolicy):
            self.task_loss = TaskImitationLoss(self.policy.task_policy)
            recompute = self.policy.attention if self.domain.policy_inputs().recompute_attention else None
            self.motion_loss = MotionImitationLoss(self.policy.motion_policy, attention=recompute)
            t = recipe.train
            self.task_opt = adam(self.policy.task_policy.parameters(), t.task_lr, t.task_l2)
            self.motion_opt = adam(self.policy.motion_policy.parameters(), t.motion_lr, t.motion_l2)
        else:
            self.task_loss = None
            self.motion_opt = adam(self.policy.parameters(), recipe.train.motion_lr, recipe.train.motion_l2)
        d = recipe.train.ema_decay
        self.ema = WeightAverage(self.policy, d) if d > 0 else None
        cap = recipe.buffers.capacity
        self.buffers = {name: B.make_buffer(cap, recipe.train.batch_size) for name in B.BUFFER_NAMES}
        self.task_keys, self.motion_keys = B.dataset_keys(self.domain.observation_keys)
        self.round = 0
        self.elapsed = 0.0  # wall-clock seconds over all sessions of this run
        self.history: list[dict] = []
        self.episodes_collected = 0
        self._episodes_at_round = 0  # episodes_collected when the last round ended
        self._samplers: dict = {}  # (buffer, keys) -> StorageSampler
        self.runtime_state: dict = {}  # what a runtime keeps in the checkpoint (the Ray one: the last row batch)
        self._collector: SupervisionCollector | None = None
        self._eval_pool: EvalPool | None = None  # eval.workers > 1: started at the first round's end
        self.run_log = RunLog(self.run_dir)  # events for tamprl export-mcap
        self._maybe_resume()

    @property
    def task_buffer(self):
        """D_task from the base problem distribution (and its replans)."""
        return self.buffers["task"]

    @property
    def motion_buffer(self):
        return self.buffers["motion"]

    @property
    def eval_policy(self):
        """The policy that is evaluated and shipped: the weight average when there is one."""
        return self.ema.module if self.ema is not None else self.policy

    # -- state on disk --
    def _maybe_resume(self) -> None:
        state = read_checkpoint(self.recipe, self.run_dir)
        if state is None:
            return
        self.policy.load_state_dict(state.get("train_policy", state["policy"]))
        if self.ema is not None and "ema" in state:
            self.ema.load_state_dict(state["ema"])
        self.motion_opt.load_state_dict(state["motion_opt"])
        if self.task_loss is not None:
            self.task_opt.load_state_dict(state["task_opt"])
        self.round, self.elapsed, self.history = state["round"], state["elapsed"], state["history"]
        self.episodes_collected = self._episodes_at_round = state.get("episodes_collected", 0)
        self.runtime_state = state.get("runtime_state", {})
        cap, bs = self.recipe.buffers.capacity, self.recipe.train.batch_size
        for name in B.BUFFER_NAMES:
            path = self.run_dir / "buffers" / name
            if B.saved(path):  # a buffer is saved once it has rows
                self.buffers[name] = B.load_buffer(path, cap, bs)

    def save(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        for name, buf in self.buffers.items():
            if len(buf):  # TorchRL cannot save a storage that never saw a row
                B.save_buffer(buf, self.run_dir / "buffers" / name, vocabulary=list(self.domain.vocabulary.schemas))
        state = {
            "recipe": self.recipe.to_dict(),
            "policy": self.eval_policy.state_dict(),  # what load_policy / tamprl eval use
            "train_policy": self.policy.state_dict(),  # the iterate training resumes from
            "motion_opt": self.motion_opt.state_dict(),
            "round": self.round,
            "elapsed": self.elapsed,
            "history": self.history,
            "episodes_collected": self.episodes_collected,
            "runtime_state": self.runtime_state,
            "domain": self.recipe.domain_name,
        }
        if self.task_loss is not None:
            state["task_opt"] = self.task_opt.state_dict()
        if self.ema is not None:
            state["ema"] = self.ema.state_dict()
        atomic_save(state, self.run_dir / CHECKPOINT)

    # -- the three phases of a round --
    def collect(self) -> dict:
        r = self.recipe
        learner = self.run_dir / LEARNER_FILE
        if self._learner_lead is not None and self.round + 1 < r.collect.policy_lead_from and learner.exists():
            learner.unlink()  # a resumed run's learner from before: not yet
        if self._collector is None:
            # seeded by the round it starts at, so a resumed run does not replay the same problems
            self._collector = SupervisionCollector(
                r.domain_name, r.domain, derive(r.seed, "collect", self.round), workers=r.collect.workers,
                action_noise=r.collect.action_noise, pixels=r.env.pixels, pixel_size=r.env.pixel_size,
                run_dir=self.run_dir, learner_lead=self._learner_lead, noise_steps=r.collect.action_noise_steps,
                noise_schemas=tuple(r.collect.action_noise_schemas),
                hold=ArrivalHold.for_domain(self.domain, r.collect.arrival_rows),
            )
        stats = self._collector.collect(r.collect.episodes_per_round, self.task_buffer, self.motion_buffer,
                                        desc=f"round {self.round + 1}: expert episodes", progress=self.progress,
                                        explore_buffers=(self.buffers["explore_task"], self.buffers["explore_motion"]))
        self.episodes_collected += stats.episodes
        return stats.to_dict()

    @property
    def _learner_lead(self) -> tuple[float, int] | None:
        c = self.recipe.collect
        return (c.policy_lead, c.policy_lead_steps) if c.policy_lead > 0 else None

    def fit(self, steps: int, train_task: bool = True, bar: bool = True) -> dict:
        """``steps`` gradient steps; ``train_task=False`` leaves π_hi as it is (only π_lo
        learns: tools/fit_motion_offline.py); ``bar=False``: no progress bar of its own
        (a caller that fits in chunks draws one)."""
        self.policy.train()
        losses = {"loss_task": [], "loss_motion": [], "accuracy_task": []}
        for _ in tqdm(range(steps), desc=f"round {self.round + 1}: training", leave=False,
                      disable=not (self.progress and bar)):
            if self.task_loss is not None:
                if train_task:
                    out = self.task_loss(self._task_batch())
                    self.task_opt.zero_grad()
                    out["loss_task"].backward()
                    self.task_opt.step()
                    losses["loss_task"].append(float(out["loss_task"].detach()))
                    losses["accuracy_task"].append(float(out["accuracy_task"].detach()))
                out = self.motion_loss(self._motion_batch())
                loss = out["loss_motion"]
            else:
                batch = self.motion_buffer.sample()
                expert = batch[keys.ACTION].clone()
                loss = ((self.policy(batch)[keys.ACTION] - expert) ** 2).mean()
            self.motion_opt.zero_grad()
            loss.backward()
            self.motion_opt.step()
            if self.ema is not None:
                self.ema.update()
            losses["loss_motion"].append(float(loss.detach()))
        self.policy.eval()
        return {k: float(np.mean(v)) for k, v in losses.items() if v}

    @property
    def has_a_batch(self) -> bool:
        """Whether both base buffers hold a batch: before that neither the training
        node nor the polish trains."""
        need = self.recipe.train.batch_size
        return len(self.motion_buffer) >= need and len(self.task_buffer) >= need

    @property
    def polished(self) -> bool:
        return polished(self.history)

    def save_eval_policy(self, out: str | Path) -> Path:
        """The evaluated policy as a shipped-policy file (what ``tamprl eval`` reads)."""
        return save_policy({"recipe": self.recipe.to_dict(), "policy": self.eval_policy.state_dict(),
                            "domain": self.recipe.domain_name}, out)

    def polish(self, stats: dict, elapsed: float, logger=None) -> dict:
        """``train.polish_min`` of :meth:`fit_decaying`, then a last round's end
        (evaluation, checkpoint). ``elapsed``: run seconds when it starts. The policy as
        it was before is kept as ``policy-before-polish.pt``, to compare."""
        r = self.recipe.train
        self.save_eval_policy(self.run_dir / BEFORE_POLISH)
        t0 = time.perf_counter()
        if not self.has_a_batch:  # a run whose collecting rounds delivered under one batch
            have = min(len(self.motion_buffer), len(self.task_buffer))
            print(f"polish skipped: the buffers hold {have} transitions, fewer than one batch "
                  f"(train.batch_size {r.batch_size}); lengthen the collecting rounds", file=sys.stderr)
            steps, losses = 0, {}
        else:
            steps, losses = self.fit_decaying(r.polish_lr_end, seconds=60.0 * r.polish_min)
        spent = time.perf_counter() - t0
        row = {**stats, **losses, "polish_steps": steps, "polish_s": round(spent, 1)}
        if "train_steps" in stats:  # the node runtimes count gradient steps; the polish adds its own
            row["train_steps"] = stats["train_steps"] + steps
        return self.end_round(row, logger=logger, elapsed=elapsed + spent, validate=True)

    def fit_decaying(self, lr_end: float, seconds: float | None = None, steps: int | None = None) -> tuple[int, dict]:
        """Train for ``seconds`` (or ``steps``) with the learning rates decaying linearly
        from the recipe's to ``lr_end`` of them over that span; they are the recipe's
        again after (a resumed run trains on at its rates). (steps taken, last losses)."""
        if (seconds is None) == (steps is None):
            raise ValueError(f"fit_decaying takes seconds or steps, got seconds={seconds}, steps={steps}")
        r = self.recipe.train
        opts = [(opt, r.task_lr) for opt in [self.task_opt] if self.task_loss is not None] + [(self.motion_opt, r.motion_lr)]

        def set_rates(scale: float) -> None:
            for opt, lr in opts:
                for group in opt.param_groups:
                    group["lr"] = lr * scale

        total = seconds if seconds is not None else float(steps)
        t0, done, losses = time.perf_counter(), 0, {}

        def progress() -> float:
            return time.perf_counter() - t0 if seconds is not None else float(done)

        with tqdm(total=round(total), desc="polishing", unit="s" if seconds is not None else "step",
                  disable=not self.progress) as bar:
            while (spent := progress()) < total:
                set_rates(1.0 + (lr_end - 1.0) * spent / total)
                n = POLISH_CHUNK if seconds is not None else min(POLISH_CHUNK, steps - done)
                losses = self.fit(n, bar=False)
                done += n
                bar.update(round(progress()) - bar.n)
        set_rates(1.0)
        return done, losses

    def _mixed(self, parts: list[tuple[str, float]], keys_: tuple[str, ...]):
        """One batch drawn from several buffers by their shares (``train.mix``); shares
        of empty buffers go to the rest. A single source is sampled as is."""
        live = [(n, w) for n, w in parts if w > 0 and len(self.buffers[n])]
        if not live:
            raise RuntimeError(f"no data to train on: the buffers {', '.join(n for n, _ in parts)} are empty")
        bs = self.recipe.train.batch_size
        total = sum(w for _, w in live)
        counts = [int(round(bs * w / total)) for _, w in live]
        counts[0] += bs - sum(counts)
        tds = []
        for (name, _), k in zip(live, counts):
            if k > 0:
                td = self._sampler(name, keys_).sample(k)
                if "negative" not in td.keys():
                    td.set("negative", torch.zeros(k, dtype=torch.bool))
                tds.append(td)
        return tds[0] if len(tds) == 1 else torch.cat(tds)

    def _sampler(self, name: str, keys_: tuple) -> StorageSampler:
        key = (name, keys_)
        if key not in self._samplers:
            self._samplers[key] = StorageSampler(self.buffers[name], (*keys_, "negative", *B.OPTIONAL_KEYS))
        return self._samplers[key]

    def _task_batch(self):
        m = self.recipe.train.mix
        return self._mixed([("task", m[0]), ("explore_task", m[1]), ("neg", m[2])], self.task_keys)

    def _motion_batch(self):
        m = self.recipe.train.mix
        return self._mixed([("motion", m[0]), ("explore_motion", m[1])], self.motion_keys)

    def run(self, logger=None) -> list[dict]:
        start = time.perf_counter() - self.elapsed
        try:
            self._rounds(start, logger)
        finally:
            self.close()
        return self.history

    def _rounds(self, start: float, logger) -> None:
        r = self.recipe
        while self.round < r.train.rounds and (time.perf_counter() - start) / 60.0 < r.train.collect_min:
            stats = self.collect()
            stats.update(self.fit(r.train.steps_per_round))
            self.end_round(stats, start, logger)
        if r.train.polish_min > 0 and not self.polished:
            last = self.history[-1] if self.history else {}
            self.polish({k: v for k, v in last.items() if k not in ROUND_OWN}, time.perf_counter() - start, logger)

    def end_round(self, stats: dict, start: float | None = None, logger=None, elapsed: float | None = None,
                  validate: bool = False) -> dict:
        """Evaluate, log, checkpoint and plot: the end of a round in every runtime.
        ``elapsed`` (run seconds so far) replaces ``start`` where the clock is another
        process's (the Ray training actor). Validation runs at rounds 1, 1 + k, ... of
        ``eval.every``, at the last and where ``validate`` (the polish's end) says."""
        r = self.recipe
        last = next((h for h in reversed(self.history) if "success_rate" in h), None)
        if validate or last is None or self.round % r.eval.every == 0 or self.round + 1 >= r.train.rounds:
            if r.eval.workers > 1 and self._eval_pool is None:
                self._eval_pool = EvalPool(r.eval.workers)
            ev = evaluate(self.eval_policy, self.domain, r.eval.episodes, r.eval.seed, run_log=self.run_log,
                          weights_version=self.round + 1, pool=self._eval_pool, recipe=r)
            figures = {**ev.as_row(), "eval_round": self.round + 1}
        else:  # between validations: the last figures, marked as such
            figures = {k: v for k, v in last.items() if k in EVAL_ROW_KEYS or k.endswith("_rate")}
        self.round += 1
        self.elapsed = elapsed if elapsed is not None else time.perf_counter() - start
        # plans delivered this round: 0 flags a round that taught nothing (see round_line)
        fresh = self.episodes_collected - self._episodes_at_round
        self._episodes_at_round = self.episodes_collected
        row = {"round": self.round, "wall_s": round(self.elapsed, 1), **stats, "refined_plans_round": fresh,
               **figures, **{f"{name}_buffer": len(buf) for name, buf in self.buffers.items()}}
        self.history.append(row)
        log_round(row, self.run_log, logger)
        if self.verbose:
            tqdm.write(round_line(row, r, self.episodes_collected))
        self.save()
        if self._learner_lead is not None and self.round + 1 >= r.collect.policy_lead_from:
            self.save_eval_policy(self.run_dir / LEARNER_FILE)  # the collectors' learners start the next round's episodes
        self.plot()
        return row

    def close(self) -> None:
        """Stops the collector's and the evaluation's worker processes."""
        if self._eval_pool is not None:
            self._eval_pool.close()
            self._eval_pool = None
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = None

    def plot(self) -> None:
        plot_history(self.history, self.recipe, self.run_dir)

    @property
    def supervision_rows(self) -> int:
        """Rows the run's datasets hold: 0 means it learned from nothing."""
        return sum(len(self.buffers[n]) for n in ("task", "motion", "explore_task", "explore_motion"))
