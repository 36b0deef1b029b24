"""Exploration node (paper appendix A, algorithm 3): task feedback.

Rolls π_lo ∘ π_hi out on sampled problems under an execution monitor: an abstract
action starts only when its preconditions hold and runs until its postconditions
hold. What the monitor rejects becomes a negative example for π_hi (``D_neg``):

- a proposal whose preconditions fail (alternatives are then drawn from the softmax
  of π_hi's logits at a temperature that grows by ``eta`` with each rejection);
- a premature switch (the running action's postconditions do not hold yet);
- a delayed switch (they hold, and π_hi still proposes the same action).

States where π_hi needs supervision go back to Q_task: the current state after a
precondition failure or a delayed switch, the last trusted transition after a
premature switch or a rollout that ends short of the goal. The monitor exists only
here, in training; evaluation runs the bare policy.

The monitor also watches π_lo: an object that is neither the action's own nor held
moving more than ``push_tolerance`` means π_lo ran into it, which the planner's paths
never do. The state ``push_backup`` steps before the contact goes to Q_task: the
planner's path from where π_lo had drifted to is the supervision that steers it
around the obstacle (DAgger's relabelling of visited states). With ``push_recovery``
the state the push was caught in (the robot touching the object) goes too: the
planner's way out of the contact. The rollout ends there unless ``push_ends_rollout``
is false; then it goes on to reach the later actions.

And it watches for a stall: the robot all but still for ``stall_steps`` steps while
its action is unfinished (π_lo at a point where its output vanishes, often against a
wall or an object). The policy would stay there to the end of the episode, so the
rollout ends and the stalled state itself goes to Q_task: the planner's path from
the very state π_lo cannot leave.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch
from tensordict import TensorDict

from tamprl.data import keys
from tamprl.nodes.messages import TaskRequest
from tamprl.policies.cpu import small_net_cpu_mode
from tamprl.seeds import training_problem_seed

# Why a proposal was rejected (the ``reason`` of a negative row and of a request).
PRECONDITION, PREMATURE, DELAYED, UNFINISHED = "precondition", "premature", "delayed", "unfinished"
COLLISION = "collision"  # π_lo pushed an object (a request only; π_hi's choice was not wrong)
RECOVERY = "recovery"  # the state a push was caught in (a request only)
STALLED = "stalled"  # π_lo stood still with its action unfinished (a request only)


def exploration_allowed(cfg, episodes: int, plans: int) -> bool:
    """Whether another monitored rollout may start: at most ``cfg.episodes_per_plan``
    per refined plan (0: no limit), so exploration leaves the cores to the planners."""
    return cfg.episodes_per_plan <= 0 or episodes < cfg.episodes_per_plan * max(1, plans)


class ExplorationNode:
    def __init__(self, recipe, q_task, neg_buffer, weights, seed: int, run_log=None, name: str = "explore-0"):
        small_net_cpu_mode()
        self.recipe = recipe
        self.cfg = recipe.exploration
        self.domain = recipe.make_domain()
        self.vocabulary = self.domain.vocabulary
        unknown = sorted(set(self.cfg.delay_steps_by_schema) - set(self.vocabulary.schemas))
        if unknown:
            raise ValueError(f"exploration.delay_steps_by_schema names {unknown[0]!r}, not a schema of domain "
                             f"{self.domain.name!r} ({', '.join(self.vocabulary.schemas)})")
        # the steps a switch may lag, per schema index (delay_steps where not named)
        self.delays = [self.cfg.delay_steps_by_schema.get(name, self.cfg.delay_steps) for name in self.vocabulary.schemas]
        self.q_task, self.neg_buffer, self.weights = q_task, neg_buffer, weights
        self.env = self.domain.make_env(seed=seed)
        self.rng = np.random.default_rng(seed)
        self.gen = torch.Generator().manual_seed(int(seed) % (2**63))
        self.run_log = run_log
        self.name = name
        self.after = recipe.feedback.task_after
        self._policy = None
        self._version = -1
        # π_hi and π_lo for one state through the domain's fast steps, the env through its
        # advance; False: the torch modules and env.step (the reference in
        # tools/bench_exploration.py; the same rollout)
        self.fast = True
        self.stats = {"episodes": 0, "successes": 0, "negatives": 0, "requests": 0, "dropped": 0, "abandoned": 0,
                      "unsettable": 0,  # requests from states the simulator cannot be set to (Domain.can_start_from)
                      PRECONDITION: 0, PREMATURE: 0, DELAYED: 0, UNFINISHED: 0, COLLISION: 0,
                      RECOVERY: 0, STALLED: 0}

    # -- the current policy --
    def policy(self):
        """The latest published weights as a policy, or None before ``task_after`` versions."""
        version, state = self.weights.get()
        if state is None or version < self.after:
            return None
        if version != self._version:
            from tamprl.policies.kinds import build_policy

            if self._policy is None:
                self._policy = build_policy(self.recipe, self.domain)
            self._policy.load_state_dict(state)
            self._policy.eval()
            self._version = version
        return self._policy

    def step(self) -> dict:
        policy = self.policy()
        if policy is None:
            return {"waiting": 1}
        return self.explore(policy, self.domain.sample_problem(training_problem_seed(self.rng)))

    # -- algorithm 3 --
    def _sample(self, task_policy, logits, temperature: float, tried: set[str]) -> str | None:
        """A proposal drawn from softmax(logits / temperature), type first and then the
        slots of that type; proposals already tried at this state are drawn again."""
        logits = torch.as_tensor(logits)  # NumPy logits from task_numpy: one draw path for both
        for _ in range(50):
            heads = task_policy.heads(logits)
            t = int(torch.multinomial(torch.softmax(heads[0] / temperature, -1), 1, generator=self.gen))
            heads = task_policy.heads(logits, torch.tensor(t))
            params = [int(torch.multinomial(torch.softmax(h / temperature, -1), 1, generator=self.gen))
                      for h in heads[1:]]
            a = self.vocabulary.name(t, params)
            if a not in tried:
                return a
        return None

    def _pushed(self, world, resting: np.ndarray, own: int) -> bool:
        """Whether an object other than the running action's own (index ``own``) and the
        held one moved more than ``push_tolerance`` since the action started."""
        moved = np.linalg.norm(world.obj_pos - resting, axis=1) > self.cfg.push_tolerance
        moved[own] = False
        if world.held is not None:
            moved[world.held] = False
        return bool(moved.any())

    @torch.no_grad()
    def explore(self, policy, problem) -> dict:
        """One monitored rollout of ``policy`` on ``problem``: what it added."""
        env, dom, cfg, vocab = self.env, self.domain, self.cfg, self.vocabulary
        task_policy = policy.task_policy
        steps = dom.fast_steps(policy) if self.fast else None  # one state at a time: see the domain's
        started = None  # the action ``steps`` was last started for
        td = env.reset_problem(problem)
        obs_keys = dom.observation_keys
        if steps is not None:  # plain tensors, stepped by the domain's advance: TensorDicts are most of env.step's time
            td = {k: td[k] for k in obs_keys}
        negatives: list[TensorDict] = []
        requests: list[tuple[str, object]] = []
        mistakes: set[tuple[int, str, str]] = set()  # (segment, reason, action): one row each
        current: str | None = None
        segment = 0
        trusted = dom.world_from_env(env)  # the state of the last action transition
        stuck, success, abandoned, collided, stalled = 0, False, False, False, False
        path = []  # the robot's point per step, for the run log
        recent: deque = deque(maxlen=cfg.push_backup + 1)  # for a collision's request
        resting, own = None, -1  # where objects were when the running action started; its object
        poses: deque[np.ndarray] = deque(maxlen=max(cfg.stall_steps, 1))  # robot poses in the running action

        def negative(reason: str, action: str) -> None:
            if (segment, reason, action) in mistakes:
                return
            mistakes.add((segment, reason, action))
            task, params = vocab.label(action)
            negatives.append(TensorDict({
                **{k: td[k].clone() for k in obs_keys}, keys.TASK: torch.tensor(task),
                keys.TASK_PARAMS: torch.tensor(params), keys.PLAN_ID: torch.tensor(-1),
                "negative": torch.tensor(True),
            }, batch_size=[]))
            self.stats[reason] += 1

        def request(reason: str, world, outranks: bool = False) -> None:
            """Keep a request (one per reason, ``requests_per_episode`` at most); one that
            ``outranks`` takes the last place when they are all taken."""
            if any(r == reason for r, _ in requests):
                return
            if not dom.can_start_from(world):  # a motion node could not start there: keep the slot
                self.stats["unsettable"] += 1
                return
            if len(requests) < cfg.requests_per_episode:
                requests.append((reason, world.copy()))
            elif outranks and requests:
                requests[-1] = (reason, world.copy())

        for _ in range(env.max_steps):
            world = dom.world_from_env(env)
            path.append(dom.robot_point(td[keys.OBSERVATION].numpy()).copy())
            recent.append(world)
            if cfg.push_tolerance > 0 and current is not None and self._pushed(world, resting, own):
                request(COLLISION, recent[0])
                self.stats[COLLISION] += 1
                if cfg.push_recovery:
                    request(RECOVERY, world)
                    self.stats[RECOVERY] += 1
                collided = True
                if cfg.push_ends_rollout:
                    break
                resting = world.obj_pos.copy()  # the next push counts from where things lie now
            if steps is not None:
                inputs = {k: v.numpy() for k, v in td.items()}
                logits = steps.logits(inputs)
                task, params = steps.choose(inputs, logits)
            else:
                logits = task_policy.logits(td)
                task, params = task_policy.choose(td, logits)
            proposal = vocab.name(int(task), [int(p) for p in params])
            done = current is None or dom.postconditions_hold(world, current)
            watch_stall = cfg.stall_steps > 0
            if watch_stall:
                poses.append(world.robot)  # World.from_sim builds fresh arrays each step
            full = watch_stall and len(poses) == cfg.stall_steps
            if full and not done and dom.travel(np.asarray(poses)) < cfg.stall_distance:
                request(STALLED, world, outranks=True)  # the state π_lo cannot leave: the one to relabel
                self.stats[STALLED] += 1
                stalled = True
                break
            if proposal != current and done:
                trusted = world
                valid = dom.preconditions_hold(world, proposal)
                if not valid:
                    request(PRECONDITION, world)
                temperature, tried = cfg.temperature, {proposal}
                while not valid:
                    negative(PRECONDITION, proposal)
                    if len(tried) > cfg.max_candidates:
                        break
                    temperature *= cfg.eta
                    proposal = self._sample(task_policy, logits, temperature, tried)
                    if proposal is None:
                        break
                    tried.add(proposal)
                    valid = dom.preconditions_hold(world, proposal)
                if not valid:
                    abandoned = True  # no valid action found: start over
                    break
                current, segment, stuck = proposal, segment + 1, 0
                poses.clear()
                resting, own = world.obj_pos.copy(), vocab.label(current)[1][vocab.object_slot]
            elif proposal != current and not done:
                request(PREMATURE, trusted)
                negative(PREMATURE, proposal)
            elif proposal == current and done:
                stuck += 1
                if stuck > self.delays[vocab.label(current)[0]]:  # within the delay the expert would still be in it
                    negative(DELAYED, current)
                    request(DELAYED, world)
                if stuck >= cfg.stuck_steps:
                    break
            task, params = vocab.label(current)
            if steps is not None:  # π_lo through the attention, for ``current``
                if started != current:  # the action and the goal are fixed until ``current`` changes
                    steps.start(task, params, inputs)
                    started = current
                action = steps.controls(inputs).astype(np.float32)
                arrays, success, _ = dom.advance(env, action)
                td = {k: torch.from_numpy(v) for k, v in arrays.items()}
            else:
                td.set(keys.TASK, torch.tensor(task))
                td.set(keys.TASK_PARAMS, torch.tensor(params))
                td = policy.motion_policy(policy.attention(td))
                td = env.step(td)["next"]
                success = bool(td[keys.SUCCESS])
            if success:
                break
        if not success and not stalled and not (collided and cfg.push_ends_rollout):
            request(UNFINISHED, trusted)
            if not abandoned:
                self.stats[UNFINISHED] += 1
        pushed = 0
        if self.q_task.size() >= cfg.max_queue:
            self.stats["dropped"] += len(requests)
            requests = []  # the planners are behind: keep the negatives, skip the requests
        for reason, world in requests:
            sub = dom.subproblem(problem, world)
            pushed += bool(self.q_task.push(0, TaskRequest(sub, world.copy(), origin="explore", reason=reason)))
        if negatives:
            self.neg_buffer.extend(torch.stack(negatives))
        self.stats["episodes"] += 1
        self.stats["successes"] += success
        self.stats["abandoned"] += abandoned
        self.stats["negatives"] += len(negatives)
        self.stats["requests"] += pushed
        if self.run_log is not None:
            self.run_log.log_rollout(self.name, problem.seed, success, len(path), np.array(path), self._version)
        return {"explored": 1, "success": int(success), "negatives": len(negatives), "requests": pushed,
                "abandoned": int(abandoned)}
