"""Expert supervision through TorchRL collectors, in this process and in workers."""

import pytest
import torch

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.data.collection import SupervisionCollector
from tamprl.domains.pickplace2d.config import PickPlace2DConfig

OBS_KEYS = (keys.OBSERVATION, keys.LIDAR, keys.GOAL)  # the 2D domain's observation_keys


def _collect(workers: int, episodes: int = 3, seed: int = 4):
    task, motion = B.make_buffer(20_000), B.make_buffer(20_000)
    with SupervisionCollector("pickplace2d", PickPlace2DConfig(objects=1), seed=seed, workers=workers) as c:
        first = c.collect(episodes, task, motion, progress=False)
        second = c.collect(1, task, motion, progress=False)  # the collector lives across calls
    return first, second, task, motion


@pytest.mark.slow
def test_multiprocess_collection_fills_both_buffers():
    first, second, task, motion = _collect(workers=2)
    assert first.episodes >= 3 and second.episodes >= 1
    assert first.plans >= first.episodes and first.expert_failures == 0
    assert len(task) == len(motion) == first.kept + second.kept
    rows = motion[: len(motion)]
    # grasp and transfer (one object: the episode succeeds as the transfer ends on the target)
    assert set(rows[keys.TASK].unique().tolist()) == {0, 1}
    assert rows[keys.ACTION].abs().max() <= 1
    # two workers ran two different problem streams
    goals = {tuple(g.tolist()) for g in task[: len(task)][keys.GOAL]}
    assert len(goals) >= 2


def test_collection_is_seeded():
    a = _collect(workers=1, episodes=2)[3]
    b = _collect(workers=1, episodes=2)[3]
    assert len(a) == len(b) and torch.equal(a[: len(a)][keys.ACTION], b[: len(b)][keys.ACTION])


def test_expert_episode_gives_the_rows_env_rollout_gives():
    """The motion node's NumPy episode loop against ``env.rollout`` with the same expert:
    the same supervision rows, bit for bit, and the same noise stream after."""
    import numpy as np

    from conftest import domain_2d

    from tamprl.domains.pickplace2d.env import PickPlace2DEnv
    from tamprl.domains.pickplace2d.expert_episode import expert_episode
    from tamprl.domains.pickplace2d.world import sample_problem
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    for n, seed, follow in ((2, 3, True), (5, 11, True), (2, 8, False)):
        solver = make_solver(domain_2d(objects=n))
        problem = sample_problem(n, seed)
        refined = solver.solve(problem, seed=seed).steps if follow else None
        rows, rngs, qpos = [], [], []
        for fast in (False, True):
            env = PickPlace2DEnv(n, seed=seed)
            expert = ExpertPolicy(solver, action_noise=0.2, seed=seed)
            if follow:
                expert.follow(refined)
            if fast:
                roll = expert_episode(env, expert, problem)
            else:
                roll = env.rollout(env.max_steps, expert, tensordict=env.reset_problem(problem), auto_reset=False,
                                   break_when_any_done=True)
            rows.append(B.supervision(roll, OBS_KEYS))
            rngs.append(expert._rng.bit_generator.state["state"])
            qpos.append(env.sim.data.qpos.copy())
        (task_a, motion_a), (task_b, motion_b) = rows
        assert len(task_a) > 20 and len(task_a) == len(task_b)
        for a, b in ((task_a, task_b), (motion_a, motion_b)):
            assert set(a.keys(True, True)) == set(b.keys(True, True))
            for k in a.keys(True, True):
                assert a[k].dtype == b[k].dtype and torch.equal(a[k], b[k]), (n, seed, k)
        assert rngs[0] == rngs[1] and np.array_equal(qpos[0], qpos[1])


def test_noisy_expert_switches_to_place_where_the_monitor_does():
    """Under DART noise the expert's transfer ends where the exploration monitor's
    postcondition (``postconditions_hold``: the carried object within TRANSFER_DONE_TOL
    of the target) holds: the tracked path's end alone left many objects further off,
    so the expert labelled "place" where the monitor called it premature."""
    import numpy as np

    from conftest import domain_2d

    from tamprl.domains.pickplace2d import features
    from tamprl.domains.pickplace2d.env import PickPlace2DEnv, decode_world
    from tamprl.domains.pickplace2d.expert_episode import expert_episode
    from tamprl.domains.pickplace2d.world import sample_problem
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.run import make_solver

    n = 5
    monitor = domain_2d(objects=n, clearance=0.2)
    solver = make_solver(monitor)
    expert = ExpertPolicy(solver, action_noise=0.2, seed=0)
    env = PickPlace2DEnv(n, seed=0)
    transfer, place = features.SCHEMA_INDEX["transfer"], features.SCHEMA_INDEX["place-and-retreat"]
    judged = []
    for seed in (3000, 3001):
        task, _ = B.supervision(expert_episode(env, expert, sample_problem(n, seed)), OBS_KEYS)
        schema = task[keys.TASK].reshape(-1).numpy()
        params = task[keys.TASK_PARAMS].reshape(len(schema), -1).numpy()
        for i in np.where((schema[1:] == place) & (schema[:-1] == transfer))[0] + 1:
            world = decode_world(task[keys.OBSERVATION][i].numpy(), n, task[keys.GOAL][i].numpy())
            if world.held == params[i][0]:  # still held: the transfer carried it here
                judged.append(monitor.postconditions_hold(world, features.action_name(transfer, params[i])))
    assert len(judged) >= 6
    assert all(judged), judged


def test_learner_leads_then_the_expert_plans_from_where_it_left_the_robot(tmp_path):
    """DAgger with a takeover: the learner's steps give the learner's actions and no
    supervision; the expert's first plan comes at the handoff, from that state, and its
    rows are kept."""
    import shutil

    import numpy as np

    from conftest import domain_2d

    from tamprl.domains.pickplace2d.env import PickPlace2DEnv
    from tamprl.domains.pickplace2d.world import sample_problem
    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.handoff import LEARNER_FILE, LearnerLead
    from tamprl.tamp.run import make_solver
    from tamprl.training.checkpoints import load_policy

    shipped = "assets/checkpoints/pickplace2d/1obj.pt"
    shutil.copy(shipped, tmp_path / LEARNER_FILE)
    learner, _ = load_policy(shipped)
    solver = make_solver(domain_2d(objects=1))
    led_rows, kept_rows = 0, 0
    for seed in (3, 5):
        env = PickPlace2DEnv(1, seed=seed)
        expert = ExpertPolicy(solver, seed=seed)
        lead = LearnerLead(expert, tmp_path / LEARNER_FILE, share=1.0, max_steps=12, seed=seed)
        roll = env.rollout(env.max_steps, lead, tensordict=env.reset_problem(sample_problem(1, seed)),
                           auto_reset=False, break_when_any_done=True)
        ok = roll[keys.EXPERT_OK].numpy()
        k = int(np.argmax(ok))  # the handoff
        assert 1 <= k <= 12 and not ok[:k].any() and ok[k:].mean() > 0.9
        assert expert.plans >= 1 and (roll[keys.PLAN_ID][:k] == -1).all() and (roll[keys.PLAN_ID][k:] >= 0).all()
        with torch.no_grad():
            mine = learner(roll[:k].select(*learner.in_keys, strict=False).clone())[keys.ACTION]
        assert torch.allclose(roll[keys.ACTION][:k], mine, atol=1e-6)
        task, _ = B.supervision(roll, OBS_KEYS)
        assert len(task) == int(ok.sum())  # only the expert's rows reach the buffers
        assert roll[keys.AFTER_LEARNER].all()
        led_rows += k
        kept_rows += len(task)
    assert lead.led_steps == k and led_rows > 0 and kept_rows > 0


def test_a_collector_puts_learner_started_episodes_in_the_exploration_buffers(tmp_path):
    import shutil

    from tamprl.tamp.handoff import LEARNER_FILE

    bufs = [B.make_buffer(20_000) for _ in range(4)]
    config = PickPlace2DConfig(objects=1)
    with SupervisionCollector("pickplace2d", config, seed=4, run_dir=tmp_path, learner_lead=(1.0, 10)) as c:
        first = c.collect(1, *bufs[:2], progress=False, explore_buffers=tuple(bufs[2:]))
        assert first.after_learner == 0 and len(bufs[0]) == first.kept > 0  # no learner file yet: the expert's
        shutil.copy("assets/checkpoints/pickplace2d/1obj.pt", tmp_path / LEARNER_FILE)
        second = c.collect(2, *bufs[:2], progress=False, explore_buffers=tuple(bufs[2:]))
    # an episode under way when the file came stays the expert's; the later ones the learner starts
    assert len(bufs[2]) == len(bufs[3]) == second.after_learner > 0
    assert len(bufs[0]) == len(bufs[1]) == first.kept + second.kept - second.after_learner
    assert second.plans >= second.episodes


def test_learner_lead_is_refused_out_of_range():
    from conftest import domain_2d

    from tamprl.tamp.expert import ExpertPolicy
    from tamprl.tamp.handoff import LearnerLead
    from tamprl.tamp.run import make_solver

    expert = ExpertPolicy(make_solver(domain_2d(objects=1)))
    with pytest.raises(ValueError, match="policy_lead must be in"):
        LearnerLead(expert, "nowhere.pt", share=1.5, max_steps=10)
    with pytest.raises(ValueError, match="policy_lead_steps"):
        LearnerLead(expert, "nowhere.pt", share=0.5, max_steps=0)
