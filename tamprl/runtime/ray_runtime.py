"""``runtime: ray``: every task and motion node a Ray actor; the training node and the
datasets in the driver.

Q_task and Q_motion are :class:`~tamprl.nodes.PriorityQueue` actors that the nodes
reach through :class:`RemoteQueue` (same method names, so node code does not change).
A motion actor's ``step`` returns the rows it labelled, and the driver extends the
TorchRL buffers with them at once: supervision is in the driver's buffers, and on disk
at the next checkpoint, as soon as it exists anywhere. Actors restart when they crash
(``max_restarts=-1``); a step lost with its actor is resubmitted.
``ray.address`` joins a cluster; without it a local Ray instance starts.
"""

from __future__ import annotations

import time

from tqdm import tqdm

from tamprl.nodes import MotionNode, PriorityQueue, TaskNode, WeightStore
from tamprl.nodes.training_node import TrainingNode


class RemoteQueue:
    """A PriorityQueue actor behind the queue's own interface."""

    def __init__(self, handle):
        self.handle = handle

    def push(self, priority, item) -> bool:
        import ray

        return ray.get(self.handle.push.remote(priority, item))

    def pop(self):
        import ray

        return ray.get(self.handle.pop.remote())

    def size(self) -> int:
        import ray

        return ray.get(self.handle.size.remote())


class _Outbox:
    """A motion actor's buffers: rows wait here until its step returns them."""

    def __init__(self):
        self.rows = []

    def extend(self, td):
        self.rows.append(td)

    def __len__(self):
        return sum(len(t) for t in self.rows)

    def take(self):
        import torch

        rows, self.rows = self.rows, []
        return torch.cat(rows) if rows else None


def _run_log(run_dir):
    """The run's event log, when this actor sees the run directory (always on one
    machine; on a cluster only where the path is shared)."""
    from pathlib import Path

    from tamprl.data.run_log import RunLog

    return RunLog(run_dir) if run_dir is not None and Path(run_dir).exists() else None


class TaskActor:
    def __init__(self, recipe, q_task, q_motion, seed: int, name: str, run_dir=None):
        self.node = TaskNode(recipe.domain, recipe.objects, RemoteQueue(q_task), RemoteQueue(q_motion), seed,
                             recipe.runtime.sample_prob, run_log=_run_log(run_dir), name=name,
                             max_pending=2 * recipe.runtime.motion_nodes)

    def step(self) -> dict:
        out = self.node.step()
        if out.get("waiting"):
            time.sleep(0.05)
        return out


class MotionActor:
    def __init__(self, recipe, q_task, q_motion, seed: int, name: str, run_dir=None):
        self.task_rows, self.motion_rows = _Outbox(), _Outbox()
        self.weights = WeightStore()
        self.node = MotionNode(recipe, RemoteQueue(q_task), RemoteQueue(q_motion), self.task_rows, self.motion_rows,
                               seed, weights=self.weights, feedback=recipe.feedback.motion,
                               feedback_after=recipe.feedback.motion_after, run_log=_run_log(run_dir), name=name)

    def set_weights(self, version: int, state) -> None:
        self.weights.set(version, state)

    def step(self):
        out = self.node.step()
        stats = {k: self.node.stats[k] for k in ("actions", "warm_actions", "sco_iterations", "refine_s")}
        return {**out, "node_stats": stats}, self.task_rows.take(), self.motion_rows.take()


CONSOLE_EVERY_S = 5.0
TASK_CPUS = 0.25  # FF takes milliseconds; a task node mostly waits for Q_motion to drain
MOTION_CPUS = 1.0


def _start_ray(address: str, task_nodes: int, motion_nodes: int):
    """Join ``address``, or start a local instance with at least as many logical CPUs as
    the nodes ask for: Ray would otherwise leave the actors that do not fit pending
    (on 2 cores, 2 motion nodes and a task node ask for 2.25)."""
    import math
    import os

    import ray

    if ray.is_initialized():
        return
    kwargs = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        ray.init(address=address, **kwargs)
    else:
        need = math.ceil(motion_nodes * MOTION_CPUS + task_nodes * TASK_CPUS)
        ray.init(num_cpus=max(os.cpu_count() or 1, need), **kwargs)


def run_ray(recipe, run_dir, progress: bool = True, verbose: bool = True, logger=None, trainer=None) -> list[dict]:
    import ray

    from tamprl.train import Trainer

    trainer = trainer or Trainer(recipe, run_dir, progress=False, verbose=verbose)
    trainer.progress = False
    rt = recipe.runtime
    _start_ray(rt.ray_address, rt.task_nodes, rt.motion_nodes)
    queue_cls = ray.remote(num_cpus=0)(PriorityQueue)
    q_task, q_motion = queue_cls.remote(), queue_cls.remote()
    restart = dict(max_restarts=-1, max_task_retries=0)
    seed = recipe.seed * 100_003 + trainer.round
    task_cls = ray.remote(num_cpus=TASK_CPUS, **restart)(TaskActor)
    motion_cls = ray.remote(num_cpus=MOTION_CPUS, **restart)(MotionActor)
    run_dir = str(trainer.run_dir)
    tasks = [task_cls.remote(recipe, q_task, q_motion, seed * 101 + i, f"task-{i}", run_dir)
             for i in range(rt.task_nodes)]
    motions = [motion_cls.remote(recipe, q_task, q_motion, seed * 103 + i, f"motion-{i}", run_dir)
               for i in range(rt.motion_nodes)]
    node_stats = [dict(actions=0, warm_actions=0, sco_iterations=0, refine_s=0.0) for _ in motions]
    weights = WeightStore()
    training = TrainingNode(trainer, weights, rt.train_steps_per_call, rt.publish_every, rt.train_steps_per_plan)
    counts = {"task_plans": 0, "refined_plans": 0, "refine_failures": 0, "transitions": 0, "restarts": 0}
    pending = {}  # ObjectRef -> (kind, index)

    def submit(kind, i):
        actor = tasks[i] if kind == "task" else motions[i]
        pending[actor.step.remote()] = (kind, i)

    for i in range(len(tasks)):
        submit("task", i)
    for i in range(len(motions)):
        submit("motion", i)
    sent_version = 0
    start = time.perf_counter() - trainer.elapsed
    next_round = time.perf_counter() + 60.0 * rt.round_min
    bar = tqdm(desc="ray nodes", unit="plan", disable=not progress)
    next_console = 0.0
    try:
        while trainer.round < recipe.train.rounds and (time.perf_counter() - start) / 60.0 < recipe.train.time_budget_min:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.05)
            for ref in ready:
                kind, i = pending.pop(ref)
                try:
                    out = ray.get(ref)
                except ray.exceptions.RayActorError:
                    counts["restarts"] += 1  # the actor died with this step; Ray restarts it
                    submit(kind, i)
                    continue
                if kind == "task":
                    counts["task_plans"] += out.get("planned", 0)
                else:
                    result, task_rows, motion_rows = out
                    if task_rows is not None:
                        trainer.task_buffer.extend(task_rows)
                        trainer.motion_buffer.extend(motion_rows)
                        counts["transitions"] += len(task_rows)
                    counts["refined_plans"] += result.get("refined", 0)
                    counts["refine_failures"] += result.get("failed", 0)
                    node_stats[i] = result["node_stats"]  # running totals (reset if the actor restarted)
                    bar.update(result.get("refined", 0))
                    if result.get("idle"):
                        time.sleep(0.01)
                submit(kind, i)
            training.plans_seen = counts["refined_plans"]
            if training.step().get("waiting") and not ready:
                time.sleep(0.01)
            if time.perf_counter() >= next_console:  # the live console line
                minutes = max((time.perf_counter() - start) / 60.0, 1e-9)
                last = trainer.history[-1] if trainer.history else {}
                bar.set_postfix(plans_min=f"{counts['refined_plans'] / minutes:.0f}",
                                q_task=ray.get(q_task.size.remote()), q_motion=ray.get(q_motion.size.remote()),
                                buffer=len(trainer.motion_buffer), loss=f"{training.last_losses.get('loss_task', float('nan')):.3f}",
                                v=weights.version, success=f"{last.get('success_rate', float('nan')):.0%}")
                next_console = time.perf_counter() + CONSOLE_EVERY_S
            if recipe.feedback.motion and weights.version != sent_version:
                _, state = weights.get()
                ref = ray.put(state)
                for m in motions:
                    m.set_weights.remote(weights.version, ref)
                sent_version = weights.version
            if time.perf_counter() >= next_round:
                stats = {**counts, "q_task": ray.get(q_task.size.remote()), "q_motion": ray.get(q_motion.size.remote()),
                         "train_steps": training.steps, "weights_version": weights.version,
                         "motion_nodes": len(motions), "task_nodes": len(tasks), **training.last_losses}
                actions = sum(n["actions"] for n in node_stats)
                stats["warm_actions"] = sum(n["warm_actions"] for n in node_stats)
                stats["sco_iterations_per_action"] = sum(n["sco_iterations"] for n in node_stats) / max(1, actions)
                stats["refine_s_per_action"] = sum(n["refine_s"] for n in node_stats) / max(1, actions)
                minutes = (time.perf_counter() - start) / 60.0
                stats["plans_per_min"] = counts["refined_plans"] / max(minutes, 1e-9)
                trainer.episodes_collected = counts["refined_plans"]
                trainer.end_round(stats, start, logger)
                next_round = time.perf_counter() + 60.0 * rt.round_min
    finally:
        bar.close()
        for a in tasks + motions:
            ray.kill(a, no_restart=True)
    return trainer.history
