"""Label dominance for the exact search: a label, and a waypoint's bucket of kept labels with the
batched PSD test (why pruning by it keeps the search optimal: :mod:`.astar`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .problem import EdgeTransition

#: Relative slack of the PSD dominance test (Sigma_b - Sigma_a + slack * tr(Sigma_b) I >= 0).
_DOMINANCE_SLACK = 1e-12


@dataclass(eq=False)
class _Label:
    node: int
    dist: float
    time: float
    charge: float
    sigma: np.ndarray
    parent: "_Label | None"
    edge: EdgeTransition | None
    alive: bool = True


def _slack(s6: np.ndarray) -> np.ndarray | float:
    """The dominance test's slack: ``_DOMINANCE_SLACK`` times the trace of the dominated label(s)."""
    if s6.ndim == 1:
        return _DOMINANCE_SLACK * float(s6[0] + s6[3] + s6[5])
    return _DOMINANCE_SLACK * (s6[:, 0] + s6[:, 3] + s6[:, 5])


class _Bucket:
    """The Pareto set of labels at one waypoint, as arrays for vectorised dominance tests.

    Row ``r`` of ``data`` holds the label's key (dist, time, -charge, s11, s22, s33) and the six
    upper-triangle entries of Sigma; a dead row's dist is ``inf``, so no key test passes it.  A
    label ``a`` dominates ``b`` when ``dist_a <= dist_b``, ``time_a <= time_b``, ``charge_a >=
    charge_b`` and ``Sigma_b - Sigma_a`` is PSD: the key (the scalars and the diagonal, necessary
    for PSD) filters the rows first, then the principal minors of the differences decide
    (:meth:`_psd`, vectorised).  :meth:`dominated_many` tests the children of one expansion
    against their buckets in one batch.

    ``eps > 0`` (epsilon-dominance): a new label ``b`` is also refused when an existing ``a`` has
    ``Sigma_a <= (1 + eps) Sigma_b`` (and the scalars dominate); existing labels are killed only by
    exact dominance, so every refused label has a kept witness within one factor ``1 + eps``.
    """

    def __init__(self, use_cov: bool = True, eps: float = 0.0) -> None:
        self.use_cov = use_cov  # False: the covariance is irrelevant (no trace in the cost, no eta)
        self.eps = eps
        self.labels: list[_Label] = []
        self.data = np.empty((8, 12))

    @staticmethod
    def _psd(D6: np.ndarray, slack: np.ndarray | float) -> np.ndarray:
        """Which rows (upper triangles of symmetric D) have ``D + slack I`` PSD.

        A symmetric matrix is PSD iff every principal minor (not only the leading ones) is >= 0:
        the three diagonal entries, the three 2x2 minors and the determinant.  ``slack`` (see
        :func:`_slack`) is a relative 1e-12 of the dominated label's trace, so labels equal up
        to round-off (the same covariance reached along different orders) prune each other.
        """
        D6 = D6.copy()
        D6[:, [0, 3, 5]] += np.reshape(slack, (-1, 1))
        d11, d12, d13, d22, d23, d33 = D6.T
        m23 = d22 * d33 - d23 * d23
        ok = (d11 >= 0) & (d22 >= 0) & (d33 >= 0) & (d11 * d22 - d12 * d12 >= 0) & (d11 * d33 - d13 * d13 >= 0) & (m23 >= 0)
        det = d11 * m23 - d12 * (d12 * d33 - d23 * d13) + d13 * (d12 * d23 - d22 * d13)
        return ok & (det >= 0)

    @staticmethod
    def dominated_many(buckets: Sequence["_Bucket"], labs: Sequence[_Label], S6: np.ndarray) -> np.ndarray:
        """Which of ``labs`` (``S6``: their entries, one row each) are dominated in their buckets
        ``buckets`` (one per label, all of one search, so one ``use_cov`` and ``eps``; distinct,
        or the batch would miss the dominance among its own labels): every bucket's rows in one
        key test and one PSD test, the same tests and the same floats as one label at a time."""
        out = np.zeros(len(labs), dtype=bool)
        sizes = [len(b.labels) for b in buckets]
        if not any(sizes):
            return out
        first = buckets[0]
        data = np.concatenate([b.data[:n] for b, n in zip(buckets, sizes)])
        owner = np.repeat(np.arange(len(labs)), sizes)
        if first.eps:
            S6 = S6 * (1.0 + first.eps)
        slack = _slack(S6)
        q = np.empty((len(labs), 6))
        q[:, 0] = [lab.dist for lab in labs]
        q[:, 1] = [lab.time for lab in labs]
        q[:, 2] = [-lab.charge for lab in labs]
        q[:, 3:] = S6[:, [0, 3, 5]] + np.reshape(slack, (-1, 1)) if first.use_cov else math.inf
        rows = np.flatnonzero((data[:, :6] <= q[owner]).all(axis=1))
        if first.use_cov and len(rows):
            o = owner[rows]
            rows = rows[_Bucket._psd(S6[o] - data[rows, 6:], np.asarray(slack)[o])]
        out[owner[rows]] = True
        return out

    def add(self, lab: _Label, s6: np.ndarray) -> None:
        """Insert ``lab`` (not dominated) and kill the labels it dominates."""
        n = len(self.labels)
        if n:
            d = self.data[:n]
            m = np.isfinite(d[:, 0]) & (d[:, 0] >= lab.dist) & (d[:, 1] >= lab.time) & (d[:, 2] >= -lab.charge)
            if self.use_cov:
                m &= (d[:, 3:6] + np.asarray(_slack(d[:, 6:]))[:, None] >= s6[[0, 3, 5]]).all(axis=1)
            idx = np.flatnonzero(m)
            if len(idx):
                keep = self._psd(d[idx, 6:] - s6[None, :], _slack(d[idx, 6:])) if self.use_cov else np.ones(len(idx), bool)
                for r in idx[keep].tolist():
                    self.data[r, 0] = math.inf
                    self.labels[r].alive = False
        if n == len(self.data):
            self.data = np.concatenate([self.data, np.empty_like(self.data)])
        self.data[n, :3] = (lab.dist, lab.time, -lab.charge)
        self.data[n, 3:6] = s6[[0, 3, 5]]
        self.data[n, 6:] = s6
        self.labels.append(lab)
