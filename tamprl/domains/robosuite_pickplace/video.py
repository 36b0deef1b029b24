"""Offscreen videos of executed plans (``tamprl plan --video``): robosuite's front
camera through MuJoCo's OSMesa renderer, written by imageio's ffmpeg plugin."""

from __future__ import annotations

import numpy as np

from tamprl.domains.robosuite_pickplace import sim as S

CAMERA = "frontview"


def fast_render_flags(env) -> None:
    """Shadows, reflections and the skybox off: 22-30 ms a 128x128 frame on OSMesa
    instead of 135-166 (robosuite has no constructor option for them)."""
    import mujoco

    ctx = env.sim._render_context_offscreen
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
        ctx.scn.flags[flag] = 0


def frame(env, size: int) -> np.ndarray:
    """The camera's RGB frame, upright, (size, size, 3) uint8."""
    return np.ascontiguousarray(env.sim.render(width=size, height=size, camera_name=CAMERA)[::-1])


def record(domain, problem, steps, path: str, size: int = 128, fps: int = S.CONTROL_FREQ) -> int:
    """Executes ``steps`` from ``problem`` in a rendering env of its own and writes one
    frame per control step to ``path``; returns the frame count."""
    import imageio.v2 as imageio

    from tamprl.domains.robosuite_pickplace.execute import execute_steps

    env = S.make_robosuite_env(",".join(domain.objects), seed=0, render_size=size, camera=CAMERA)
    try:
        domain.set_scene(env, problem)
        fast_render_flags(env)
        first = frame(env, size)
        run = execute_steps(env, steps, problem.goal, render=lambda e: frame(e, size),
                            decel=domain.config.stop_decel)
        with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=1) as writer:
            for f in [first, *run.frames]:
                writer.append_data(f)
        return 1 + len(run.frames)
    finally:
        env.close()
