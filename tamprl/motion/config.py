"""Penalty-SQP settings (trajopt defaults, see DESIGN.md)."""

from __future__ import annotations

from dataclasses import dataclass

# Chosen from tools/bench_qp.py on QPs captured from this project's own SCO (see README).
DEFAULT_QP_SOLVER = "piqp"
# Used for the rare QP the default backend gives up on (piqp hits its iteration limit
# on about 3% of them); clarabel solved every captured QP, 7x slower.
DEFAULT_QP_FALLBACK = "clarabel"


@dataclass
class SCOConfig:
    improve_ratio: float = 0.25
    trust_shrink: float = 0.1
    trust_expand: float = 1.5
    min_trust_box: float = 1e-4
    min_approx_improve: float = 1e-4
    # ... or below this fraction of the current merit. trajopt's own default is off;
    # without it, curved equality constraints (the heading at a grasp) make SQP crawl
    # along the constraint for 50 iterations to shave the last 1% of smoothness cost.
    min_approx_improve_frac: float = 1e-3
    max_iter: int = 50  # convexifications, over all penalty rounds
    constraint_tol: float = 1e-4
    penalty_increase: float = 10.0
    max_penalty_increases: int = 5
    initial_penalty: float = 10.0
    initial_trust_box: float = 0.1
    max_trust_box: float = 2.0
    qp_solver: str = DEFAULT_QP_SOLVER
    qp_fallback: str | None = DEFAULT_QP_FALLBACK
    # Build a problem's Jacobian indices and QP sparsity once and reuse them at every
    # iteration (motion/qp_layout.py); False rebuilds them each time, the reference
    # tools/bench_sco.py times it against. Both give the same matrices.
    reuse_structure: bool = True
    # Inequality rows further than this from violation are left out of the QP (they
    # cannot become active inside the trust region unless it is this large).
    inactive_margin: float = 0.6
    # Weight of the rollout-deviation term (paper 3.3) when a reference is given.
    deviation_weight: float = 1.0
    # Scale of the smoothness term when a reference is given. The deviation cost is
    # Dragan et al.'s (2015) adaptation of a demonstration in the velocity metric, which
    # the paper's 3.3 builds on: alone, it leaves a feasible rollout as it is and moves
    # only what the constraints need; a little smoothness keeps rollout jitter out of
    # the supervision. At 1.0 (the plain sum) SCO spends its iterations pulling every
    # rollout halfway to a straight line.
    smooth_weight_with_reference: float = 0.1
