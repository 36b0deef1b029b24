"""The end of a round, for people and tools: the console line, the event log and a
TorchRL logger, ``history.json`` and the success-against-time plot."""

from __future__ import annotations

import json
from pathlib import Path


# a history row's validation figures (``EvalResult.as_row``, with its ``*_rate`` measures);
# ``eval_round`` names the round they were measured at (``eval.every``)
EVAL_ROW_KEYS = ("success_rate", "distance_reduced", "mean_length", "eval_episodes", "eval_round")


def validated(history: list[dict]) -> list[dict]:
    """The rows whose validation figures are their own round's (``eval.every``)."""
    return [h for h in history if h.get("eval_round", h.get("round")) == h.get("round")]


def log_round(row: dict, run_log=None, logger=None) -> None:
    """A round's numeric figures to the run event log and a TorchRL logger: every
    trainer and runtime ends a round through here."""
    numbers = {k: v for k, v in row.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    if run_log is not None:
        run_log.log_metrics(row["round"], numbers)
    if logger is not None:
        for k, v in numbers.items():
            if k != "round":
                logger.log_scalar(k, v, step=row["round"])


def round_line(row: dict, recipe, episodes: int) -> str:
    """The console line of a round; ``episodes``: expert episodes (refined plans) so far."""
    which = (f"polish ({row['polish_steps']} steps)" if "polish_steps" in row
             else f"round {row['round']}/{recipe.train.rounds}")
    line = (f"{which}  {row['wall_s'] / 60:.1f} min  "
            f"episodes {episodes}  buffer {row.get('motion_buffer', 0)}  "
            f"task loss {row.get('loss_task', float('nan')):.3f}  motion loss {row.get('loss_motion', float('nan')):.4f}  "
            f"eval success {row['success_rate']:.0%}")
    if row.get("eval_round", row["round"]) != row["round"]:
        line += f" (round {row['eval_round']}'s)"
    if row.get("refined_plans_round") == 0:
        line += "  WARNING: no plan refined this round (planners starting, pending for CPUs, or failing)"
    return line


def plot_history(history: list[dict], recipe, run_dir: Path) -> None:
    """``success_vs_time.png`` and ``history.json`` in the run directory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    (Path(run_dir) / "history.json").write_text(json.dumps(history, indent=1))
    shown = validated(history)
    t = [h["wall_s"] / 60 for h in shown]
    s = [100 * h["success_rate"] for h in shown]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, s, "o-")
    ax.set_xlabel("wall-clock minutes")
    ax.set_ylabel(f"held-out success % ({recipe.eval.episodes} episodes)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.set_title(f"{recipe.domain_name}: {recipe.domain}, {recipe.policy.kind}", fontsize=7)
    fig.tight_layout()
    fig.savefig(Path(run_dir) / "success_vs_time.png", dpi=110)
    plt.close(fig)
