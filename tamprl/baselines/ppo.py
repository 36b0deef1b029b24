"""PPO on the same env with the dense reward (paper 4.1's RL baseline), with TorchRL's
ClipPPOLoss, GAE and collectors. Rounds mirror the imitation trainer's: collect
``ppo.frames_per_round`` steps, update ``ppo.epochs`` times, evaluate the mean action on
the held-out problems, checkpoint (atomically; a killed run resumes)."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from tqdm import tqdm

from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.recipes import Recipe
from tamprl.seeds import derive


class PPOTrainer:
    def __init__(self, recipe: Recipe, run_dir: str | Path, progress: bool = True, verbose: bool = True):
        from torchrl.data import LazyTensorStorage, ReplayBuffer
        from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        from tamprl.data.run_log import RunLog
        from tamprl.policies.gaussian import value_net
        from tamprl.policies.kinds import build_policy
        from tamprl.training.checkpoints import read_checkpoint

        self.recipe, self.run_dir = recipe, Path(run_dir)
        self.progress, self.verbose = progress, verbose
        small_net_cpu_mode()
        torch.manual_seed(recipe.seed)
        p = recipe.ppo
        self.domain = recipe.make_domain()
        self.policy = build_policy(recipe, self.domain)
        inputs = self.domain.policy_inputs().flat_keys
        self.critic = value_net(inputs, sum(self.domain.key_dim(k) for k in inputs), tuple(recipe.policy.motion_hidden))
        with torch.no_grad():  # materialize the lazy pieces with one forward
            td = self.domain.make_env().reset()
            self.policy(td)
            self.critic(td)
        self.advantage = GAE(gamma=p.gamma, lmbda=p.lmbda, value_network=self.critic, average_gae=True)
        self.loss = ClipPPOLoss(self.policy, self.critic, clip_epsilon=p.clip_epsilon, entropy_coeff=p.entropy_coeff,
                                critic_coeff=1.0, loss_critic_type="smooth_l1", normalize_advantage=True)
        self.opt = torch.optim.Adam(self.loss.parameters(), lr=p.lr)
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(p.frames_per_round), sampler=SamplerWithoutReplacement(),
                                   batch_size=p.minibatch)
        self.round, self.elapsed, self.history, self.frames = 0, 0.0, [], 0
        self.run_log = RunLog(self.run_dir)
        self._collector = None
        state = read_checkpoint(recipe, self.run_dir)
        if state is not None:
            self.policy.load_state_dict(state["policy"])
            self.critic.load_state_dict(state["critic"])
            self.opt.load_state_dict(state["opt"])
            self.round, self.elapsed, self.history = state["round"], state["elapsed"], state["history"]
            self.frames = state.get("frames", 0)

    @property
    def eval_policy(self):
        return self.policy

    @property
    def supervision_rows(self) -> int:
        """Env frames learned from so far (0: the run learned nothing)."""
        return self.frames

    def _make_collector(self):
        from torchrl.collectors import Collector, MultiSyncCollector

        from tamprl.data.collection import env_factory

        r = self.recipe
        workers = r.collect.workers
        make = [env_factory(r.domain_name, r.domain, derive(r.seed, "ppo-env", self.round, i)) for i in range(workers)]
        frames = r.ppo.frames_per_round
        # The actor is feed-forward: it needs no InitTracker (TorchRL 0.14 warns otherwise).
        opts = dict(frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
        if workers == 1:
            return Collector(make[0](), self.policy, **opts)
        return MultiSyncCollector(make, self.policy, **opts)

    def run(self, logger=None) -> list[dict]:
        from tamprl.evaluation import evaluate
        from tamprl.training.checkpoints import atomic_save
        from tamprl.training.reporting import log_round, plot_history

        r, p = self.recipe, self.recipe.ppo
        start = time.perf_counter() - self.elapsed

        def finished() -> bool:
            return self.round >= r.train.rounds or (time.perf_counter() - start) / 60.0 >= r.train.time_budget_min

        if finished():  # a resumed run that is already done starts no env workers
            return self.history
        self._collector = self._make_collector()
        try:
            for batch in self._collector:
                self.frames += batch.numel()
                losses = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0}
                updates = 0
                for _ in tqdm(range(p.epochs), desc=f"round {self.round + 1}: PPO epochs", leave=False,
                              disable=not self.progress):
                    with torch.no_grad():
                        self.advantage(batch)
                    self.buffer.extend(batch.reshape(-1))
                    for mb in self.buffer:
                        out = self.loss(mb)
                        loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                        self.opt.zero_grad()
                        loss.backward()
                        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), p.max_grad_norm)
                        self.opt.step()
                        for k in losses:
                            losses[k] += float(out[k].detach())
                        updates += 1
                self._collector.update_policy_weights_()
                ev = evaluate(self.policy, self.domain, r.eval.episodes, r.eval.seed, run_log=self.run_log,
                              weights_version=self.round + 1)
                self.round += 1
                self.elapsed = time.perf_counter() - start
                row = {"round": self.round, "wall_s": round(self.elapsed, 1), "frames": self.frames,
                       # per step: a batch cuts episodes at both ends, so a per-episode mean would be biased
                       "train_reward_per_step": float(batch["next", "reward"].mean()),
                       **{k: v / max(1, updates) for k, v in losses.items()}, **ev.as_row()}
                self.history.append(row)
                log_round(row, self.run_log, logger)
                if self.verbose:
                    tqdm.write(f"round {self.round}/{r.train.rounds}  {self.elapsed / 60:.1f} min  frames {self.frames}  "
                               f"reward/step {row['train_reward_per_step']:.4f}  eval success {ev.success_rate:.0%}")
                self.run_dir.mkdir(parents=True, exist_ok=True)
                atomic_save({"recipe": r.to_dict(), "policy": self.policy.state_dict(),
                             "critic": self.critic.state_dict(), "opt": self.opt.state_dict(),
                             "round": self.round, "elapsed": self.elapsed, "history": self.history,
                             "frames": self.frames, "domain": r.domain_name}, self.run_dir / "checkpoint.pt")
                plot_history(self.history, r, self.run_dir)
                if finished():
                    break
        finally:
            self.close()
        return self.history

    def close(self) -> None:
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = None
