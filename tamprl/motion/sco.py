"""Sequential convex optimization: penalty SQP with a trust region (as in trajopt).

Constraints become l1 penalties (hinge for inequalities, absolute value for
equalities); each iteration linearizes them, solves a sparse QP through ``qpsolvers``
inside a box trust region, and accepts, shrinks or expands by the ratio of actual to
predicted merit improvement; the penalty grows while constraints stay violated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp

from tamprl.core.predicate import ConstraintBlock, Violation
from tamprl.motion.config import SCOConfig
from tamprl.motion.qp_layout import QPLayout, RowLayout


class QPFailure(RuntimeError):
    """The QP backend returned no solution; carries the backend name for the report."""


@dataclass
class TrajectoryProblem:
    """Optimize a (T, d) trajectory under constraint blocks.

    ``fixed`` marks variables held at their ``init`` value (the start state).
    ``reference``, when given, adds the rollout-deviation cost
    sum ||(tau_{t+1} - tau_t) - (ref_{t+1} - ref_t)||^2 (paper 3.3).
    """

    init: np.ndarray
    blocks: list[ConstraintBlock]
    fixed: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    reference: np.ndarray | None = None
    # Largest change per timestep in each dimension (penalized like any constraint).
    # Without it SCO can "jump" an obstacle between two collision-checked samples.
    max_step: np.ndarray | None = None
    name: str = ""
    # Smoothness weight per state dimension (the domain's: 2D (x, y, theta) weighs the
    # heading half); None weighs every dimension 1.
    smooth_weights: np.ndarray | None = None
    # Inequality rows further than this from violation stay out of the QP (None: the
    # config's ``inactive_margin``); in the problem's distance units, so the domain's.
    inactive_margin: float | None = None


@dataclass
class SCOResult:
    success: bool
    traj: np.ndarray
    iterations: int  # convexifications
    qp_solves: int
    cost: float
    max_violation: float
    violations: list[Violation]
    time_s: float
    penalty: float
    message: str = ""
    qp_fallbacks: int = 0  # QPs the default backend failed and the fallback solved or not
    qps: list = field(default_factory=list, repr=False)  # captured QPs (bench_qp)


@dataclass
class _Rows:
    """Stacked constraint rows of one kind: values and a COO Jacobian.

    Kept as raw index arrays: scipy's sparse constructors cost more than the whole
    constraint evaluation here, so the QP matrices are assembled once per iteration.
    """

    val: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    data: np.ndarray
    meta: list  # (block index, column labels, sample times, S, m) per block

    def jvp(self, step: np.ndarray) -> np.ndarray:
        return np.bincount(self.rows, weights=self.data * step[self.cols], minlength=len(self.val))


@dataclass
class _Linearization:
    """Constraint values and Jacobians at one trajectory."""

    eq: _Rows
    ineq: _Rows

    def violation(self) -> float:
        return float(np.abs(self.eq.val).sum() + np.maximum(self.ineq.val, 0.0).sum())

    def max_violation(self) -> float:
        m = 0.0
        if len(self.eq.val):
            m = max(m, float(np.abs(self.eq.val).max()))
        if len(self.ineq.val):
            m = max(m, float(self.ineq.val.max()))
        return m


def _csc(rows, cols, data, shape) -> sp.csc_matrix:
    return sp.csc_matrix((data, (rows, cols)), shape=shape)


def _difference_operator(T: int, weights: np.ndarray) -> sp.csr_matrix:
    """Rows sqrt(w_j) * (q[t+1, j] - q[t, j]) over flattened (T, d) variables."""
    d = len(weights)
    n = (T - 1) * d
    rows = np.arange(n)
    w = np.sqrt(np.tile(weights, T - 1))
    data = np.concatenate([-w, w])
    cols = np.concatenate([rows, rows + d])
    return sp.csr_matrix((data, (np.concatenate([rows, rows]), cols)), shape=(n, T * d))


class SCOSolver:
    """Penalty SQP over a TrajectoryProblem; one instance can solve many problems."""

    def __init__(self, config: SCOConfig | None = None, capture_qps: bool = False):
        self.config = config or SCOConfig()
        self.capture_qps = capture_qps
        self._ops: dict[tuple, tuple[sp.csr_matrix, sp.csc_matrix]] = {}  # (T, d, weights)

    # -- constraint evaluation (vectorized over samples; loops only over blocks) --
    def _linearize(self, blocks: list[ConstraintBlock], traj: np.ndarray, max_step=None,
                   layout: QPLayout | None = None) -> _Linearization:
        """Values and Jacobian entries of every block at ``traj``. With a ``layout``
        already filled, the entries' rows and columns come from it (they depend on the
        blocks, not on ``traj``); an empty one is filled here."""
        T, d = traj.shape
        index = layout is None or not layout.ready  # build rows/cols this time
        parts = {"eq": ([], [], [], [], []), "ineq": ([], [], [], [], [])}
        offsets = {"eq": 0, "ineq": 0}
        if max_step is not None:
            # +-(q[t+1] - q[t]) - max_step <= 0: 2 (T-1) d linear rows.
            diff = (traj[1:] - traj[:-1]).ravel()
            lim = np.tile(max_step, T - 1)
            m = len(diff)
            vlist, rlist, clist, dlist, meta = parts["ineq"]
            if index:
                rows = np.arange(2 * m)
                idx = np.arange(m)
                rlist.append(np.concatenate([rows[:m], rows[:m], rows[m:], rows[m:]]))
                clist.append(np.concatenate([idx, idx + d, idx, idx + d]))
            vlist.append(np.concatenate([diff - lim, -diff - lim]))
            dlist.append(np.concatenate([-np.ones(m), np.ones(m), np.ones(m), -np.ones(m)]))
            meta.append((-1, [("step-limit",)] * (2 * d), np.repeat(np.arange(T - 1), d), 2 * (T - 1), d))
            offsets["ineq"] = 2 * m
        for bi, block in enumerate(blocks):
            vals, jac, labels = block.fn(block.sample_poses(traj))
            S, m = vals.shape
            vlist, rlist, clist, dlist, meta = parts[block.kind]
            a = block.alphas[:, None, None]
            dlist.append(((1.0 - a) * jac).ravel())
            between = block.alphas > 0
            if index:
                row_ids = offsets[block.kind] + np.arange(S * m).reshape(S, m)
                t0 = block.times[:, None, None] * d + np.arange(d)[None, None, :]
                rr = np.broadcast_to(row_ids[:, :, None], (S, m, d))
                rlist.append(rr.ravel())
                clist.append(np.broadcast_to(t0, (S, m, d)).ravel())
            if between.any():
                jb = jac[between] * block.alphas[between][:, None, None]
                if index:
                    rlist.append(rr[between].ravel())
                    clist.append(np.broadcast_to(t0[between] + d, jb.shape).ravel())
                dlist.append(jb.ravel())
            vlist.append(vals.ravel())
            meta.append((bi, labels, block.times, S, m))
            offsets[block.kind] += S * m
        out, layouts = {}, {}
        for kind, (vlist, rlist, clist, dlist, meta) in parts.items():
            if index:
                ints = np.zeros(0, np.int64)
                lay = RowLayout(np.concatenate(rlist) if rlist else ints, np.concatenate(clist) if clist else ints,
                                offsets[kind])
            else:
                lay = getattr(layout, kind)
                if offsets[kind] != lay.n_rows or sum(map(len, dlist)) != len(lay.rows):
                    raise ValueError(
                        f"the {kind} constraint blocks gave {offsets[kind]} rows here and {lay.n_rows} at the "
                        "first linearization: a block's column count must not depend on the trajectory "
                        "(or set SCOConfig(reuse_structure=False))")
            if offsets[kind]:
                out[kind] = _Rows(np.concatenate(vlist), lay.rows, lay.cols, np.concatenate(dlist), meta)
            else:
                e = np.zeros(0)
                out[kind] = _Rows(e, lay.rows, lay.cols, e, meta)
            layouts[kind] = lay
        if index and layout is not None:
            layout.set(layouts["eq"], layouts["ineq"], T * d)
        return _Linearization(out["eq"], out["ineq"])

    def _violations(self, blocks, lin: _Linearization, tol: float) -> list[Violation]:
        """Group violated rows by predicate instance (block + column label)."""
        out = []
        for vals, metas in ((np.abs(lin.eq.val), lin.eq.meta), (lin.ineq.val, lin.ineq.meta)):
            pos = 0
            for bi, labels, times, S, m in metas:
                v = vals[pos : pos + S * m].reshape(S, m)
                pos += S * m
                for c in range(m):
                    bad = v[:, c] > tol
                    if bad.any():
                        if bi < 0:
                            args = ("step-limit",)
                            ts = tuple(sorted(set(int(t) for t in np.tile(times.reshape(-1, m)[:, c], 2)[bad])))
                            out.append(Violation("step-limit", (), ts, float(v[bad, c].max())))
                            continue
                        block = blocks[bi]
                        args = tuple(labels[c]) if labels else block.args
                        ts = tuple(sorted(set(int(t) for t in times[bad])))
                        out.append(Violation(block.predicate, args, ts, float(v[bad, c].max())))
        out.sort(key=lambda v: -v.amount)
        return out

    @staticmethod
    def _hessian(hess_coo, n: int, ns: int) -> sp.csc_matrix:
        """Smoothness Hessian on the trajectory, a tiny ridge on the slacks (some backends
        want a strictly convex objective)."""
        diag = np.arange(n, n + ns)
        return _csc(
            np.concatenate([hess_coo.row, diag]),
            np.concatenate([hess_coo.col, diag]),
            np.concatenate([hess_coo.data, np.full(ns, 1e-8)]),
            (n + ns, n + ns),
        )

    # -- the optimization --
    def solve(self, problem: TrajectoryProblem) -> SCOResult:
        cfg = self.config
        start = time.perf_counter()
        z = np.array(problem.init, dtype=np.float64)
        T, d = z.shape
        n = T * d
        weights = np.ones(d) if problem.smooth_weights is None else np.asarray(problem.smooth_weights, np.float64)
        margin = cfg.inactive_margin if problem.inactive_margin is None else float(problem.inactive_margin)
        if weights.shape != (d,):
            raise ValueError(f"{problem.name}: smooth_weights has shape {weights.shape}, the trajectory {d} dimensions")
        key = (T, d, weights.tobytes())
        if key not in self._ops:  # same horizon, same operators: build them once
            L0 = _difference_operator(T, weights)
            self._ops[key] = (L0, (L0.T @ L0).tocsc())
        L, LtL = self._ops[key]
        ref_term = None
        w_dev, w_smooth = 0.0, 1.0
        if problem.reference is not None:
            w_dev, w_smooth = cfg.deviation_weight, cfg.smooth_weight_with_reference
            ref_term = L @ np.asarray(problem.reference, dtype=np.float64).ravel()

        def cost(flat):
            r = L @ flat
            c = w_smooth * float(r @ r)
            if ref_term is not None:
                e = r - ref_term
                c += w_dev * float(e @ e)
            return c

        def grad(flat):
            g = 2.0 * w_smooth * (LtL @ flat)
            if ref_term is not None:
                g += 2.0 * w_dev * (L.T @ (L @ flat - ref_term))
            return g

        hess_coo = ((2.0 * (w_smooth + w_dev)) * LtL).tocoo()
        layout = QPLayout() if cfg.reuse_structure else None
        hess = hess_coo.tocsc() if layout is not None else None  # canonical, for QPLayout.hessian
        fixed = np.zeros(n, bool) if problem.fixed is None else np.asarray(problem.fixed, bool).ravel()
        lower = np.full(n, -np.inf) if problem.lower is None else np.asarray(problem.lower, float).ravel()
        upper = np.full(n, np.inf) if problem.upper is None else np.asarray(problem.upper, float).ravel()
        flat = z.ravel().copy()

        mu = cfg.initial_penalty
        trust = cfg.initial_trust_box
        blocks = problem.blocks
        if fixed[:d].all():  # a fixed start: forgive what it already violates (ConstraintBlock.forgiving_start)
            blocks = [b.forgiving_start(z[0]) for b in blocks]
        lin = self._linearize(blocks, flat.reshape(T, d), problem.max_step, layout)
        direct = layout is not None and layout.direct
        iterations = qp_solves = qp_fallbacks = 0
        message = ""
        qps = []
        for _round in range(cfg.max_penalty_increases + 1):
            while iterations < cfg.max_iter:
                iterations += 1
                merit = cost(flat) + mu * lin.violation()
                # Inequalities far from active stay out of the QP.
                keep = lin.ineq.val > -margin
                he, gi = lin.eq.val, lin.ineq.val[keep]
                ne, ni = len(he), len(gi)
                ns = 2 * ne + ni
                P = layout.hessian(hess, n, ns) if direct else self._hessian(hess_coo, n, ns)
                q = np.concatenate([grad(flat), np.full(ns, mu)])
                A = b = G = h = None
                if ne:
                    # J_e d - s+ + s- = -h
                    if direct:
                        A = layout.equality_matrix(lin.eq.data, n, ns)
                    else:
                        r = np.arange(ne)
                        A = _csc(
                            np.concatenate([lin.eq.rows, r, r]),
                            np.concatenate([lin.eq.cols, n + r, n + ne + r]),
                            np.concatenate([lin.eq.data, -np.ones(ne), np.ones(ne)]),
                            (ne, n + ns),
                        )
                    b = -he
                if ni:
                    # J_i d - s <= -g, over the rows kept
                    new_row = np.cumsum(keep) - 1
                    sel = keep[lin.ineq.rows]
                    if direct:
                        G = layout.inequality_matrix(lin.ineq.data, keep, new_row, n, ne, ns)
                    else:
                        r = np.arange(ni)
                        G = _csc(
                            np.concatenate([new_row[lin.ineq.rows[sel]], r]),
                            np.concatenate([lin.ineq.cols[sel], n + 2 * ne + r]),
                            np.concatenate([lin.ineq.data[sel], -np.ones(ni)]),
                            (ni, n + ns),
                        )
                    h = -gi
                ineq_kept = _Rows(gi, new_row[lin.ineq.rows[sel]], lin.ineq.cols[sel], lin.ineq.data[sel], []) if ni else None
                accepted = converged = False
                while True:
                    lb_d = np.where(fixed, 0.0, np.maximum(-trust, lower - flat))
                    ub_d = np.where(fixed, 0.0, np.minimum(trust, upper - flat))
                    lb = np.concatenate([lb_d, np.zeros(ns)])
                    ub = np.concatenate([ub_d, np.full(ns, np.inf)])
                    qp_solves += 1
                    if self.capture_qps:
                        qps.append((P, q, G, h, A, b, lb, ub))
                    x = qpsolvers.solve_qp(P, q, G, h, A, b, lb, ub, solver=cfg.qp_solver)
                    if (x is None or not np.all(np.isfinite(x))) and cfg.qp_fallback:
                        qp_fallbacks += 1
                        x = qpsolvers.solve_qp(P, q, G, h, A, b, lb, ub, solver=cfg.qp_fallback)
                    if x is None or not np.all(np.isfinite(x)):
                        message = (
                            f"QP solvers {cfg.qp_solver!r}/{cfg.qp_fallback!r} returned no solution "
                            f"(trust box {trust:.3g}, {n + ns} variables)"
                        )
                        trust *= cfg.trust_shrink
                        if trust < cfg.min_trust_box:
                            converged = True
                            break
                        continue
                    step = np.clip(x[:n], lb_d, ub_d)  # first-order backends overshoot bounds by ~1e-7
                    model_viol = 0.0
                    if ne:
                        model_viol += float(np.abs(he + lin.eq.jvp(step)).sum())
                    if ni:
                        model_viol += float(np.maximum(gi + ineq_kept.jvp(step), 0.0).sum())
                    model = cost(flat + step) + mu * model_viol
                    approx = merit - model
                    if approx < max(cfg.min_approx_improve, cfg.min_approx_improve_frac * merit):
                        converged = True
                        break
                    new_flat = flat + step
                    new_lin = self._linearize(blocks, new_flat.reshape(T, d), problem.max_step, layout)
                    new_merit = cost(new_flat) + mu * new_lin.violation()
                    if (merit - new_merit) / approx > cfg.improve_ratio:
                        flat, lin = new_flat, new_lin
                        trust = min(trust * cfg.trust_expand, cfg.max_trust_box)
                        accepted = True
                        break
                    trust *= cfg.trust_shrink
                    if trust < cfg.min_trust_box:
                        converged = True
                        break
                if converged or not accepted:
                    break
            if lin.max_violation() <= cfg.constraint_tol or iterations >= cfg.max_iter:
                break
            mu *= cfg.penalty_increase
            trust = max(trust, cfg.initial_trust_box)
        maxv = lin.max_violation()
        success = maxv <= cfg.constraint_tol
        if not success and not message:
            message = (
                f"constraints violated by {maxv:.3g} after {iterations} iterations"
                if iterations < cfg.max_iter
                else f"iteration limit {cfg.max_iter} reached (violation {maxv:.3g})"
            )
        return SCOResult(
            success=success,
            traj=flat.reshape(T, d),
            iterations=iterations,
            qp_solves=qp_solves,
            cost=cost(flat),
            max_violation=maxv,
            violations=[] if success else self._violations(blocks, lin, cfg.constraint_tol),
            time_s=time.perf_counter() - start,
            penalty=mu,
            message="" if success else message,
            qp_fallbacks=qp_fallbacks,
            qps=qps,
        )
