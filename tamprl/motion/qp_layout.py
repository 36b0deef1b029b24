"""The sparsity of one trajectory problem's QPs, built once and reused by every SCO
iteration.

Why: a problem's constraint blocks, horizon and step limit fix where every Jacobian
entry sits; only the values change between linearizations. Rebuilding the row and
column indices and letting scipy sort COO triplets into CSC at every iteration was
most of the 16% of a 5-object motion node's time that linearization spent outside the
constraint functions, plus scipy's 8% (py-spy of a running node). Here the
indices and the column-major order are computed at the first linearization, and the
QP matrices are put together from them directly, in the canonical CSC form scipy's
own conversion gives (sorted rows in each column, no duplicates), so every backend
sees the same matrices and SCO takes the same steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp


def _column_major(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int):
    """The order that sorts COO entries by column, then row, and the CSC column pointer;
    None when two entries share a position (scipy would sum them: no shortcut then)."""
    key = cols.astype(np.int64) * max(n_rows, 1) + rows
    order = np.argsort(key, kind="stable")
    if len(key) > 1 and np.any(np.diff(key[order]) == 0):
        return None
    indptr = np.zeros(n_cols + 1, dtype=np.int64)
    np.cumsum(np.bincount(cols, minlength=n_cols), out=indptr[1:])
    return order, indptr


@dataclass
class RowLayout:
    """Row and column of each Jacobian entry of one kind (``eq`` or ``ineq``)."""

    rows: np.ndarray
    cols: np.ndarray
    n_rows: int
    order: np.ndarray | None = None  # column-major order of the entries
    sorted_rows: np.ndarray | None = None  # rows[order], int32
    sorted_cols: np.ndarray | None = None  # cols[order]
    indptr: np.ndarray | None = None  # CSC column pointer of the n trajectory columns, int32

    def sort(self, n: int) -> bool:
        sorted_ = _column_major(self.rows, self.cols, self.n_rows, n)
        if sorted_ is None or max(n, len(self.rows), self.n_rows) + 2 * self.n_rows >= 2**31 - 1:
            return False
        # int32 indices, as scipy's own conversion leaves them for matrices this size:
        # given int64 ones, the CSC constructor scans their contents to downcast them.
        self.order, indptr = sorted_
        self.sorted_rows = self.rows[self.order].astype(np.int32)
        self.sorted_cols = self.cols[self.order]
        self.indptr = indptr.astype(np.int32)
        return True


@dataclass
class QPLayout:
    """Filled at a problem's first linearization (``eq``/``ineq`` row layouts), then read
    by the rest. ``direct`` is False when an entry repeats, and the QP matrices then
    go through scipy's COO conversion."""

    eq: RowLayout | None = None
    ineq: RowLayout | None = None
    direct: bool = True
    _hessians: dict = field(default_factory=dict)
    _eq_index: dict = field(default_factory=dict)

    @property
    def ready(self) -> bool:
        return self.eq is not None

    def set(self, eq: RowLayout, ineq: RowLayout, n: int) -> None:
        self.eq, self.ineq = eq, ineq
        self.direct = eq.sort(n) and ineq.sort(n)

    def hessian(self, hess: sp.csc_matrix, n: int, ns: int) -> sp.csc_matrix:
        """The smoothness Hessian with a 1e-8 ridge on the ``ns`` slacks, appended as
        diagonal columns (``hess`` is canonical CSC, n x n). Kept per ``ns``: the
        count of kept inequality rows repeats across iterations."""
        P = self._hessians.get(ns)
        if P is None:
            nnz = hess.indptr[-1]
            indptr = np.concatenate([hess.indptr, nnz + np.arange(1, ns + 1)]).astype(np.int32)
            indices = np.concatenate([hess.indices, np.arange(n, n + ns)]).astype(np.int32)
            data = np.concatenate([hess.data, np.full(ns, 1e-8)])
            P = self._hessians[ns] = sp.csc_matrix((data, indices, indptr), shape=(n + ns, n + ns))
        return P

    def equality_matrix(self, data: np.ndarray, n: int, ns: int) -> sp.csc_matrix:
        """[J_e | -I | I | 0]: the equality rows with their two slack columns each."""
        lay = self.eq
        ne = lay.n_rows
        index = self._eq_index.get(ns)
        if index is None:
            nnz = len(lay.rows)
            r = np.arange(ne, dtype=np.int32)
            tail = np.concatenate([nnz + np.arange(1, 2 * ne + 1), np.full(ns - 2 * ne, nnz + 2 * ne)])
            index = self._eq_index[ns] = (np.concatenate([lay.sorted_rows, r, r]),
                                          np.concatenate([lay.indptr, tail.astype(np.int32)]))
        values = np.concatenate([data[lay.order], -np.ones(ne), np.ones(ne)])
        return sp.csc_matrix((values, index[0], index[1]), shape=(ne, n + ns))

    def inequality_matrix(self, data: np.ndarray, keep: np.ndarray, new_row: np.ndarray, n: int, ne: int,
                          ns: int) -> sp.csc_matrix:
        """[J_i | 0 | -I] over the kept inequality rows, renumbered by ``new_row``."""
        lay = self.ineq
        ni = ns - 2 * ne
        sel = keep[lay.sorted_rows]
        rows_k = new_row[lay.sorted_rows[sel]].astype(np.int32)
        nnz = len(rows_k)
        indptr = np.empty(n + ns + 1, dtype=np.int32)
        indptr[0] = 0
        np.cumsum(np.bincount(lay.sorted_cols[sel], minlength=n), out=indptr[1 : n + 1])
        indptr[n + 1 : n + 2 * ne + 1] = nnz
        indptr[n + 2 * ne + 1 :] = nnz + np.arange(1, ni + 1)
        values = np.concatenate([data[lay.order][sel], -np.ones(ni)])
        return sp.csc_matrix((values, np.concatenate([rows_k, np.arange(ni, dtype=np.int32)]), indptr),
                             shape=(ni, n + ns))
