"""Imitation of TAMP without feedback (paper 3.2, appendix B), the TorchRL way.

Each round: a TorchRL ``Collector`` runs the expert (the TAMP solver as a policy) in the
env and extends the task and motion buffers; then π_hi and π_lo train on them; then the
policy is evaluated on held-out seeded problems. Buffers and checkpoints are written
atomically after every round, so a killed run resumes where its last round ended.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.optim.swa_utils import AveragedModel
from tqdm import tqdm

from tamprl.data import buffers as B
from tamprl.data.collection import SupervisionCollector
from tamprl.data.run_log import RunLog
from tamprl.data.sampling import StorageSampler
from tamprl.data import keys
from tamprl.domains.pickplace2d import features
from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.env import PickPlace2DEnv, goal_dim, obs_dim
from tamprl.domains.pickplace2d.failures import EpisodeTrace
from tamprl.objectives import MotionImitationLoss, TaskImitationLoss
from tamprl.policies import FlatPolicy, HierarchicalPolicy, MotionPolicy, TaskPolicy
from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.policies.motion_policy import AttentionModule
from tamprl.recipes import PolicyConfig, Recipe

CHECKPOINT = "checkpoint.pt"
BEFORE_POLISH = "policy-before-polish.pt"  # the shipped policy as it was before train.polish_min
ROUND_OWN = ("round", "wall_s")  # history-row keys a round's end sets itself
POLISH_CHUNK = 100  # gradient steps between learning-rate updates and clock checks
# Mixed batches (train.mix) draw a share from each buffer; TorchRL warns at every sample
# whose size differs from the buffer's default.
warnings.filterwarnings("ignore", message="Got conflicting batch_sizes")


def build_policy(recipe: Recipe):
    """The recipe's policy: HierarchicalPolicy (π_lo ∘ π_hi) or FlatPolicy."""
    n = recipe.objects
    if recipe.policy.kind == "gaussian":
        from tamprl.policies.gaussian import gaussian_actor

        return gaussian_actor(obs_dim(n) + geo.LIDAR_BEAMS + goal_dim(n), 4, tuple(recipe.policy.motion_hidden))
    sc = features.input_scales(n) if recipe.policy.input_scale == "per-entry" else None
    if recipe.policy.kind == "flat":
        return FlatPolicy(obs_dim(n), geo.LIDAR_BEAMS, goal_dim(n), 4, tuple(recipe.policy.task_hidden),
                          input_scales=sc and [sc["observation"], sc["lidar"], sc["goal"]])
    task = TaskPolicy(
        obs_dim(n), goal_dim(n), len(features.SCHEMA_NAMES), (n, geo.N_TARGETS), features.SLOT_USED,
        tuple(recipe.policy.task_hidden),
        goal_features=(extra := features.TaskFeatures(n, recipe.policy.held_proximity, recipe.policy.goal_proximity,
                                                      relative=recipe.policy.task_inputs == "relative")),
        goal_features_dim=extra.dim,
        input_scales=(features.relative_task_scales(n, sc is not None) if extra.relative
                      else sc and [sc["observation"], sc["goal"]]),
        logit_prior=(lambda o, g: features.target_prior(o, g, n)) if recipe.policy.target_prior else None,
        slot_rule=(lambda o, g, t, p: features.held_target_rule(o, g, t, p, n)) if recipe.policy.target_prior else None,
    )
    k = recipe.policy.obstacles
    attention = AttentionModule(lambda o, t, p, g: features.attention(o, t, p, n, g, obstacles=k))
    motion = MotionPolicy(
        obs_dim(n), geo.LIDAR_BEAMS, features.attention_dim(k), 4, len(features.SCHEMA_NAMES),
        tuple(recipe.policy.motion_hidden), input_scales=sc and [sc["observation"], sc["lidar"]],
        observation_entries=features.RELATIVE_ENTRIES if recipe.policy.motion_inputs == "relative" else None,
    )
    return HierarchicalPolicy(task, attention, motion)


def _ema_with_warmup(decay: float):
    """EMA whose decay ramps up as min(decay, (1 + n) / (10 + n)) over the first updates
    (as TensorFlow's ExponentialMovingAverage with num_updates): with a fixed 0.999 a
    short run would still carry half its random initialization after 700 steps."""

    @torch.no_grad()
    def update(averaged: list, current: list, n) -> None:
        n = float(n)
        d = min(decay, (1.0 + n) / (10.0 + n))
        torch._foreach_lerp_(averaged, current, 1.0 - d)  # one fused update for all tensors

    return update


def _atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


@dataclass
class EvalResult:
    success_rate: float
    distance_reduced: float  # percent reduction of summed object-target distance
    mean_length: float  # over successful episodes
    episodes: int

    def to_dict(self) -> dict:
        return {
            "success_rate": self.success_rate,
            "distance_reduced": self.distance_reduced,
            "mean_length": self.mean_length,
            "episodes": self.episodes,
        }

    def as_row(self) -> dict:
        """The fields of a training round's history row (``episodes`` named apart)."""
        return {("eval_episodes" if k == "episodes" else k): v for k, v in self.to_dict().items()}


def log_round(row: dict, run_log=None, logger=None) -> None:
    """A round's numeric figures to the run event log and a TorchRL logger: every
    trainer and runtime ends a round through here."""
    numbers = {k: v for k, v in row.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    if run_log is not None:
        run_log.log_metrics(row["round"], numbers)
    if logger is not None:
        for k, v in numbers.items():
            if k != "round":
                logger.log_scalar(k, v, step=row["round"])


def round_line(row: dict, recipe, episodes: int) -> str:
    """The console line of a round; ``episodes``: expert episodes (refined plans) so far."""
    which = (f"polish ({row['polish_steps']} steps)" if "polish_steps" in row
             else f"round {row['round']}/{recipe.train.rounds}")
    return (f"{which}  {row['wall_s'] / 60:.1f} min  "
            f"episodes {episodes}  buffer {row.get('motion_buffer', 0)}  "
            f"task loss {row.get('loss_task', float('nan')):.3f}  motion loss {row.get('loss_motion', float('nan')):.4f}  "
            f"eval success {row['success_rate']:.0%}")


@torch.no_grad()
def evaluate(policy, n_objects: int, episodes: int, seed: int, progress: bool = False, pixels: bool = False,
             pixel_size: int = 80, run_log=None, log_rollouts: int = 3, weights_version: int = 0,
             goal_sizes=(), targets: str = "row", on_failure=None, numpy: bool = True) -> EvalResult:
    """Roll the learned policy out on problems seeded seed, seed+1, ...: no planner.
    The first ``log_rollouts`` episodes go to ``run_log`` (robot path, outcome).
    ``goal_sizes``: goals that name only some objects; ``targets``: the target layout
    (see ``sample_problem``: the generalization tests). ``on_failure(trace, problem)``
    sees each failed episode's ``failures.EpisodeTrace`` (failure analysis,
    ``tools/failures_2d.py``), None for a policy without abstract actions (flat,
    PPO). ``numpy``: a hierarchical policy runs as a NumPy snapshot
    (``policy_numpy``: one state a step, faster); false: through its torch modules."""
    if numpy and isinstance(policy, HierarchicalPolicy):
        from tamprl.domains.pickplace2d.policy_numpy import NumpyHierarchicalPolicy

        policy = NumpyHierarchicalPolicy(policy, n_objects)
    # Without pixels the NumPy policy steps the env by env.advance: the same episode
    # without TensorDicts (and, for a failure analysis, the same trace).
    light = numpy and hasattr(policy, "act") and not pixels
    env = PickPlace2DEnv(n_objects, seed=seed, pixels=pixels, pixel_size=pixel_size, goal_sizes=goal_sizes,
                         targets=targets)
    succ, reduced, lengths = 0, [], []
    for i in tqdm(range(episodes), desc="eval", leave=False, disable=not progress):
        td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([seed + i])))
        d0 = env.initial_distance()
        if light:
            ok, xy, trace = _advance_episode(env, policy, td, trace=on_failure is not None)
            steps = len(xy)
        else:
            roll = env.rollout(env.max_steps, policy, tensordict=td, auto_reset=False, break_when_any_done=True)
            ok, steps = bool(roll["next", keys.SUCCESS].any()), roll.shape[0]
            xy = roll["next", keys.OBSERVATION][:, :2].numpy()
            # flat and PPO policies choose no abstract action: nothing to trace
            traced = on_failure is not None and not ok and keys.TASK in roll.keys()
            trace = EpisodeTrace.from_rollout(roll) if traced else None
        succ += ok
        if not ok and on_failure is not None:
            on_failure(trace, env.problem)
        reduced.append(100.0 * (d0 - env._goal_distance()) / max(d0, 1e-9))
        if ok:
            lengths.append(steps)
        if run_log is not None and i < log_rollouts:
            run_log.log_rollout("evaluator", seed + i, ok, steps, xy, weights_version)
    return EvalResult(succ / episodes, float(np.mean(reduced)), float(np.mean(lengths)) if lengths else float("nan"), episodes)


def _advance_episode(env: PickPlace2DEnv, policy, td, trace: bool = False
                     ) -> tuple[bool, np.ndarray, EpisodeTrace | None]:
    """One episode of a NumPy policy (``act``) from the reset ``td``, stepped by
    ``env.advance``: success, the robot's x, y after each step (``env.rollout``'s
    ``("next", observation)[:, :2]``) and, with ``trace``, what ``env.rollout`` would
    have recorded for a failure analysis."""
    obs, lidar, goal = (td[k].numpy() for k in (keys.OBSERVATION, keys.LIDAR, keys.GOAL))
    seen, tasks, params, ok = [obs], [], [], False
    for _ in range(env.max_steps):
        action, task, param, _ = policy.act(obs, lidar, goal)
        obs, lidar, ok, done = env.advance(action)
        seen.append(obs)
        tasks.append(task)
        params.append(param)
        if done:
            break
    xy = np.array([o[:2] for o in seen[1:]], dtype=np.float32).reshape(-1, 2)
    if not trace:
        return ok, xy, None
    return ok, xy, EpisodeTrace(np.asarray(tasks, dtype=np.int64),
                                np.asarray(params, dtype=np.int64).reshape(len(tasks), -1), np.stack(seen))


def polished(history: list[dict]) -> bool:
    """Whether a run's last history row is its polish (a resumed run does not polish twice)."""
    return bool(history) and "polish_steps" in history[-1]


def _with_legacy_defaults(recipe: dict) -> dict:
    """A checkpoint's recipe, with the settings it was trained under where it predates
    them (policy.input_scale came later; before it, every input was scaled alike)."""
    policy = {"input_scale": "uniform", **recipe.get("policy", {})}
    return {**recipe, "policy": policy}


def read_checkpoint(recipe: Recipe, run_dir: str | Path) -> dict | None:
    """The run's checkpoint (None for a fresh run), checked against the recipe."""
    ck = Path(run_dir) / CHECKPOINT
    if not ck.exists():
        return None
    state = torch.load(ck, weights_only=False)
    if state.get("recipe", {}).get("objects") != recipe.objects:
        raise ValueError(f"{ck}: checkpoint is for {state['recipe']['objects']} objects, recipe says {recipe.objects}")
    saved_policy = _with_legacy_defaults(state.get("recipe", {}))["policy"]
    defaults = PolicyConfig()
    # the keys that change what the weights mean
    for key in ("input_scale", "motion_inputs", "task_inputs", "target_prior", "held_proximity", "goal_proximity"):
        saved, now = saved_policy.get(key, getattr(defaults, key)), getattr(recipe.policy, key)
        if saved != now:
            raise ValueError(f"{ck}: the policy was trained with policy.{key} {saved!r}, the recipe says "
                             f"{now!r}; resume with policy.{key}={saved}")
    return state


def adam(params, lr: float, weight_decay: float) -> torch.optim.Adam:
    # fused: one kernel over all parameters instead of ~10 tensor ops per parameter;
    # on these small nets the optimizer step is 3x cheaper (0.3 vs 1.0 ms for π_lo).
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


class Trainer:
    def __init__(self, recipe: Recipe, run_dir: str | Path, progress: bool = True, verbose: bool = True):
        self.recipe = recipe
        self.run_dir = Path(run_dir)
        self.progress = progress  # progress bars
        self.verbose = verbose  # one summary line per round
        small_net_cpu_mode()
        torch.manual_seed(recipe.seed)
        self.policy = build_policy(recipe)
        if isinstance(self.policy, HierarchicalPolicy):
            self.task_loss = TaskImitationLoss(self.policy.task_policy)
            # The buffers hold the expert's attention, without obstacle slots: with them,
            # the loss recomputes it from the rows.
            recompute = self.policy.attention if recipe.policy.obstacles else None
            self.motion_loss = MotionImitationLoss(self.policy.motion_policy, attention=recompute)
            t = recipe.train
            self.task_opt = adam(self.policy.task_policy.parameters(), t.task_lr, t.task_l2)
            self.motion_opt = adam(self.policy.motion_policy.parameters(), t.motion_lr, t.motion_l2)
        else:
            self.task_loss = None
            self.motion_opt = adam(self.policy.parameters(), recipe.train.motion_lr, recipe.train.motion_l2)
        d = recipe.train.ema_decay
        self.ema = AveragedModel(self.policy, multi_avg_fn=_ema_with_warmup(d)) if d > 0 else None
        cap = recipe.buffers.capacity
        self.buffers = {name: B.make_buffer(cap, recipe.train.batch_size) for name in B.BUFFER_NAMES}
        self.round = 0
        self.elapsed = 0.0  # wall-clock seconds over all sessions of this run
        self.history: list[dict] = []
        self.episodes_collected = 0
        self._samplers: dict = {}  # (buffer, keys) -> StorageSampler
        self._ema_tensors = None  # see _update_ema
        self.runtime_state: dict = {}  # what a runtime keeps in the checkpoint (the Ray one: the last row batch)
        self._collector: SupervisionCollector | None = None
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
        self.episodes_collected = state.get("episodes_collected", 0)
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
                B.save_buffer(buf, self.run_dir / "buffers" / name)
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
            "domain": self.recipe.domain,
        }
        if self.task_loss is not None:
            state["task_opt"] = self.task_opt.state_dict()
        if self.ema is not None:
            state["ema"] = self.ema.state_dict()
        _atomic_torch_save(state, self.run_dir / CHECKPOINT)

    # -- the three phases of a round --
    def collect(self) -> dict:
        r = self.recipe
        if self._collector is None:
            # seeded by the round it starts at, so a resumed run does not replay the same problems
            self._collector = SupervisionCollector(
                r.domain, r.objects, r.seed * 100_003 + self.round, workers=r.collect.workers,
                action_noise=r.collect.action_noise, pixels=r.env.pixels, pixel_size=r.env.pixel_size,
                run_dir=self.run_dir, goal_sizes=r.env.goal_sizes, targets=r.env.targets,
                domain_options=r.domain_options(),
            )
        stats = self._collector.collect(r.collect.episodes_per_round, self.task_buffer, self.motion_buffer,
                                        desc=f"round {self.round + 1}: expert episodes", progress=self.progress)
        self.episodes_collected += stats.episodes
        return stats.to_dict()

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
                    losses["accuracy_task"].append(float(out["accuracy_task"]))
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
                self._update_ema()
            losses["loss_motion"].append(float(loss))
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
                            "domain": self.recipe.domain}, out)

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
        return self.end_round(row, logger=logger, elapsed=elapsed + spent)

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

    @torch.no_grad()
    def _update_ema(self) -> None:
        """``AveragedModel.update_parameters`` with the tensor lists built once: its
        per-step walk over modules, parameters and buffers took 2.4 ms of a 5-object
        step (cProfile of ``fit``) for one fused lerp. Same arithmetic: a copy at the
        first update, then ``_ema_with_warmup``'s decay on n_averaged; buffers copied."""
        if self._ema_tensors is None:
            self._ema_tensors = ([p.detach() for p in self.ema.module.parameters()],
                                 [p.detach() for p in self.policy.parameters()],
                                 list(self.ema.module.buffers()), list(self.policy.buffers()))
        averaged, current, avg_buffers, buffers = self._ema_tensors
        n = int(self.ema.n_averaged)
        if n == 0:
            torch._foreach_copy_(averaged, current)
        else:
            d = min(self.recipe.train.ema_decay, (1.0 + n) / (10.0 + n))
            torch._foreach_lerp_(averaged, current, 1.0 - d)
        if buffers:
            torch._foreach_copy_(avg_buffers, buffers)
        self.ema.n_averaged += 1

    def _task_batch(self):
        m = self.recipe.train.mix
        return self._mixed([("task", m[0]), ("explore_task", m[1]), ("neg", m[2])], B.TASK_KEYS)

    def _motion_batch(self):
        m = self.recipe.train.mix
        return self._mixed([("motion", m[0]), ("explore_motion", m[1])], B.MOTION_KEYS)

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

    def end_round(self, stats: dict, start: float | None = None, logger=None, elapsed: float | None = None) -> dict:
        """Evaluate, log, checkpoint and plot: the end of a round in every runtime.
        ``elapsed`` (run seconds so far) replaces ``start`` where the clock is another
        process's (the Ray training actor)."""
        r = self.recipe
        ev = evaluate(self.eval_policy, r.objects, r.eval.episodes, r.eval.seed, run_log=self.run_log,
                      weights_version=self.round + 1, goal_sizes=r.eval.goal_sizes or r.env.goal_sizes,
                      targets=r.env.targets)
        self.round += 1
        self.elapsed = elapsed if elapsed is not None else time.perf_counter() - start
        row = {"round": self.round, "wall_s": round(self.elapsed, 1), **stats, **ev.as_row(),
               **{f"{name}_buffer": len(buf) for name, buf in self.buffers.items()}}
        self.history.append(row)
        log_round(row, self.run_log, logger)
        if self.verbose:
            tqdm.write(round_line(row, r, self.episodes_collected))
        self.save()
        self.plot()
        return row

    def close(self) -> None:
        """Stops the collector's worker processes."""
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = None

    def plot(self) -> None:
        plot_history(self.history, self.recipe, self.run_dir)


def plot_history(history: list[dict], recipe: Recipe, run_dir: Path) -> None:
    """``success_vs_time.png`` and ``history.json`` in the run directory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    t = [h["wall_s"] / 60 for h in history]
    s = [100 * h["success_rate"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, s, "o-")
    ax.set_xlabel("wall-clock minutes")
    ax.set_ylabel(f"held-out success % ({recipe.eval.episodes} episodes)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.set_title(f"{recipe.domain}, {recipe.objects} object(s), {recipe.policy.kind}", fontsize=9)
    fig.tight_layout()
    fig.savefig(Path(run_dir) / "success_vs_time.png", dpi=110)
    plt.close(fig)
    (Path(run_dir) / "history.json").write_text(json.dumps(history, indent=1))


SHIPPED_KEYS = ("recipe", "policy", "round", "elapsed", "history", "episodes_collected", "domain")


def export_policy(checkpoint: str | Path, out: str | Path) -> Path:
    """A small copy of a training checkpoint for shipping: recipe, policy weights and
    history, no optimizer state (it evaluates; it does not resume training)."""
    state = torch.load(Path(checkpoint), weights_only=False)
    return save_policy({k: state[k] for k in SHIPPED_KEYS if k in state}, out)


def save_policy(state: dict, out: str | Path) -> Path:
    """Writes a shipped-policy file (at least ``recipe`` and ``policy``, see
    :data:`SHIPPED_KEYS`) atomically; :func:`load_policy` reads it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _atomic_torch_save(state, out)
    return out


def load_policy(checkpoint: str | Path):
    """(policy, recipe) from a checkpoint written by :class:`Trainer`."""
    from tamprl.recipes import _build

    path = Path(checkpoint)
    if not path.exists():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, weights_only=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file gets the same clear message
        raise ValueError(f"{path}: not a tamprl checkpoint ({exc.__class__.__name__})") from None
    if not isinstance(state, dict) or "recipe" not in state or "policy" not in state:
        raise ValueError(f"{path}: not a tamprl checkpoint (no recipe/policy)")
    recipe = _build(Recipe, _with_legacy_defaults(state["recipe"]), "", str(path))
    policy = build_policy(recipe)
    policy.load_state_dict(state["policy"])
    policy.eval()
    return policy, recipe
