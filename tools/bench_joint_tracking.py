"""Benchmark joint-velocity tracking in robosuite PickPlace (Sawyer): commanded vs realised.

Profiles (2.5 s each, every joint at once, from robosuite's initial pose, can-only scene):
  sine  - v_j(t) = A s_j sin(2 pi k_j t / 2.5 s), k_j in {1, 2, 3} (smooth start and end);
  steps - piecewise-constant levels in [-A, A] held 0.25 s, zero at the end (velocity jumps).
Errors are taken at control-step boundaries against the commanded reference
q_ref(t) = q0 + integral of v: position (rad, max and RMS over joints and steps), and the
per-step velocity (q_{k+1} - q_k) / T against the commanded v_k (rad/s). Medians over
--repeats (each repeat reseeds the same scene, so errors repeat; timings vary).

Configurations: "reference" is robosuite's default JOINT_POSITION part controller (kp 50,
delta input, +-0.05 rad/step) at 20 Hz driven naively with delta = v T; the others are
tamprl's absolute high-gain JOINT_POSITION with JointVelocityAction (sim.py) at the given
kp and control frequency. All runs apply sim.fix_model (joint 0 freed from the base contact,
no air drag on the fingers' oversized inertia boxes); "shipped model" is the chosen setting
without those fixes. "ratio" = the error divided by the reference's.

    python tools/bench_joint_tracking.py --repeats 3
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")

DURATION = 2.5
SIGNS = np.array([1, -1, 1, -1, 1, -1, 1])  # directions chosen so no profile touches the scene
FREQS_K = np.array([1, 2, 1, 3, 2, 3, 1])


def profile(kind: str, amp: float, t: np.ndarray, seed: int = 0) -> np.ndarray:
    """(len(t), 7) commanded joint velocities."""
    if kind == "sine":
        return amp * SIGNS * np.sin(2 * np.pi * FREQS_K * t[:, None] / DURATION)
    rng = np.random.default_rng(seed)
    n_seg = int(round(DURATION / 0.25))
    levels = rng.uniform(-amp, amp, size=(n_seg - 1, 7))
    levels = np.clip(levels - levels.mean(axis=0), -amp, amp)  # small net displacement
    levels = np.vstack([levels, np.zeros((1, 7))])
    seg = np.minimum((t / 0.25).astype(int), n_seg - 1)
    return levels[seg]


def build(cfg: dict):
    import robosuite
    from robosuite.controllers import load_part_controller_config
    from robosuite.controllers.composite.composite_controller_factory import refactor_composite_controller_config

    from tamprl.domains.robosuite_pickplace import sim

    kw = sim.env_kwargs("can", control_freq=cfg["freq"], kp=cfg.get("kp", sim.KP))
    if cfg["name"] == "reference":
        part = load_part_controller_config(default_controller="JOINT_POSITION")
        kw["controller_configs"] = refactor_composite_controller_config(part, "Sawyer", ["right"])
    return robosuite.make(**kw)


def run(env, cfg: dict, v_prof: np.ndarray, seed: int = 0):
    from tamprl.domains.robosuite_pickplace import sim

    if cfg.get("shipped"):
        env.rng = np.random.default_rng(seed)
        for s in env.placement_initializer.samplers.values():
            s.rng = env.rng
        env.reset()
        env.clear_objects(["Milk", "Bread", "Cereal"])
    else:
        sim.reset_scene(env, "can", seed)
    T = 1.0 / env.control_freq
    q0 = sim.arm_q(env)
    if cfg["name"] == "reference":
        out_max = env.robots[0].part_controllers["right"].output_max
        step_action = lambda v: np.r_[np.clip(v * T / out_max, -1, 1), -1.0]  # noqa: E731
    else:
        adapter = sim.JointVelocityAction(control_freq=env.control_freq, kp=cfg["kp"], damping_ratio=sim.DAMPING_RATIO)
        if cfg.get("no_lead"):
            adapter.lead = T
        adapter.reset(q0)
        step_action = lambda v: adapter(v, -1.0)  # noqa: E731
    robot_geoms = set(env.robots[0].robot_model.contact_geoms) | set(env.robots[0].gripper["right"].contact_geoms)
    qs = [q0]
    contacts = 0
    wall = 0.0
    for v in v_prof:
        t0 = time.perf_counter()
        env.step(step_action(v))
        wall += time.perf_counter() - t0
        qs.append(sim.arm_q(env))
        for i in range(env.sim.data.ncon):
            c = env.sim.data.contact[i]
            n1, n2 = env.sim.model.geom_id2name(c.geom1), env.sim.model.geom_id2name(c.geom2)
            if (n1 in robot_geoms) != (n2 in robot_geoms):
                contacts += 1
    qs = np.array(qs)
    q_ref = q0 + np.r_[np.zeros((1, 7)), np.cumsum(v_prof * T, axis=0)]
    pe = qs - q_ref
    ve = np.diff(qs, axis=0) / T - v_prof
    return {
        "pmax": np.abs(pe).max(),
        "prms": np.sqrt(np.mean(pe**2)),
        "vmax": np.abs(ve).max(),
        "vrms": np.sqrt(np.mean(ve**2)),
        "sps": len(v_prof) / wall,
        "contacts": contacts,
    }


def main() -> None:
    from tamprl.domains.robosuite_pickplace import sim

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--amps", default="0.25,0.5,1.0", help="velocity amplitudes, rad/s")
    ap.add_argument("--kps", default="6500,10000,12000")
    ap.add_argument("--freqs", default="20,50")
    args = ap.parse_args()
    amps = [float(a) for a in args.amps.split(",")]
    cfgs = [{"name": "reference", "freq": 20, "label": "robosuite default JOINT_POSITION"}]
    for f in [int(x) for x in args.freqs.split(",")]:
        for kp in [float(x) for x in args.kps.split(",")]:
            cfgs.append({"name": "ours", "freq": f, "kp": kp, "label": f"ours kp {kp:g} @{f} Hz"})
    cfgs.append({"name": "ours", "freq": sim.CONTROL_FREQ, "kp": sim.KP, "no_lead": True, "label": "chosen, goal = next q_ref (no lead)"})
    cfgs.append({"name": "ours", "freq": sim.CONTROL_FREQ, "kp": sim.KP, "shipped": True, "label": "chosen, shipped model (no fix_model)"})

    print(f"# joint-velocity tracking, Sawyer PickPlace (can), {DURATION} s profiles, median of {args.repeats}; "
          f"chosen: kp {sim.KP:g}, damping ratio {sim.DAMPING_RATIO:g}, {sim.CONTROL_FREQ} Hz")
    hdr = (f"{'config':<38}{'profile':<8}{'A rad/s':>8}{'max |dq| rad':>13}{'RMS dq':>9}{'ratio':>7}"
           f"{'max |dv| rad/s':>15}{'RMS dv':>9}{'ratio':>7}{'steps/s':>9}{'contacts':>9}")
    print(hdr)
    ref = {}
    for cfg in cfgs:
        env = build(cfg)
        T = 1.0 / cfg["freq"]
        t = np.arange(int(round(DURATION / T))) * T
        for kind in ("sine", "steps"):
            for amp in amps:
                v = profile(kind, amp, t)
                rs = [run(env, cfg, v) for _ in range(args.repeats)]
                r = {k: float(np.median([x[k] for x in rs])) for k in rs[0]}
                if cfg["name"] == "reference":
                    ref[(kind, amp)] = r
                rr = ref[(kind, amp)]
                print(f"{cfg['label']:<38}{kind:<8}{amp:>8.2f}{r['pmax']:>13.4f}{r['prms']:>9.4f}{r['prms'] / rr['prms']:>7.3f}"
                      f"{r['vmax']:>15.3f}{r['vrms']:>9.3f}{r['vrms'] / rr['vrms']:>7.3f}{r['sps']:>9.0f}{int(r['contacts']):>9d}")
        env.close()


if __name__ == "__main__":
    main()
