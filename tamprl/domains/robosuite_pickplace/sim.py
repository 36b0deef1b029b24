"""robosuite 1.5.2 PickPlace as a simulator for tamprl: scene construction, a joint-velocity
action that tracks, and state read/write helpers.

Everything here works on a *plain* robosuite env: ``make_robosuite_env`` is just
``robosuite.make(**env_kwargs(...))`` followed by ``reset_scene``, so a user holding only
robosuite can rebuild the same env from ``env_kwargs`` (plain data) and drive it with
``JointVelocityAction`` (or the three lines of arithmetic in its ``__call__``).

Control (measured by ``tools/bench_joint_tracking.py``)
-------------------------------------------------------
robosuite 1.5.2's ``JOINT_VELOCITY`` controller raises at construction and its default
``JOINT_POSITION`` (kp 50, delta input, +-0.05 rad per step) lags badly. We use robosuite's
own ``JOINT_POSITION`` part controller with:

* ``input_type="absolute"``: the action is the joint-position goal itself (rad), so the
  adapter keeps the commanded reference ``q_ref`` (the integral of the commanded
  velocities) and tracking error never accumulates as drift. ``input_min``/``input_max``
  are set to Sawyer's joint limits so robosuite's ``action_spec`` is the real range
  (robosuite does not clip absolute goals; the adapter clips to the limits).
* ``kp = KP`` with ``damping_ratio = 1`` (kd = 2 sqrt(kp)). robosuite's JOINT_POSITION
  multiplies the PD term by the joint-space mass matrix and adds ``qfrc_bias``, so each
  joint behaves like ``qdd = kp (goal - q) - kd qd`` until the torque limits (80/80/40/40/
  9/9/9 Nm) bind. See ``KP`` for the value and why (the authors' 6500-12000 saturate here).
* ``interpolation=None``: robosuite's LinearInterpolator always steps from its start point
  with ``(goal - start) / (N - step)`` (fractions 1/N, 1/(N-1), ..., 1), a back-loaded
  ramp, so it is not used.
* ``control_freq = CONTROL_FREQ`` (see its comment).

The goal held during a control step of length T is placed ahead of the reference:
``goal = q_ref + v (T/2 + kd/kp)``, then ``q_ref += v T``. The PD law in steady state lags
a ramp by ``(kd/kp) v``, and a goal held for a step lags its own mid-step by T/2; this lead
makes the time-averaged tracking error zero for constant v (the residual is the within-step
ripple, measured in the benchmark). At kp 1000 / 20 Hz the lead cuts the error of a 0.5 rad/s
sine on all joints from 0.021 to 0.004 rad (goal = next reference instead).

Two defects of the shipped model (robosuite 1.5.2 + MuJoCo 3.9), fixed by ``fix_model``
-------------------------------------------------------------------------------------
1. Joint 0 is held by a spurious contact.
Sawyer's ``robot0_link0_collision`` (body ``right_l0``, the one joint 0 turns) rests on
``robot0_base_col`` (``right_arm_base_link``, welded to the world, so MuJoCo's parent filter
does not apply). The contact's friction holds joint 0 against its full 80 Nm: with the
shipped model, 0.5 rad/s on joint 0 for 1 s moves it 0.0004 rad under any controller
(robosuite's default OSC_POSE too: it reaches sideways with joints 2 and 6 instead).
``free_joint0(env)`` edits the loaded ``mjModel`` (no installed file is touched): the base
geom gets collision bit 2 only, and the arm links l1-l6 and the gripper geoms add bit 2 to
their affinity, so the base no longer touches the joint-0 bodies (link0, head, screen) but
still collides with the rest of the arm. ``reset_scene`` applies it after every reset
(idempotent; a ``hard_reset=True`` reset rebuilds the model, so it must be reapplied).

2. Air drag on bogus inertia boxes. robosuite's base model sets ``density=1.2`` (air), and
MuJoCo's inertia-box fluid model sizes each body's box from its mass and inertia. The Sawyer
finger bodies (mass 0.01-0.02 kg, inertia 0.01) get 1.7-2.45 m boxes, so swinging the wrist
at 0.5 rad/s costs ~20 Nm of drag on joint 5 (limit 9 Nm): all seven joints on a 0.5 rad/s
sine lost 0.32 rad on joint 5. ``fix_model`` sets ``opt.density = 0`` (air drag on the real
objects is negligible anyway).

``reset_scene`` applies both; a plain robosuite env must go through ``reset_scene`` (or
``fix_model``) to behave like ours. Without them the chosen controller tracks 0.40 rad off
(sine, 0.5 rad/s) instead of 0.004.

Seeding
-------
robosuite 1.5.2 envs own ``env.rng = np.random.default_rng(seed)`` and PickPlace hands that
same Generator to every placement sampler (and to ``robot.reset`` for the initialisation
noise); nothing touches the global ``np.random``. ``reset_scene(env, objects, seed)``
replaces the Generator on the env *and* on each sampler (with ``hard_reset=False`` the
samplers built at construction are kept), then resets. So the scene is a function of the
seed alone, whatever the env did before; it does not depend on how many resets came
earlier. (robosuite's constructor already draws one placement from ``seed`` in
``__init__``; reseeding before each reset is what makes a fresh env and a reused one agree.)

Object sets
-----------
``single_object_mode=2`` with ``object_type`` for one object: robosuite itself moves the
other three to (10, 10, 10) after sampling (``env.clear_objects``), where they fall onto the
floor plane far from the robot. robosuite's PickPlace always builds all four objects and has
no two-object mode, so for ``cereal,milk`` we use ``single_object_mode=0`` and, after each
reset, clear bread and can with robosuite's own ``clear_objects`` - exactly the mechanism of
its single-object modes. The placements of cereal and milk are therefore drawn from the
four-object sampler (collision-free with the cleared objects' sampled spots too), and
robosuite's ``_check_success()`` (which in mode 0 demands all four) is replaced by
``robosuite_success`` = robosuite's own per-object bin test (``env.objects_in_bins``, updated
by ``_check_success``) over the active objects only.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from tamprl.domains.robosuite_pickplace.config import OBJECTS, ROBOTS
from tamprl.domains.robosuite_pickplace.config import parse_objects as _parse

OBJECT_NAMES = OBJECTS  # robosuite's object_to_id order


# Chosen by tools/bench_joint_tracking.py (2.5 s sine / piecewise-constant joint-velocity
# profiles on all 7 joints, 2-core machine under load; details in the module doc):
# * robosuite's JOINT_POSITION is mass-matrix scaled, so kp is an acceleration gain
#   (rad/s^2 per rad): tau = M (kp e - kd qd) + qfrc_bias, clipped per joint to 80/80/40/40/
#   9/9/9 Nm. The authors' kp 6500-12000 makes every per-step goal jump demand hundreds of
#   rad/s^2; the wrist (9 Nm, armature ~1) saturates and the clipped M-coupled torques
#   disturb the other joints. At 20 Hz kp 1000-3000 tracks best (sine at 1 rad/s: max
#   0.016-0.017 rad, velocity RMS 0.039-0.052 rad/s) and kp 6500/10000 worse (0.017/0.019
#   rad, 0.063/0.067 rad/s); robosuite's default (kp 50, delta +-0.05 rad/step) lags 0.68
#   rad. kp 1000 (omega 32 rad/s) has the lowest velocity error and is the gentlest in
#   contact (grasp, place); damping ratio 1 (critically damped, kd = 2 sqrt(kp)).
KP = 1000.0
DAMPING_RATIO = 1.0
# 20 Hz is robosuite's default and matches the authors' 300-step horizon (15 s for a
# four-object plan): 25 physics substeps (2 ms) per control step, ~220-350 env steps/s here.
# 50 Hz tracks ~3x tighter (sine at 1 rad/s: 0.0055 rad max with kp 3000-10000) at ~2.3x
# the steps/s but 2.5x as many policy decisions per second of motion; pass control_freq=50
# to env_kwargs/JointVelocityAction for that.
CONTROL_FREQ = 20
HORIZON = 1000

# Sawyer joint limits (rad) from robosuite's sawyer/robot.xml, and the manufacturer's joint
# velocity limits (rad/s).
SAWYER_Q_LOW = np.array([-3.0503, -3.8095, -3.0426, -3.0439, -2.9761, -2.9761, -4.7124])
SAWYER_Q_HIGH = np.array([3.0503, 2.2736, 3.0426, 3.0439, 2.9761, 2.9761, 4.7124])
SAWYER_V_MAX = np.array([1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545])

GRIP_SITE = "gripper0_right_grip_site"
OPEN, CLOSE = -1.0, 1.0
# Control steps a reset scene settles for (0.75 s at 20 Hz; see reset_scene).
SETTLE_STEPS = 15


def parse_objects(objects: str | Sequence[str]) -> list[str]:
    """'can' | 'cereal,milk' | 'all' | ['cereal', 'milk'] -> the objects in robosuite's
    order (ValueError naming an unknown or repeated one)."""
    return list(_parse(objects if isinstance(objects, str) else ",".join(objects)))


def controller_config(kp: float = KP, damping_ratio: float = DAMPING_RATIO) -> dict:
    """robosuite composite controller config: BASIC with an absolute high-gain JOINT_POSITION arm."""
    return {
        "type": "BASIC",
        "body_parts": {
            "right": {
                "type": "JOINT_POSITION",
                "input_type": "absolute",
                "input_max": SAWYER_Q_HIGH.tolist(),
                "input_min": SAWYER_Q_LOW.tolist(),
                "output_max": 0.05,  # unused with absolute input
                "output_min": -0.05,
                "kp": float(kp),
                "damping_ratio": float(damping_ratio),
                "impedance_mode": "fixed",
                "kp_limits": [0, 20000],
                "damping_ratio_limits": [0, 10],
                "qpos_limits": None,
                "interpolation": None,
                "ramp_ratio": 1.0,
                "gripper": {"type": "GRIP"},
            }
        },
    }


def env_kwargs(
    objects: str | Sequence[str],
    robot: str = "Sawyer",
    horizon: int = HORIZON,
    control_freq: int = CONTROL_FREQ,
    camera: str | None = None,
    render_size: int | None = None,
    seed: int | None = None,
    kp: float = KP,
    damping_ratio: float = DAMPING_RATIO,
) -> dict:
    """Plain-data kwargs for ``robosuite.make``; ``reset_scene`` then sets the seeded scene.

    ``camera`` (e.g. "frontview") turns on the offscreen renderer and camera observations at
    ``render_size`` (default 128) pixels.
    """
    if robot not in ROBOTS:
        raise ValueError(f"unsupported robot {robot!r}; supported: {list(ROBOTS)}")
    names = parse_objects(objects)
    kw: dict = {
        "env_name": "PickPlace",
        "robots": robot,
        "controller_configs": controller_config(kp, damping_ratio),
        "control_freq": int(control_freq),
        "horizon": int(horizon),
        "ignore_done": True,
        "hard_reset": False,  # the model never changes between resets; 3-7 ms vs 140-270 ms
        "reward_shaping": False,
        "use_object_obs": True,
        "has_renderer": False,
        "seed": seed,
    }
    if len(names) == 1:
        kw.update(single_object_mode=2, object_type=names[0])
    else:
        kw.update(single_object_mode=0)
    if camera is None:
        kw.update(use_camera_obs=False, has_offscreen_renderer=False)
    else:
        size = int(render_size or 128)
        kw.update(
            use_camera_obs=True,
            has_offscreen_renderer=True,
            camera_names=camera,
            camera_heights=size,
            camera_widths=size,
        )
    return kw


def active_objects(env) -> list[str]:
    """The object names (lower case) that are in the scene, in robosuite's order."""
    names = getattr(env, "_tamprl_objects", None)
    if names is not None:
        return list(names)
    if env.single_object_mode == 2:
        return [OBJECT_NAMES[env.object_id]]
    return list(OBJECT_NAMES)


_J0_BODIES = ("right_l0", "head", "screen")  # bodies turned by joint 0 (robosuite names, after the prefix)


def fix_model(env) -> None:
    """The two runtime edits of robosuite's loaded mjModel that make the arm track (module doc):
    ``free_joint0`` and no air (``opt.density = 0``). Idempotent."""
    free_joint0(env)
    env.sim.model._model.opt.density = 0.0


def free_joint0(env) -> None:
    """Stop Sawyer's base geom from touching the bodies joint 0 turns (see module doc)."""
    import mujoco

    m = env.sim.model._model
    pf = env.robots[0].robot_model.naming_prefix
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, pf + "base_col")
    if base < 0:
        raise ValueError(f"no geom {pf}base_col: free_joint0 supports Sawyer only")
    j0_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, pf + b) for b in _J0_BODIES}
    m.geom_contype[base] = 2
    m.geom_conaffinity[base] = 2
    for g in range(m.ngeom):
        if g == base or m.geom_bodyid[g] in j0_bodies:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith((pf, "gripper0_")) and (m.geom_contype[g] or m.geom_conaffinity[g]):
            m.geom_conaffinity[g] |= 2


def reset_scene(env, objects: str | Sequence[str], seed: int) -> dict:
    """Reseed robosuite's own placement sampler from ``seed``, reset, clear unused objects.

    Works on any env built from ``env_kwargs(objects, ...)`` (also applies ``fix_model``).
    Returns the observation.
    """
    names = parse_objects(objects)
    rng = np.random.default_rng(int(seed))
    env.rng = rng
    for s in env.placement_initializer.samplers.values():
        s.rng = rng
    obs = after_reset(env, names, env.reset())
    # Let the scene settle, the arm held still and the gripper opening (robosuite resets
    # its command to half-closed): the sampler drops objects from a few mm up, and boxes
    # turned at random can overlap (its test uses a radius smaller than their
    # half-diagonal), so the first steps push them centimetres apart. Planning from the
    # settled state, not the sampled one.
    hold = JointVelocityAction.for_env(env)
    for _ in range(SETTLE_STEPS):
        obs, _, _, _ = env.step(hold(np.zeros(7), OPEN))
    return obs


def after_reset(env, names: Sequence[str], obs: dict) -> dict:
    """What follows every reset: ``fix_model`` (a hard reset rebuilds the model; no physics
    step in between) and, for a two- or three-object set, robosuite's ``clear_objects`` on
    the others. Returns the observation."""
    fix_model(env)
    extra = [n for n in OBJECT_NAMES if n not in names]
    if env.single_object_mode == 0 and extra:
        env.clear_objects([n.capitalize() for n in extra])
        env.sim.forward()
        obs = env._get_observations(force_update=True)
    env._tamprl_objects = [n for n in OBJECT_NAMES if n in names]
    return obs


def make_robosuite_env(
    objects: str | Sequence[str],
    seed: int,
    robot: str = "Sawyer",
    render_size: int | None = None,
    camera: str = "frontview",
    **kwargs,
):
    """A robosuite PickPlace env with the scene of ``seed`` (``render_size`` turns on ``camera``)."""
    import robosuite

    kw = env_kwargs(objects, robot=robot, camera=camera if render_size else None, render_size=render_size, seed=seed, **kwargs)
    env = robosuite.make(**kw)
    reset_scene(env, objects, seed)
    return env


class JointVelocityAction:
    """(7 joint velocities rad/s, gripper -1 open / +1 close) -> robosuite action (8,).

    Keeps the commanded joint reference ``q_ref`` (the integral of the commanded
    velocities, clipped to the joint limits), so the goal does not drift with the tracking
    error. Call ``reset(q)`` with the arm's joint positions after every env reset or after
    setting joints directly.
    """

    def __init__(
        self,
        control_freq: int = CONTROL_FREQ,
        kp: float = KP,
        damping_ratio: float = DAMPING_RATIO,
        q_low: np.ndarray = SAWYER_Q_LOW,
        q_high: np.ndarray = SAWYER_Q_HIGH,
        v_max: np.ndarray | None = SAWYER_V_MAX,
    ):
        self.dt = 1.0 / float(control_freq)
        kd_over_kp = 2.0 * float(damping_ratio) / np.sqrt(float(kp))
        self.lead = 0.5 * self.dt + kd_over_kp  # seconds of velocity added to the goal
        self.q_low = np.asarray(q_low, dtype=float)
        self.q_high = np.asarray(q_high, dtype=float)
        self.v_max = None if v_max is None else np.asarray(v_max, dtype=float)
        self.q_ref: np.ndarray | None = None

    @classmethod
    def for_env(cls, env) -> "JointVelocityAction":
        """The adapter matching an env's controller (kp, damping) and control frequency."""
        ctrl = env.robots[0].part_controllers["right"]
        kp = float(np.mean(ctrl.kp))
        zeta = float(np.mean(ctrl.kd / (2.0 * np.sqrt(ctrl.kp))))
        a = cls(control_freq=env.control_freq, kp=kp, damping_ratio=zeta)
        a.reset(arm_q(env))
        return a

    def reset(self, q: np.ndarray) -> None:
        self.q_ref = np.array(q, dtype=float)

    def __call__(self, v: np.ndarray, gripper: float) -> np.ndarray:
        if self.q_ref is None:
            raise RuntimeError("JointVelocityAction.reset(q) first")
        v = np.asarray(v, dtype=float)
        if self.v_max is not None:
            v = np.clip(v, -self.v_max, self.v_max)
        goal = np.clip(self.q_ref + self.lead * v, self.q_low, self.q_high)
        self.q_ref = np.clip(self.q_ref + self.dt * v, self.q_low, self.q_high)
        g = CLOSE if gripper > 0 else OPEN
        return np.concatenate([goal, [g]])


# ---------------------------------------------------------------- state access


def mj_model(env):
    """The raw ``mujoco.MjModel``."""
    return env.sim.model._model


def mj_data(env):
    """The raw ``mujoco.MjData``."""
    return env.sim.data._data


def _robot(env):
    return env.robots[0]


def arm_q(env) -> np.ndarray:
    return np.array(env.sim.data.qpos[_robot(env)._ref_joint_pos_indexes])


def arm_qvel(env) -> np.ndarray:
    return np.array(env.sim.data.qvel[_robot(env)._ref_joint_vel_indexes])


def gripper_q(env) -> np.ndarray:
    return np.array(env.sim.data.qpos[_robot(env)._ref_gripper_joint_pos_indexes["right"]])


def eef_pose(env) -> tuple[np.ndarray, np.ndarray]:
    """Grip-site position and rotation matrix (3x3) in the world frame."""
    sid = env.sim.model.site_name2id(GRIP_SITE)
    return np.array(env.sim.data.site_xpos[sid]), np.array(env.sim.data.site_xmat[sid]).reshape(3, 3)


def _obj(env, name: str):
    name = name.lower()
    for o in env.objects:
        if o.name.lower() == name:
            return o
    raise KeyError(f"no object {name!r}; objects: {[o.name.lower() for o in env.objects]}")


def object_pose(env, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Object body position and quaternion (w, x, y, z: MuJoCo's order) in the world frame."""
    bid = env.obj_body_id[_obj(env, name).name]
    return np.array(env.sim.data.body_xpos[bid]), np.array(env.sim.data.body_xquat[bid])


def object_poses(env, names: Sequence[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {n: object_pose(env, n) for n in (active_objects(env) if names is None else names)}


def set_arm_q(env, q: np.ndarray, adapter: JointVelocityAction | None = None) -> None:
    """Set the arm joints (zero velocity), reset the controller goal (and ``adapter``), forward."""
    r = _robot(env)
    r.set_robot_joint_positions(np.asarray(q, dtype=float))
    env.sim.data.qvel[r._ref_joint_vel_indexes] = 0.0
    env.sim.forward()
    r.composite_controller.update_state()
    r.part_controllers["right"].update(force=True)
    r.part_controllers["right"].reset_goal()
    if adapter is not None:
        adapter.reset(arm_q(env))


def set_object_pose(env, name: str, pos: np.ndarray, quat_wxyz: np.ndarray | None = None) -> None:
    """Place an object's free joint (zero velocity) and forward the kinematics."""
    obj = _obj(env, name)
    if quat_wxyz is None:
        quat_wxyz = object_pose(env, name)[1]
    jn = obj.joints[0]
    env.sim.data.set_joint_qpos(jn, np.concatenate([np.asarray(pos, float), np.asarray(quat_wxyz, float)]))
    env.sim.data.set_joint_qvel(jn, np.zeros(6))
    env.sim.forward()


# ---------------------------------------------------------------- targets and success


def object_target(env, name: str) -> np.ndarray:
    """Where ``name`` should end: robosuite's visual marker for it, which its placement
    sampler puts at the centre of the object's bin2 compartment, at the height the object
    body has when resting there (same z offset as in bin1)."""
    bid = env.obj_body_id["Visual" + _obj(env, name).name]
    return np.array(env.sim.model.body_pos[bid])


def object_targets(env) -> dict[str, np.ndarray]:
    return {n: object_target(env, n) for n in active_objects(env)}


def robosuite_success(env) -> bool:
    """robosuite's own bin test (``_check_success``) over the objects in the scene."""
    env._check_success()  # updates env.objects_in_bins
    return bool(all(env.objects_in_bins[OBJECT_NAMES.index(n)] for n in active_objects(env)))


def within_12cm(env, tol: float = 0.12) -> bool:
    """The authors' test: every object within ``tol`` m of its target on each axis."""
    return bool(all(np.all(np.abs(object_pose(env, n)[0] - object_target(env, n)) <= tol) for n in active_objects(env)))
