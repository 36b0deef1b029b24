"""Top-down drawing of a problem and its refined trajectories."""

from __future__ import annotations

import numpy as np

from tamprl.domains.pickplace2d import geometry as geo
from tamprl.domains.pickplace2d.domain import parse_action
from tamprl.domains.pickplace2d.symbolic import target_names

SCHEMA_STYLE = {"moveto-and-grasp": ":", "transfer": "-", "place-and-retreat": "--"}


def plot_solution(problem, steps, path: str, final_obj_pos=None, title: str = ""):
    """Draws the problem and every refined trajectory to ``path``; returns the figure."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Rectangle

    colors = matplotlib.colormaps["tab10"].colors
    fig = Figure(figsize=(8, 5.6))  # no pyplot: no process-wide backend choice
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    x0, x1, y0, y1 = geo.WALL_X0, geo.WALL_X1, geo.WALL_Y0, geo.WALL_Y1
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=4, ec="0.3"))
    goal_of = {t: int(o[3:]) for o, t in problem.goal.items()}
    for j, (name, p) in enumerate(zip(target_names(), problem.world.targets)):
        c = colors[goal_of[name] % 10] if name in goal_of else "0.8"
        ax.add_patch(Circle(p, geo.OBJ_RADIUS, fill=False, ls="--", ec=c, lw=1.5))
        ax.annotate(name, p + [0, 0.45], ha="center", fontsize=7, color="0.4")
    for i, p in enumerate(problem.world.obj_pos):
        ax.add_patch(Circle(p, geo.OBJ_RADIUS, color=colors[i % 10], alpha=0.35))
        ax.annotate(f"can{i}", p - [0, 0.7], ha="center", fontsize=7)
    if final_obj_pos is not None:
        for i, p in enumerate(final_obj_pos):
            ax.add_patch(Circle(p, geo.OBJ_RADIUS, color=colors[i % 10], alpha=0.9))
    r = problem.world.robot
    ax.add_patch(Circle(r[:2], geo.ROBOT_RADIUS, color="k", alpha=0.5))
    for step in steps:
        name, args = parse_action(step.action)
        obj = int(args[0][3:])
        tr = step.traj
        ax.plot(tr[:, 0], tr[:, 1], SCHEMA_STYLE.get(name, "-"), color=colors[obj % 10], lw=1.3)
        grasp = tr[:, :2] + geo.GRASP_OFFSET * np.stack([np.cos(tr[:, 2]), np.sin(tr[:, 2])], 1)
        if name == "transfer":
            ax.plot(grasp[:, 0], grasp[:, 1], "-", color=colors[obj % 10], lw=0.6, alpha=0.6)
        ax.plot(tr[:, 0], tr[:, 1], ".", color=colors[obj % 10], ms=2)
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    legend = [Line2D([], [], ls=style, color="0.2", label=name) for name, style in SCHEMA_STYLE.items()]
    legend += [Line2D([], [], ls="-", lw=0.6, color="0.2", alpha=0.6, label="grasp point in transfer"),
               Line2D([], [], ls="", marker="o", ms=9, color="k", alpha=0.5, label="robot start"),
               Line2D([], [], ls="", marker="o", ms=9, color=colors[0], alpha=0.35, label="object start"),
               Line2D([], [], ls="", marker="o", ms=9, color=colors[0], alpha=0.9, label="object end (executed)"),
               Line2D([], [], ls="", marker="o", ms=9, mfc="none", mec="0.5", label="target (its goal object's colour)")]
    ax.legend(handles=legend, loc="upper right", fontsize=6, framealpha=0.8)
    ax.set_title(title or "refined trajectories", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return fig
