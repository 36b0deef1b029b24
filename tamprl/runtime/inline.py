"""``runtime: inline``: every node in this process, stepped round-robin."""

from __future__ import annotations

import time

from tqdm import tqdm

from tamprl.nodes import ExplorationNode, MotionNode, PriorityQueue, TaskNode, TrainingNode, WeightStore
from tamprl.nodes.exploration_node import exploration_allowed
from tamprl.runtime.totals import explore_totals, motion_totals
from tamprl.seeds import derive


def node_seeds(recipe, round_: int):
    """``seed(kind, i)``: node ``i`` of a kind, in the session that starts at ``round_``
    (a resumed run does not replay its first problems)."""
    return lambda kind, i: derive(recipe.seed, kind, i, round_)


def build_nodes(recipe, trainer, q_task, q_motion, weights):
    """The recipe's task, motion and training nodes around shared ports."""
    rt, seed = recipe.runtime, node_seeds(recipe, trainer.round)
    task = [TaskNode(trainer.domain, q_task, q_motion, seed=seed("task-node", i), sample_prob=rt.sample_prob,
                     run_log=trainer.run_log, name=f"task-{i}") for i in range(rt.task_nodes)]
    bufs = trainer.buffers
    motion = [MotionNode(recipe, q_task, q_motion, bufs["task"], bufs["motion"], seed=seed("motion-node", i),
                         weights=weights, feedback=recipe.feedback.motion, feedback_after=recipe.feedback.motion_after,
                         run_log=trainer.run_log, name=f"motion-{i}",
                         explore_buffers=(bufs["explore_task"], bufs["explore_motion"])) for i in range(rt.motion_nodes)]
    explore = [ExplorationNode(recipe, q_task, bufs["neg"], weights, seed=seed("exploration-node", i),
                               run_log=trainer.run_log,
                               name=f"explore-{i}") for i in range(recipe.exploration.nodes if recipe.feedback.task else 0)]
    training = TrainingNode(trainer, weights, rt.train_steps_per_call, rt.publish_every, rt.train_steps_per_plan)
    return task, motion, explore, training


def node_stats(task, motion, training, q_task, q_motion, explore=()) -> dict:
    m = [n.stats for n in motion]
    return {
        "task_plans": sum(n.stats["plans"] for n in task),
        "refined_plans": sum(s["refined_plans"] for s in m),
        "refine_failures": sum(s["failed"] for s in m),
        "transitions": sum(s["transitions"] for s in m),
        "explore_transitions": sum(s["explore_transitions"] for s in m),
        **motion_totals(m),
        "q_task": q_task.size(), "q_motion": q_motion.size(),
        "train_steps": training.steps, "weights_version": training.weights.latest_version(),
        **training.last_losses,
        **explore_totals([n.stats for n in explore]),
    }


def run_inline(recipe, run_dir, progress: bool = True, verbose: bool = True, logger=None, trainer=None) -> list[dict]:
    from tamprl.training import make_trainer

    trainer = trainer or make_trainer(recipe, run_dir, progress=False, verbose=verbose)
    trainer.progress = False  # the training node's short fits would each draw a bar
    q_task, q_motion, weights = PriorityQueue(), PriorityQueue(), WeightStore()
    task, motion, explore, training = build_nodes(recipe, trainer, q_task, q_motion, weights)
    r = recipe
    start = time.perf_counter() - trainer.elapsed
    next_round = time.perf_counter() + 60.0 * r.runtime.round_min
    bar = tqdm(desc="inline nodes", unit="plan", disable=not progress)
    while trainer.round < r.train.rounds and (time.perf_counter() - start) / 60.0 < r.train.collect_min:
        for node in task:
            if q_motion.size() < 2 * len(motion):  # keep Q_motion fed, not flooded
                node.step()
        for node in motion:
            if node.step().get("refined"):
                bar.update(1)
        plans = sum(n.stats["refined_plans"] for n in motion)
        for node in explore:
            if exploration_allowed(r.exploration, sum(e.stats["episodes"] for e in explore), plans):
                node.step()
        training.plans_seen = sum(n.stats["refined_plans"] for n in motion)
        training.step()
        if time.perf_counter() >= next_round:
            stats = node_stats(task, motion, training, q_task, q_motion, explore)
            bar.set_postfix(q_task=stats["q_task"], q_motion=stats["q_motion"], v=stats["weights_version"])
            trainer.episodes_collected = stats["refined_plans"]
            trainer.end_round(stats, start, logger)
            next_round = time.perf_counter() + 60.0 * r.runtime.round_min
    bar.close()
    if r.train.polish_min > 0 and not trainer.polished:
        stats = node_stats(task, motion, training, q_task, q_motion, explore)
        trainer.episodes_collected = stats["refined_plans"]
        trainer.progress = progress
        trainer.polish(stats, time.perf_counter() - start, logger)
    return trainer.history
