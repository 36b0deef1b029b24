"""Benchmark the NumPy arm geometry (tamprl/domains/robosuite_pickplace) against MuJoCo
called per sample, on robosuite's PickPlace Sawyer.

Two rows kinds, each the median over repeats of one evaluation:
- FK + Jacobian of the grip site (position, rotation, jacp, jacr) for S samples:
  ``ArmKinematics.jacobians`` against a loop of ``mj_kinematics`` + ``mj_comPos`` +
  ``mj_jacSite`` per sample (the reference; ratio = reference / NumPy);
- the collision sweep of a 30-step trajectory over (robot geom, bin geom) pairs, every
  pair and the broad phase's (``prune_pairs``, margin 0.1 m): ``CollisionModel.distances``
  (values and (30, m, 7) Jacobian) against, per step, ``mj_kinematics`` + ``mj_comPos``
  and per pair ``mj_geomDistance`` + ``mj_jac`` at the witness point.

    python tools/bench_robosuite_geometry.py --repeats 7
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

GRIP = "gripper0_right_grip_site"


def _median_ms(fn, repeats: int, inner: int) -> float:
    fn()  # warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return 1000 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", default="30,120,480")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import logging

    logging.disable(logging.WARNING)
    import mujoco
    import robosuite

    from tamprl.domains.robosuite_pickplace import collision as C
    from tamprl.domains.robosuite_pickplace.kinematics import ArmKinematics

    env = robosuite.make("PickPlace", robots="Sawyer", single_object_mode=2, object_type="can",
                         has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    env.reset()
    m, d = env.sim.model._model, env.sim.data._data
    fixed = d.qpos.copy()
    kin = ArmKinematics(m, [GRIP], fixed_qpos=fixed)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRIP)
    rng = np.random.default_rng(0)
    lo, hi = m.jnt_range[:7].T
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))

    rows = []
    for S in [int(x) for x in args.samples.split(",")]:
        q = rng.uniform(lo, hi, (S, 7))

        def reference():
            for s in range(S):
                d.qpos[:7] = q[s]
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                mujoco.mj_jacSite(m, d, jp, jr, sid)

        inner = max(1, 2000 // S)
        ref, new = _median_ms(reference, args.repeats, inner), _median_ms(lambda: kin.jacobians(q), args.repeats, inner)
        rows.append({"what": f"FK+Jacobian grip site, S={S}", "pairs": "", "ms_mujoco": ref, "ms_numpy": new})

    bins = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name in ("bin1", "bin2")
            and (m.geom_contype[g] or m.geom_conaffinity[g])]
    cm = C.CollisionModel.for_robot(kin, C.boxes_from_geoms(m, d, bins))
    geom_of = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in cm.spheres.groups]
    body_of = [int(m.geom_bodyid[g]) for g in geom_of]
    # a reach from the start pose down over bin1 (the robot's own choice of pose, deterministic)
    start = np.array(env.robots[0].init_qpos, dtype=np.float64)[:7]
    goal = start + np.array([-0.3, 0.5, 0.0, -0.6, 0.0, 0.6, 0.0])
    traj = np.linspace(start, goal, args.steps)
    fromto = np.zeros(6)
    for label, pairs in (("all", cm.all_pairs()), ("pruned 0.1 m", cm.prune_pairs(traj, 0.1))):

        def reference(pairs=pairs):
            for t in range(len(traj)):
                d.qpos[:7] = traj[t]
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                for g, b in pairs:
                    mujoco.mj_geomDistance(m, d, geom_of[g], bins[b], 0.3, fromto)
                    mujoco.mj_jac(m, d, jp, None, fromto[:3], body_of[g])

        inner = 5
        ref = _median_ms(reference, args.repeats, inner)
        new = _median_ms(lambda pairs=pairs: cm.distances(traj, pairs), args.repeats, inner)
        rows.append({"what": f"collision sweep {args.steps} steps ({label})", "pairs": len(pairs),
                     "ms_mujoco": ref, "ms_numpy": new})
    for r in rows:
        r["ratio"] = r["ms_mujoco"] / r["ms_numpy"]
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"# robosuite Sawyer geometry, median of {args.repeats} repeats, one core; "
          f"{len(cm.spheres.radius)} spheres over {len(cm.spheres.groups)} geoms, {len(bins)} bin boxes")
    print("| evaluation | pairs | MuJoCo loop ms | NumPy ms | ratio |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['what']} | {r['pairs']} | {r['ms_mujoco']:.3f} | {r['ms_numpy']:.3f} | {r['ratio']:.1f}x |")


if __name__ == "__main__":
    main()
