"""``runtime: ray``: every node a Ray actor (task, motion, training); the driver only
routes messages and draws the console.

Q_task and Q_motion are :class:`~tamprl.nodes.PriorityQueue` actors that the nodes
reach through :class:`RemoteQueue` (same method names, so node code does not change).
The training actor owns the TorchRL buffers and the checkpoint. A motion actor's
``step`` returns the rows it labelled as separate objects, which the driver hands to
the training actor by reference (the rows never pass through the driver). Actors
restart when they crash (``max_restarts=-1``); a motion step lost with its actor is
resubmitted. Rows not yet in a checkpoint stay referenced by the driver, so a
restarted training actor (which resumes from the checkpoint) gets them again: no
supervision that reached the driver is lost. ``ray.address`` joins a cluster; without
it a local Ray instance starts.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

from tamprl.nodes import ExplorationNode, MotionNode, PriorityQueue, TaskNode, WeightStore
from tamprl.nodes.exploration_node import exploration_allowed
from tamprl.nodes.training_node import TrainingNode
from tamprl.runtime.inline import node_seeds
from tamprl.runtime.totals import RestartingCounts, explore_base, explore_totals, motion_totals

ROWS_PER_STEP = 2  # what a motion or exploration actor's step returns: result, {buffer: rows}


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
        self.node = TaskNode(recipe.make_domain(), RemoteQueue(q_task), RemoteQueue(q_motion), seed,
                             recipe.runtime.sample_prob, run_log=_run_log(run_dir), name=name,
                             max_pending=2 * recipe.runtime.motion_nodes)

    def step(self) -> dict:
        out = self.node.step()
        if out.get("waiting"):
            time.sleep(WAIT_S)  # Q_motion is full: each poll is a Ray call to the queue actor
        return out


def _take(outboxes: dict) -> dict:
    """{buffer name: rows} of the outboxes that hold any."""
    return {name: rows for name, box in outboxes.items() if (rows := box.take()) is not None}


class MotionActor:
    def __init__(self, recipe, q_task, q_motion, seed: int, name: str, run_dir=None):
        self.out = {name: _Outbox() for name in ("task", "motion", "explore_task", "explore_motion")}
        self.weights = WeightStore()
        self.node = MotionNode(recipe, RemoteQueue(q_task), RemoteQueue(q_motion), self.out["task"], self.out["motion"],
                               seed, weights=self.weights, feedback=recipe.feedback.motion,
                               feedback_after=recipe.feedback.motion_after, run_log=_run_log(run_dir), name=name,
                               explore_buffers=(self.out["explore_task"], self.out["explore_motion"]))

    def set_weights(self, version: int, state) -> None:
        self.weights.set(version, state)

    def step(self):
        """(what the node did, {buffer name: rows})."""
        out = self.node.step()
        if out.get("idle"):
            time.sleep(WAIT_S / 4)  # Q_motion is empty; the task nodes are planning
        stats = {k: self.node.stats[k] for k in ("actions", "warm_actions", "sco_iterations", "refine_s")}
        return {**out, "node_stats": stats}, _take(self.out)


class ExplorationActor:
    def __init__(self, recipe, q_task, seed: int, name: str, run_dir=None):
        self.out = {"neg": _Outbox()}
        self.weights = WeightStore()
        self.node = ExplorationNode(recipe, RemoteQueue(q_task), self.out["neg"], self.weights, seed,
                                    run_log=_run_log(run_dir), name=name)

    def set_weights(self, version: int, state) -> None:
        self.weights.set(version, state)

    def step(self):
        out = self.node.step()
        if out.get("waiting"):
            time.sleep(WAIT_S)  # no weights yet, or the motion nodes are behind
        return {**out, "node_stats": dict(self.node.stats)}, _take(self.out)


class TrainingActor:
    """The training node with the datasets and the checkpoint (a :class:`Trainer`
    resumed from the run directory, so a restarted actor continues from the last
    round's checkpoint). ``extend`` takes numbered row batches and skips numbers it
    has seen, so the driver can resend everything since the checkpoint after a crash
    without doubling rows."""

    def __init__(self, recipe, run_dir):
        import uuid

        from tamprl.training import make_trainer

        self.trainer = make_trainer(recipe, run_dir, progress=False, verbose=False)
        # A new id each time the actor (re)starts: the driver resends rows when it changes.
        self.incarnation = uuid.uuid4().hex
        rt = recipe.runtime
        self.weights = WeightStore()
        last = self.trainer.history[-1] if self.trainer.history else {}
        self.weights.version = int(last.get("weights_version", 0))  # versions keep counting up
        self.node = TrainingNode(self.trainer, self.weights, rt.train_steps_per_call, rt.publish_every,
                                 rt.train_steps_per_plan)
        self.node.steps = int(last.get("train_steps", 0))
        self._applied: set[int] = set()

    def resume_counters(self, version: int, steps: int) -> None:
        """After a restart: count on from what the driver last saw, not from the
        checkpoint, so no version number is published twice for different weights and
        the steps-per-plan throttle does not let a burst of training starve the planners."""
        self.weights.version = max(self.weights.version, int(version))
        self.node.steps = max(self.node.steps, int(steps))

    def state(self) -> dict:
        t = self.trainer
        return {"round": t.round, "elapsed": t.elapsed, "history": t.history, "weights_version": self.weights.version,
                "train_steps": self.node.steps, "buffer": len(t.motion_buffer), "incarnation": self.incarnation,
                "last_seq": int(t.runtime_state.get("last_seq", 0))}

    def extend(self, seq: int, rows: dict) -> int:
        """Rows ({buffer name: TensorDict}) numbered ``seq``; a number seen is skipped."""
        if seq not in self._applied and seq > int(self.trainer.runtime_state.get("last_seq", 0)):
            for name, td in rows.items():
                self.trainer.buffers[name].extend(td)
        self._applied.add(seq)
        return len(self.trainer.motion_buffer)

    def step(self, plans_seen: int):
        """(what the node did, (version, weights) when it published else None, buffer size)."""
        self.node.plans_seen = plans_seen
        out = self.node.step()
        published = self.weights.get() if "published" in out else None
        if out.get("waiting"):
            time.sleep(WAIT_S / 2)
        return {**out, "steps": self.node.steps, "incarnation": self.incarnation}, published, len(self.trainer.motion_buffer)

    def polish(self, stats: dict, elapsed: float, last_seq: int) -> dict:
        """``train.polish_min`` of training alone (the other actors are gone), then the
        last round's end; the history row. A polished run's retry returns that row."""
        if self.trainer.polished:
            return self.trainer.history[-1]
        self._before_checkpoint(stats, last_seq)
        row = self.trainer.polish({**stats, "train_steps": self.node.steps}, elapsed)
        self._applied.clear()  # all in the checkpoint now; the driver forgets them too
        return row

    def _before_checkpoint(self, stats: dict, last_seq: int) -> None:
        """What a round's checkpoint records from the driver: plans so far, last row batch."""
        self.trainer.episodes_collected = stats.get("refined_plans", 0)
        self.trainer.runtime_state = {"last_seq": last_seq}

    def end_round(self, stats: dict, elapsed: float, round_no: int, last_seq: int) -> dict:
        """Evaluate and checkpoint round ``round_no`` (buffers included, and ``last_seq``,
        the last row batch they hold); the history row. A retry after a crash that
        came after the checkpoint returns that round's row instead of a second round."""
        if self.trainer.round >= round_no:
            return self.trainer.history[round_no - 1]
        self._before_checkpoint(stats, last_seq)
        row = self.trainer.end_round(stats, elapsed=elapsed)
        self._applied.clear()  # all in the checkpoint now; the driver forgets them too
        return row


CONSOLE_EVERY_S = 5.0
WAITING_SAY_S = 15.0  # how often the console says which node actors have not answered yet
# How long a node that found nothing to do waits before its next step: at 0.05 s the
# queue actors answered ~20 polls a second each and took a fifth of a core apiece.
WAIT_S = 0.2
TASK_CPUS = 0.25  # FF takes milliseconds; a task node mostly waits for Q_motion to drain
MOTION_CPUS = 1.0
EXPLORE_CPUS = 0.5  # rollouts of a small policy; it waits for weights at first


def _start_ray(address: str, task_nodes: int, motion_nodes: int, explore_nodes: int = 0):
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
        need = math.ceil(motion_nodes * MOTION_CPUS + task_nodes * TASK_CPUS + explore_nodes * EXPLORE_CPUS)
        # Ray starts workers at nice 15; the run's rounds are wall-clock minutes, so on a
        # shared machine its actors got a few percent of a core and rounds ended with no
        # plan. The local instance's workers run at the driver's priority (a cluster's
        # are set where it starts: RAY_worker_niceness=0 ray start ...).
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=max(os.cpu_count() or 1, need), **kwargs)


def run_ray(recipe, run_dir, progress: bool = True, verbose: bool = True, logger=None) -> list[dict]:
    """The training actor builds the only Trainer (with the buffers and checkpoint)."""
    import ray

    from tamprl.training.imitation import polished

    rt = recipe.runtime
    _start_ray(rt.ray_address, rt.task_nodes, rt.motion_nodes,
               recipe.exploration.nodes if recipe.feedback.task else 0)
    queue_cls = ray.remote(num_cpus=0)(PriorityQueue)
    q_task, q_motion = queue_cls.remote(), queue_cls.remote()
    restart = dict(max_restarts=-1, max_task_retries=0)
    run_dir = str(run_dir)
    # The training actor shares a core with the driver's routing (which mostly waits).
    learner = ray.remote(num_cpus=0, **restart)(TrainingActor).remote(recipe, run_dir)
    state = ray.get(learner.state.remote())
    seed = node_seeds(recipe, state["round"])
    task_cls = ray.remote(num_cpus=TASK_CPUS, **restart)(TaskActor)
    motion_cls = ray.remote(num_cpus=MOTION_CPUS, **restart)(MotionActor)
    tasks = [task_cls.remote(recipe, q_task, q_motion, seed("task-node", i), f"task-{i}", run_dir)
             for i in range(rt.task_nodes)]
    motions = [motion_cls.remote(recipe, q_task, q_motion, seed("motion-node", i), f"motion-{i}", run_dir)
               for i in range(rt.motion_nodes)]
    explore_cls = ray.remote(num_cpus=EXPLORE_CPUS, **restart)(ExplorationActor)
    explorers = [explore_cls.remote(recipe, q_task, seed("exploration-node", i), f"explore-{i}", run_dir)
                 for i in range(recipe.exploration.nodes if recipe.feedback.task else 0)]
    node_stats = [dict(actions=0, warm_actions=0, sco_iterations=0, refine_s=0.0) for _ in motions]
    history = state["history"]
    # Totals count on across sessions of a run (and the training throttle compares
    # steps with plans, so both must resume together; the exploration throttle compares
    # episodes with plans, so those too).
    last_row = history[-1] if history else {}
    explore_stats = [RestartingCounts(explore_base(last_row) if i == 0 else None) for i in range(len(explorers))]
    counts = {k: last_row.get(k, 0) for k in ("task_plans", "refined_plans", "refine_failures", "transitions",
                                              "restarts", "explore_transitions")}
    version, last_losses, buffer_size, train_steps = state["weights_version"], {}, state["buffer"], state["train_steps"]
    pending = {}  # ObjectRef -> (kind, index, row refs)
    unsaved: dict[int, tuple] = {}  # row batches the training actor got since its checkpoint
    seq = state["last_seq"]  # row batches are numbered across sessions of the run
    live = {"incarnation": state["incarnation"]}  # which start of the training actor we talk to

    def submit(kind, i):
        if kind == "task":
            pending[tasks[i].step.remote()] = (kind, i, None)
        elif kind in ("motion", "explore"):
            actor = motions[i] if kind == "motion" else explorers[i]
            ref, rows_ref = actor.step.options(num_returns=ROWS_PER_STEP).remote()
            pending[ref] = (kind, i, rows_ref)
        else:
            pending[learner.step.remote(counts["refined_plans"])] = (kind, 0, None)

    def submit_round(args: tuple) -> None:
        """A round's end (evaluation, checkpoint) on the training actor. The driver does
        not wait for it: while the actor evaluates, the task, motion and exploration
        nodes go on (a blocking wait idled them for the whole evaluation, up to a third
        of a 5-object run's early rounds, whose failed episodes run 800 steps)."""
        pending[learner.end_round.remote(*args)] = ("round", 0, args)

    def round_under_way():
        """(ref, args) of the round's end in flight, or None (there is one at a time)."""
        return next(((ref, args) for ref, (kind, _, args) in pending.items() if kind == "round"), None)

    def retry_round(ref, args) -> None:
        """The round's end died with the training actor: recover, which asks for it
        again; if another failed call had this restart handled already, ask here."""
        pending[ref] = ("round", 0, args)
        recover()
        if ref in pending:
            pending.pop(ref)
            submit_round(args)

    parked: set[int] = set()  # exploration nodes waiting for the motion nodes

    def explore_allowed() -> bool:
        episodes = sum(n.totals().get("episodes", 0) for n in explore_stats)
        return exploration_allowed(recipe.exploration, episodes, counts["refined_plans"])

    def recover():
        """After a training-actor restart: every row batch since its checkpoint, again
        (the actor skips batches its checkpoint already holds). A round's end under way
        is submitted again between the batches it must hold and the later ones, the
        order the first submission had, so its checkpoint's ``last_seq`` stays true.
        Several failed calls report one restart: it is handled once."""
        while True:
            try:
                incarnation = ray.get(learner.state.remote())["incarnation"]
                if incarnation == live["incarnation"]:
                    return  # this restart was handled when another call reported it
                ray.get(learner.resume_counters.remote(version, train_steps))
                break
            except ray.exceptions.RayActorError:
                time.sleep(0.5)  # still restarting
        live["incarnation"] = incarnation
        counts["restarts"] += 1
        under_way = round_under_way()
        cut = under_way[1][3] if under_way else float("inf")
        for k, rows_ref in sorted(unsaved.items()):
            if k <= cut:
                learner.extend.remote(k, rows_ref)
        if under_way:
            pending.pop(under_way[0])
            submit_round(under_way[1])
        for k, rows_ref in sorted(unsaved.items()):
            if k > cut:
                learner.extend.remote(k, rows_ref)

    def finish_round(row: dict, args: tuple) -> None:
        nonlocal next_round
        for k in [k for k in unsaved if k <= args[3]]:  # the round's checkpoint holds these row batches
            del unsaved[k]
        history.append(row)
        _log_row(row, logger, recipe, verbose)
        next_round = time.perf_counter() + 60.0 * rt.round_min

    def round_stats() -> dict:
        stats = {**counts, "q_task": ray.get(q_task.size.remote()), "q_motion": ray.get(q_motion.size.remote()),
                 "weights_version": version, "train_steps": train_steps, "motion_nodes": len(motions),
                 "task_nodes": len(tasks), **last_losses}
        stats.update(motion_totals(node_stats))
        minutes = (time.perf_counter() - start) / 60.0
        stats["plans_per_min"] = counts["refined_plans"] / max(minutes, 1e-9)
        stats.update(explore_totals([n.totals() for n in explore_stats]))
        return stats

    def polish() -> None:
        """The budget's last train.polish_min: the planners and explorers stop (their
        cores go to training), the training actor polishes and ends a last round."""
        stats = round_stats()
        for a in tasks + motions + explorers:
            ray.kill(a, no_restart=True)
        bar.set_description(f"polishing {recipe.train.polish_min:g} min")
        while True:
            try:
                row = ray.get(learner.polish.remote(stats, time.perf_counter() - start, seq))
                break
            except ray.exceptions.RayActorError:
                recover()  # the rows since the last checkpoint, again; then polish again
        finish_round(row, (stats, None, len(history) + 1, seq))

    for i in range(len(tasks)):
        submit("task", i)
    for i in range(len(motions)):
        submit("motion", i)
    for i in range(len(explorers)):
        submit("explore", i)
    submit("train", 0)
    sent_version = version
    start = time.perf_counter() - state["elapsed"]
    next_round = time.perf_counter() + 60.0 * rt.round_min
    bar = tqdm(desc="ray nodes", unit="plan", disable=not progress)
    next_console = 0.0
    answered: set[tuple[str, int]] = set()  # node actors that finished a step: the others are starting or pending
    actors = [("task", i) for i in range(len(tasks))] + [("motion", i) for i in range(len(motions))] + \
        [("explore", i) for i in range(len(explorers))]
    waiting_said = time.perf_counter()
    try:
        while len(history) < recipe.train.rounds and (time.perf_counter() - start) / 60.0 < recipe.train.collect_min:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.05)
            for ref in ready:
                kind, i, rows = pending.pop(ref)
                try:
                    out = ray.get(ref)
                except ray.exceptions.RayActorError:
                    if kind == "round":
                        retry_round(ref, rows)
                        continue
                    if kind == "train":
                        recover()
                    else:
                        counts["restarts"] += 1  # the actor died with this step; Ray restarts it
                    submit(kind, i)
                    continue
                if kind == "round":
                    finish_round(out, rows)
                    continue
                answered.add((kind, i))
                if kind == "task":
                    counts["task_plans"] += out.get("planned", 0)
                elif kind == "motion":
                    result = out
                    n_rows = result.get("transitions", 0)
                    if n_rows:
                        seq += 1
                        unsaved[seq] = rows
                        learner.extend.remote(seq, rows)
                        counts["explore_transitions" if result.get("origin") == "explore" else "transitions"] += n_rows
                    counts["refined_plans"] += result.get("refined", 0)
                    counts["refine_failures"] += result.get("failed", 0)
                    node_stats[i] = result["node_stats"]  # running totals (reset if the actor restarted)
                    bar.update(result.get("refined", 0))
                elif kind == "explore":
                    if out.get("negatives"):
                        seq += 1
                        unsaved[seq] = rows
                        learner.extend.remote(seq, rows)
                    explore_stats[i].update(out["node_stats"])
                    if not explore_allowed():
                        parked.add(i)  # resubmitted once the motion nodes catch up
                        continue
                else:
                    step_out, published, buffer_size = out
                    if step_out["incarnation"] != live["incarnation"]:  # it restarted since we last looked
                        recover()
                    train_steps = max(step_out["steps"], train_steps)  # a restarted actor may lag behind
                    if "trained" in step_out:
                        last_losses = {k: v for k, v in step_out.items() if k.startswith(("loss", "accuracy"))}
                    if published is not None:
                        version, weights_state = published
                        readers = (motions if recipe.feedback.motion else []) + explorers
                        if readers and version != sent_version:
                            shared = ray.put(weights_state)
                            for m in readers:
                                m.set_weights.remote(version, shared)
                            sent_version = version
                submit(kind, i)
            if parked and explore_allowed():
                for j in sorted(parked):
                    submit("explore", j)
                parked.clear()
            if time.perf_counter() >= next_console:  # the live console line
                minutes = max((time.perf_counter() - start) / 60.0, 1e-9)
                last = history[-1] if history else {}
                bar.set_postfix(plans_min=f"{counts['refined_plans'] / minutes:.0f}",
                                q_task=ray.get(q_task.size.remote()), q_motion=ray.get(q_motion.size.remote()),
                                buffer=buffer_size, loss=f"{last_losses.get('loss_task', float('nan')):.3f}",
                                v=version, success=f"{last.get('success_rate', float('nan')):.0%}")
                next_console = time.perf_counter() + CONSOLE_EVERY_S
                silent = [a for a in actors if a not in answered]
                if silent and time.perf_counter() - waiting_said >= WAITING_SAY_S:
                    waiting_said = time.perf_counter()
                    tqdm.write(f"ray: {len(silent)} of {len(actors)} node actors have not finished a step yet "
                               f"({', '.join(f'{k}-{j}' for k, j in silent[:6])}): starting, or pending for CPUs "
                               f"(`ray status` shows what the cluster has; each motion node asks for "
                               f"{MOTION_CPUS:g} CPU)", file=sys.stderr)
            if time.perf_counter() >= next_round:  # never while a round's end is in flight (next_round is inf)
                submit_round((round_stats(), time.perf_counter() - start, len(history) + 1, seq))
                next_round = float("inf")  # set again when this round is in
        while (under_way := round_under_way()) is not None:  # out of time with a round's end in flight: wait
            ref, args = under_way
            pending.pop(ref)
            try:
                row = ray.get(ref)
            except ray.exceptions.RayActorError:
                retry_round(ref, args)
                continue
            finish_round(row, args)
        if recipe.train.polish_min > 0 and not polished(history):
            polish()
    finally:
        bar.close()
        for a in tasks + motions + explorers + [learner]:
            ray.kill(a, no_restart=True)
    return history


def _log_row(row: dict, logger, recipe, verbose: bool) -> None:
    """The driver's part of a round's logging (the training actor wrote the event log)."""
    from tamprl.training.reporting import log_round, round_line

    log_round(row, logger=logger)
    if verbose:
        tqdm.write(round_line(row, recipe, row.get("refined_plans", 0)))
