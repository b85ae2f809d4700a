"""LP "support oracle" backends for the Iterative Convex Hull Method (ICHM).

Every backend solves, for a batch of objectives ``C`` (K, n), the K linear programs

    Y[i] = argmax_y  C[i] . y   subject to   lower <= y <= upper,   G y <= h,

over ONE fixed feasible set (the y-variable image of eq. 7, plus the plane rows of eq. 9/10,
see docs/DESIGN.md).  The feasible set is given once to :func:`make_solver`; only the objective
changes between solves, so every backend keeps its solver state (basis, factorisation) alive and
warm-starts from the previous answer.

Conventions shared by all backends (applied once by :func:`prepare_lp`):

* ``lower`` may hold ``-inf`` and ``upper`` ``+inf`` (unbounded variables are allowed; an
  objective that is unbounded on the set raises :class:`LpError` with
  ``LpStatus.UNBOUNDED``).  ``lower > upper`` makes the set empty.
* ``h`` may hold ``+inf`` (the row is dropped); ``-inf`` makes the set empty.
* Rows of ``G`` are rescaled to unit Euclidean norm (``G_i / |G_i|``, ``h_i / |G_i|``) so that
  one absolute tolerance means the same distance for every row; zero rows are dropped (or make the
  set empty when ``h_i < 0``).  ``G`` must be finite.
* An empty feasible set is not an exception: the solver is built with ``feasible = False`` and
  ``maximize`` then raises ``LpError(LpStatus.INFEASIBLE)``.

Accuracy: ``native``, ``highs``, ``glpk`` and ``scipy`` are simplex methods that return a vertex;
their optimal values agree to ~1e-9 relative and the argmax satisfies every row to
``FEASIBILITY_TOLERANCE * max(1, |b|)``.  The optimal value is unique, the argmax is not when
the objective is normal to a face: which optimal point comes back may depend on the backend and
on the warm-start history (and ``native`` visits a batch in nearest-neighbour order).  A set is
declared empty when no point violates the rows by less than ``FEASIBILITY_TOLERANCE``.
``osqp`` is a first-order (ADMM) method run on the LP (``P = 0``): its answers are only ~1e-3
accurate, it may hit its iteration limit (``LpError``), and it can call a set that is empty by
less than ~1e-3 feasible.  It is here for comparison, not for production.
"""
from __future__ import annotations

import importlib
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, ClassVar, cast

import numpy as np

from .errors import ReachableSpaceError

__all__ = [
    "BACKENDS",
    "FEASIBILITY_TOLERANCE",
    "LpData",
    "LpError",
    "LpStatus",
    "SupportSolver",
    "available_backends",
    "make_solver",
    "max_violation",
    "prepare_lp",
]

#: Relative primal feasibility tolerance of the exact backends: a row ``a.y <= b`` (unit ``a``)
#: counts as satisfied when ``a.y - b <= FEASIBILITY_TOLERANCE * max(1, |b|)``.
FEASIBILITY_TOLERANCE = 1e-9


class LpStatus(IntEnum):
    """Outcome of one LP (same codes as the native C simplex returns)."""

    OPTIMAL = 0
    INFEASIBLE = 1
    UNBOUNDED = 2
    ITERATION_LIMIT = 3
    NUMERICAL = 4
    ERROR = 5


class LpError(ReachableSpaceError, RuntimeError):
    """An LP could not be solved to optimality (status says why)."""

    def __init__(self, message: str, status: LpStatus = LpStatus.ERROR,
                 backend: str = "", index: int | None = None) -> None:
        super().__init__(message)
        self.status = LpStatus(status)
        self.backend = backend
        self.index = index


@dataclass(frozen=True)
class LpData:
    """A validated feasible set ``{lower <= y <= upper, G y <= h}`` with unit-norm rows of G.

    ``empty_reason`` is non-empty when the set is already known to be empty from the data alone
    (``lower > upper``, ``h_i = -inf`` or a zero row with ``h_i < 0``).
    """

    lower: np.ndarray
    upper: np.ndarray
    G: np.ndarray
    h: np.ndarray
    empty_reason: str = ""

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.lower.shape[0])

    @property
    def m(self) -> int:
        """Number of dense rows of G y <= h."""
        return int(self.G.shape[0])


def _as_vector(name: str, value: object) -> np.ndarray:
    arr = np.array(value, dtype=float)  # a copy: LpData must not change behind the solver
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr


def prepare_lp(lower: object, upper: object, G: object, h: object, *,
               normalized: bool = False) -> LpData:
    """Validate and normalise the feasible set (see the module docstring for the conventions).

    ``normalized=True``: the caller guarantees the rows of G already have unit norm (as
    core/formulation.py builds them), so they are not rescaled again (h must then be finite;
    otherwise the general path runs).
    Raises ``ValueError`` for malformed input (shapes, NaN, non-finite G, ``lower = +inf``...).
    (Written for speed: it runs once per solver, i.e. once per polytope and point.)
    """
    lo = _as_vector("lower", lower)
    up = _as_vector("upper", upper)
    n = lo.shape[0]
    if n < 1 or up.shape != lo.shape:
        raise ValueError("lower and upper must have the same length n >= 1, "
                         f"got {lo.shape}, {up.shape}")
    if (lo == np.inf).any() or (up == -np.inf).any():
        raise ValueError("lower must be < +inf and upper > -inf")
    Gm = np.array(G, dtype=float)
    if Gm.size == 0:
        Gm = Gm.reshape(0, n)
    if Gm.ndim != 2 or Gm.shape[1] != n:
        raise ValueError(f"G must have shape (m, {n}), got {Gm.shape}")
    hv = _as_vector("h", h)
    if hv.shape[0] != Gm.shape[0]:
        raise ValueError(f"h must have length {Gm.shape[0]}, got {hv.shape[0]}")
    if not np.isfinite(Gm).all():
        raise ValueError("G must be finite")
    reason = ""
    if (lo > up).any():
        j = int(np.argmax(lo > up))
        reason = f"lower[{j}] = {lo[j]} > upper[{j}] = {up[j]}"
    if not Gm.shape[0] or (normalized and np.isfinite(hv).all()):
        return LpData(lo, up, Gm, hv, reason)
    norms = np.sqrt(np.einsum("ij,ij->i", Gm, Gm))
    zero = norms <= 1e-14 * max(float(norms.max()), 1e-300)
    if zero.any() or not np.isfinite(hv).all():   # rare: rows to drop, maybe an empty set
        if np.isneginf(hv).any():
            reason = reason or f"h[{int(np.argmax(np.isneginf(hv)))}] = -inf"
        bad_zero = zero & (hv < -FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(hv)))
        if bad_zero.any():
            reason = reason or f"row {int(np.argmax(bad_zero))} of G is zero with h < 0"
        keep = ~zero & np.isfinite(hv)
        Gm, hv, norms = Gm[keep], hv[keep], norms[keep]
    Gm /= norms[:, None]
    hv /= norms
    return LpData(lo, up, Gm, hv, reason)


def max_violation(data: LpData, Y: np.ndarray) -> np.ndarray:
    """Worst relative violation of each point Y[i]: ``max_rows (a.y - b) / max(1, |b|)`` (>= 0)."""
    Y = np.atleast_2d(Y)
    worst = np.zeros(Y.shape[0])
    with np.errstate(invalid="ignore"):
        for bound, sign in ((data.upper, 1.0), (data.lower, -1.0)):
            fin = np.isfinite(bound)
            if fin.any():
                v = sign * (Y[:, fin] - bound[fin]) / np.maximum(1.0, np.abs(bound[fin]))
                worst = np.maximum(worst, v.max(axis=1))
    if data.m:
        v = (Y @ data.G.T - data.h) / np.maximum(1.0, np.abs(data.h))
        worst = np.maximum(worst, v.max(axis=1))
    return np.where(np.isfinite(Y).all(axis=1), worst, np.inf)


class SupportSolver(ABC):
    """Support oracle of one fixed feasible set (built by :func:`make_solver`).

    ``maximize(C)`` returns ``(Y, values)`` with ``Y[i] = argmax C[i].y`` over the set and
    ``values[i] = C[i].Y[i]``.  ``C`` is (K, n); a single (n,) objective gives ((n,), float).
    Attributes: ``feasible`` (phase 1 found a point), ``reason`` (why not, when empty), ``n``,
    ``m`` (rows of G after :func:`prepare_lp`), ``data`` (the :class:`LpData`).
    """

    name: ClassVar[str] = ""
    #: True for the simplex backends (vertex answers, ~1e-9 accurate); False for osqp.
    exact: ClassVar[bool] = True
    #: maximize() checks the objectives are finite (native checks them in C instead).
    _check_finite: ClassVar[bool] = True

    def __init__(self, data: LpData) -> None:
        self.data = data
        self.n = data.n
        self.m = data.m
        self.feasible = False
        self.reason = data.empty_reason
        if not data.empty_reason:
            self.feasible = self._setup()
            if not self.feasible and not self.reason:
                self.reason = "the constraints admit no point (phase 1)"

    @abstractmethod
    def _setup(self) -> bool:
        """Build the backend's model; return whether the set is non-empty."""

    @abstractmethod
    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solve the K LPs of C (K, n) (already validated, set known non-empty)."""

    def maximize(self, C: object) -> tuple[np.ndarray, np.ndarray]:
        """``(Y, values)``: ``Y[i] = argmax_y C[i].y`` over the set, ``values[i] = C[i].Y[i]``.

        Raises ``ValueError`` for a wrong shape or a non-finite objective and :class:`LpError`
        when the set is empty (``INFEASIBLE``), an objective is unbounded on it (``UNBOUNDED``)
        or the backend fails (``ITERATION_LIMIT``, ``NUMERICAL``, ``ERROR``).
        """
        Cm = np.asarray(C, dtype=float)
        single = Cm.ndim == 1
        if single:
            Cm = Cm.reshape(1, -1)
        if Cm.ndim != 2 or Cm.shape[1] != self.n:
            raise ValueError(
                f"objectives must have shape (K, {self.n}), got {np.shape(cast(Any, C))}")
        if not Cm.flags.c_contiguous:
            Cm = np.ascontiguousarray(Cm)
        if self._check_finite and not np.isfinite(Cm).all():
            raise ValueError("objectives must be finite")
        if not self.feasible:
            raise LpError(f"{self.name}: empty feasible set ({self.reason})",
                          LpStatus.INFEASIBLE, self.name)
        if Cm.shape[0] == 0:
            return np.zeros((0, self.n)), np.zeros(0)
        Y, values = self._solve_batch(Cm)
        if single:
            return Y[0], values[0]
        return Y, values

    def _fail(self, what: str, status: LpStatus, index: int) -> LpError:
        return LpError(f"{self.name}: LP {index} {what}", status, self.name, index)


# ---------------------------------------------------------------------------------------------
# highs: one highspy.Highs instance, only the column costs change between solves.
# ---------------------------------------------------------------------------------------------
class HighsSolver(SupportSolver):
    """HiGHS dual/primal simplex via highspy; the basis of the previous solve is the warm start.

    Presolve is off (it would discard the basis) and the feasibility tolerances are tightened to
    1e-10 so that values agree with the other exact backends to ~1e-9.
    """

    name = "highs"

    def _setup(self) -> bool:
        import highspy

        self._hp = highspy
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("presolve", "off")
        h.setOptionValue("primal_feasibility_tolerance", 1e-10)
        h.setOptionValue("dual_feasibility_tolerance", 1e-10)
        lp = highspy.HighsLp()
        n, m = self.n, self.m
        lp.num_col_ = n
        lp.num_row_ = m
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_ = self.data.lower
        lp.col_upper_ = self.data.upper
        lp.row_lower_ = np.full(m, -highspy.kHighsInf)
        lp.row_upper_ = self.data.h
        lp.sense_ = highspy.ObjSense.kMaximize
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.num_col_ = n
        lp.a_matrix_.num_row_ = m
        lp.a_matrix_.start_ = np.arange(0, m * n + 1, n, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), m)
        lp.a_matrix_.value_ = self.data.G.reshape(-1)
        h.passModel(lp)
        self._h = h
        self._idx = np.arange(n, dtype=np.int32)
        h.run()
        status = h.getModelStatus()
        ms = highspy.HighsModelStatus
        if status == ms.kInfeasible:
            return False
        if status not in (ms.kOptimal, ms.kModelEmpty):
            raise LpError(f"highs: phase 1 ended with {h.modelStatusToString(status)}",
                          LpStatus.ERROR, self.name)
        return True

    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, ms = self._h, self._hp.HighsModelStatus
        K = C.shape[0]
        Y = np.empty((K, self.n))
        for i in range(K):
            h.changeColsCost(self.n, self._idx, C[i])
            h.run()
            status = h.getModelStatus()
            if status not in (ms.kOptimal, ms.kModelEmpty):
                # a warm-started HiGHS may answer "Unknown" (seen on unbounded LPs): retry cold
                h.clearSolver()
                h.run()
                status = h.getModelStatus()
            if status != ms.kOptimal and status != ms.kModelEmpty:
                raise self._fail(h.modelStatusToString(status), _HIGHS_STATUS.get(
                    status.name, LpStatus.ERROR), i)
            Y[i] = h.getSolution().col_value
        return Y, np.einsum("ij,ij->i", C, Y)


_HIGHS_STATUS = {
    "kInfeasible": LpStatus.INFEASIBLE,
    "kUnbounded": LpStatus.UNBOUNDED,
    "kUnboundedOrInfeasible": LpStatus.UNBOUNDED,
    "kIterationLimit": LpStatus.ITERATION_LIMIT,
}


# ---------------------------------------------------------------------------------------------
# native: the C simplex of core/_simplex.c (one Solver per feasible set, batched, GIL released).
# ---------------------------------------------------------------------------------------------
class NativeSolver(SupportSolver):
    """Dense primal simplex in inequality form (``core/_simplex.c``).

    Phase 1 (``min s`` over ``G y - s <= h``, ``s >= 0``, from a box corner) runs once here;
    each objective is then solved by phase 2 from the previous optimal vertex, with
    steepest-edge pricing, a Harris ratio test, Bland's rule after a run of degenerate pivots,
    and a fresh LU factorisation + full feasibility check before any vertex reached by pivoting
    is reported.  A failed warm walk is retried cold from the phase-1 vertex (rebuilding after
    every pivot, then also with Bland's rule).

    Only pathological sets (e.g. dozens of rows within 1e-8 rad of each other, whose vertices
    cannot be certified to ``FEASIBILITY_TOLERANCE`` in double precision) defeat all three walks;
    those LPs are then re-solved by ``fallback`` (HiGHS by default) and that answer is accepted
    only if it passes the same feasibility check; otherwise, or with ``fallback=None``,
    ``maximize`` raises :class:`LpError`.  Counters: ``pivots``, ``restarts``, ``fallbacks``.
    """

    name = "native"
    _check_finite = False

    def __init__(self, data: LpData, fallback: str | None = "highs", max_iter: int = 0) -> None:
        """``fallback``: backend re-solving the LPs the C walks cannot certify (None: raise);
        ``max_iter``: pivot cap of one warm walk (0: 20 (m + 2n) + 200).
        """
        if fallback is not None and fallback not in _BACKENDS:
            raise ValueError(f"unknown fallback backend {fallback!r}")
        self._fallback_name = fallback
        self._max_iter = int(max_iter)
        self._backup: SupportSolver | None = None
        self._delegate = False
        self.fallbacks = 0
        super().__init__(data)

    def _setup(self) -> bool:
        from . import _simplex

        d = self.data
        self._s = _simplex.Solver(d.lower, d.upper, d.G, d.h, self._max_iter)
        status = LpStatus(self._s.status)
        if status not in (LpStatus.OPTIMAL, LpStatus.INFEASIBLE):
            if self._fallback_name is None:
                raise LpError(f"native: phase 1 failed ({status.name})", status, self.name)
            self._delegate = True  # no certified vertex to walk from: every LP goes to backup
            return self._get_backup().feasible
        if status == LpStatus.INFEASIBLE and self._s.phase1_value > 0:
            self.reason = f"phase 1: no point violates every row by less than " \
                          f"{self._s.phase1_value:.3g}"
        return bool(self._s.feasible)

    def _get_backup(self) -> SupportSolver:
        if self._backup is None:
            self._backup = _BACKENDS[cast(str, self._fallback_name)](self.data)
        return self._backup

    @property
    def c_solver(self):
        """The C ``_simplex.Solver`` (for the C ICHM of core/ichm.py), or None when every LP
        is delegated to the fallback backend.
        """
        s = getattr(self, "_s", None)
        return None if self._delegate or s is None or not self.feasible else s

    @property
    def pivots(self) -> int:
        """Simplex pivots performed so far (phase 1 included)."""
        return int(self._s.pivots) if hasattr(self, "_s") else 0

    @property
    def restarts(self) -> int:
        """Cold restarts so far (each one is a warm walk that failed its checks)."""
        return int(self._s.restarts) if hasattr(self, "_s") else 0

    def reset(self) -> None:
        """Forget the warm start: the next LP starts from the phase-1 vertex."""
        if hasattr(self, "_s") and not self._delegate:
            self._s.reset()

    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._delegate:
            if not np.isfinite(C).all():
                raise ValueError("objectives must be finite")
            return self._solve_with_backup(C, np.arange(C.shape[0]))
        K = C.shape[0]
        Y = np.empty((K, self.n))
        values = np.empty(K)
        status = np.empty(K, dtype=np.int32)
        if self._s.maximize_into(C, Y, values, status):
            if (status == LpStatus.ERROR).any():
                raise ValueError("objectives must be finite")
            bad = np.flatnonzero(status != LpStatus.OPTIMAL)
            for i in bad:
                st = LpStatus(int(status[i]))
                if st == LpStatus.UNBOUNDED or self._fallback_name is None:
                    raise self._fail(f"not solved: {st.name}", st, int(i))
            Y[bad], values[bad] = self._solve_with_backup(C[bad], bad)
        return Y, values

    def _solve_with_backup(self, C: np.ndarray, index: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
        try:
            Y, values = self._get_backup()._solve_batch(C)
        except LpError as err:
            i = int(index[err.index]) if err.index is not None else None
            raise LpError(f"native: LP {i} failed, and so did {self._fallback_name}: {err}",
                          err.status, self.name, i) from err
        worst = max_violation(self.data, Y)
        if worst.max(initial=0.0) > FEASIBILITY_TOLERANCE:
            i = int(index[int(np.argmax(worst))])
            raise LpError(f"native: LP {i}: the {self._fallback_name} answer violates a row by "
                          f"{worst.max():.3g} (relative)", LpStatus.NUMERICAL, self.name, i)
        self.fallbacks += C.shape[0]
        return Y, values


# ---------------------------------------------------------------------------------------------
# glpk: cvxopt.solvers.lp(solver="glpk"), the LP of the reference implementation.
# ---------------------------------------------------------------------------------------------
class GlpkSolver(SupportSolver):
    """GLPK simplex through ``cvxopt.solvers.lp`` (no warm start: GLPK rebuilds every LP).

    The box is passed as rows ``y_j <= upper_j`` / ``-y_j <= -lower_j`` (cvxopt has no bounds).
    """

    name = "glpk"

    def _setup(self) -> bool:
        import cvxopt
        from cvxopt import solvers

        self._cvx, self._solvers = cvxopt, solvers
        d, n = self.data, self.n
        eye = np.eye(n)
        fin_u, fin_l = np.isfinite(d.upper), np.isfinite(d.lower)
        A = np.vstack([d.G, eye[fin_u], -eye[fin_l]])
        b = np.concatenate([d.h, d.upper[fin_u], -d.lower[fin_l]])
        if A.shape[0] == 0:  # cvxopt needs at least one row: 0.y <= 1
            A, b = np.zeros((1, n)), np.ones(1)
        self._A = cvxopt.matrix(A)
        self._b = cvxopt.matrix(b)
        # GLPK's default bound tolerance (1e-7) lets vertices of tiny boxes drift by ~1e-8.
        self._options = {"glpk": {"msg_lev": "GLP_MSG_OFF", "tol_bnd": 1e-10, "tol_dj": 1e-10},
                         "show_progress": False}
        status, _ = self._solve(np.zeros(n))
        if status == "primal infeasible":
            return False
        if status != "optimal":
            raise LpError(f"glpk: feasibility test ended with {status!r}", LpStatus.ERROR,
                          self.name)
        return True

    def _solve(self, c: np.ndarray) -> tuple[str, np.ndarray | None]:
        sol = self._solvers.lp(self._cvx.matrix(-c), self._A, self._b, solver="glpk",
                               options=self._options)
        x = sol["x"]
        return sol["status"], None if x is None else np.array(x).reshape(-1)

    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Y = np.empty_like(C)
        for i, c in enumerate(C):
            status, y = self._solve(c)
            if status != "optimal" or y is None:
                st = LpStatus.UNBOUNDED if status == "dual infeasible" else LpStatus.ERROR
                raise self._fail(f"glpk status {status!r}", st, i)
            Y[i] = y
        return Y, np.einsum("ij,ij->i", C, Y)


# ---------------------------------------------------------------------------------------------
# osqp: ADMM on the LP (P = 0); one factorisation, only q changes.  Inexact by nature.
# ---------------------------------------------------------------------------------------------
class OsqpSolver(SupportSolver):
    """OSQP with ``P = 0``: ``min q.y`` s.t. ``l <= A y <= u``, ``A = [I; G]``, ``q = -c``.

    The KKT factorisation is done once; each objective only updates ``q`` and warm-starts from the
    previous primal/dual pair.  ADMM converges slowly on LPs (no curvature: tightening eps below
    1e-4 mostly turns answers into iteration-limit failures).  Polishing (an active-set guess
    followed by one KKT solve) usually snaps the answer to the exact vertex; when it does not, the
    value is only ~1e-3 accurate and rows may be violated by ~1e-4.  "solved inaccurate" answers
    are accepted (this backend is documented inexact, ``exact = False``); an LP still at the
    iteration limit after one cold retry (a few % of LPs on our sets) raises
    ``LpError(ITERATION_LIMIT)``.  Feasibility: OSQP's infeasibility certificate, or a
    zero-objective answer violating a row by more than ``FEAS_TOL``.
    """

    name = "osqp"
    exact = False
    EPS = 1e-4
    MAX_ITER = 20000
    FEAS_TOL = 1e-3

    def _setup(self) -> bool:
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        d, n = self.data, self.n
        A = sp.vstack([sp.identity(n, format="csc"), sp.csc_matrix(d.G)], format="csc")
        low = np.concatenate([d.lower, np.full(self.m, -np.inf)])
        upp = np.concatenate([d.upper, d.h])
        self._q = osqp.OSQP()
        self._q.setup(sp.csc_matrix((n, n)), np.zeros(n), A, low, upp, verbose=False,
                      eps_abs=self.EPS, eps_rel=self.EPS, polishing=False,
                      max_iter=self.MAX_ITER, warm_starting=True, polish_refine_iter=5,
                      rho=0.1, sigma=1e-3)
        self._A, self._low, self._upp = A, low, upp
        # Feasibility test with a zero objective (no polishing: no active set to guess).  ADMM
        # may answer "solved inaccurate" on an empty set, so the point itself is checked too.
        status, y = self._solve(np.zeros(n))
        self._q.update_settings(polishing=True)
        st = osqp.SolverStatus
        if status in (st.OSQP_PRIMAL_INFEASIBLE, st.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            return False
        if status in (st.OSQP_SOLVED, st.OSQP_SOLVED_INACCURATE):
            return self.max_violation(y) <= self.FEAS_TOL
        raise LpError(f"osqp: feasibility test ended with {status!r}", LpStatus.ERROR, self.name)

    def max_violation(self, y: np.ndarray) -> float:
        """Largest violation of ``l <= A y <= u`` (inf for a non-finite y)."""
        if not np.isfinite(y).all():
            return math.inf
        Ay = self._A @ y
        return float(max(np.max(Ay - self._upp), np.max(self._low - Ay), 0.0))

    def _solve(self, c: np.ndarray) -> tuple[object, np.ndarray]:
        self._q.update(q=-c)
        res = self._q.solve(raise_error=False)
        return res.info.status_val, np.array(res.x, dtype=float)

    def _solve_one(self, c: np.ndarray, index: int) -> np.ndarray:
        st = self._osqp.SolverStatus
        status, y = self._solve(c)
        if status == st.OSQP_MAX_ITER_REACHED:
            # a warm start from a far-away optimum can stall ADMM: retry once from zero
            self._q.warm_start(x=np.zeros(self.n), y=np.zeros(self._A.shape[0]))
            status, y = self._solve(c)
        if status in (st.OSQP_SOLVED, st.OSQP_SOLVED_INACCURATE) and np.isfinite(y).all():
            return y
        lp = (LpStatus.UNBOUNDED if status in (st.OSQP_DUAL_INFEASIBLE,
                                              st.OSQP_DUAL_INFEASIBLE_INACCURATE)
              else LpStatus.ITERATION_LIMIT if status == st.OSQP_MAX_ITER_REACHED
              else LpStatus.NUMERICAL)
        raise self._fail(f"osqp status {status!r}", lp, index)

    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Y = np.array([self._solve_one(c, i) for i, c in enumerate(C)]).reshape(C.shape)
        return Y, np.einsum("ij,ij->i", C, Y)


# ---------------------------------------------------------------------------------------------
# scipy: scipy.optimize.linprog(method="highs"), rebuilt for every LP.
# ---------------------------------------------------------------------------------------------
class ScipySolver(SupportSolver):
    """``scipy.optimize.linprog(-c, A_ub=G, b_ub=h, bounds=(lower, upper), method="highs")``."""

    name = "scipy"

    def _setup(self) -> bool:
        from scipy.optimize import linprog

        self._linprog = linprog
        d = self.data
        self._bounds = np.column_stack([d.lower, d.upper])
        self._opts = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10,
                      "presolve": False}
        res = self._run(np.zeros(self.n))
        if res.status == 2:
            return False
        if res.status != 0:
            raise LpError(f"scipy: feasibility test ended with {res.message}", LpStatus.ERROR,
                          self.name)
        return True

    def _run(self, c: np.ndarray):
        d = self.data
        return self._linprog(-c, A_ub=d.G if self.m else None, b_ub=d.h if self.m else None,
                             bounds=self._bounds, method="highs", options=self._opts)

    def _solve_batch(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Y = np.empty_like(C)
        for i, c in enumerate(C):
            res = self._run(c)
            if res.status != 0:
                st = {1: LpStatus.ITERATION_LIMIT, 3: LpStatus.UNBOUNDED}.get(res.status,
                                                                           LpStatus.ERROR)
                raise self._fail(f"scipy: {res.message}", st, i)
            Y[i] = res.x
        return Y, np.einsum("ij,ij->i", C, Y)


# ---------------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------------
_BACKENDS: dict[str, Callable[[LpData], SupportSolver]] = {
    "native": NativeSolver,
    "highs": HighsSolver,
    "glpk": GlpkSolver,
    "osqp": OsqpSolver,
    "scipy": ScipySolver,
}
#: Every backend name, ``native`` first (the one list: options, the node parameter, the CLIs).
BACKENDS: tuple[str, ...] = tuple(_BACKENDS)
_REQUIRES: dict[str, str] = {
    "native": "reachable_space_ros.core._simplex",
    "highs": "highspy",
    "glpk": "cvxopt.glpk",
    "osqp": "osqp",
    "scipy": "scipy.optimize",
}


def available_backends() -> tuple[str, ...]:
    """Names of the backends whose dependency imports on this machine (``native`` first).

    ``native`` needs the C extension built (``python setup.py build_ext --inplace``).
    """
    names = []
    for name in _BACKENDS:
        try:
            importlib.import_module(_REQUIRES[name])
        except ImportError:
            continue
        names.append(name)
    return tuple(names)


def make_solver(name: str, lower: object, upper: object, G: object, h: object, *,
                normalized: bool = False, trusted: bool = False,
                **options: object) -> SupportSolver:
    """Build the support oracle ``name`` for ``{lower <= y <= upper, G y <= h}``.

    ``normalized``: the rows of G are already unit norm (see :func:`prepare_lp`).
    ``trusted`` (with ``normalized``): lower/upper/G/h are float arrays of matching shapes, G
    and h finite, owned by the solver from now on, lower <= upper: no validation nor copies
    (the per-point sets of an envelope: ~30 us each saved).
    ``options`` go to the backend (only ``native`` has some: ``fallback="highs"`` or None,
    ``max_iter``).

    Raises ``ValueError`` for an unknown name or malformed data, ``ImportError`` when the
    backend's dependency is missing, ``LpError`` when the backend fails on the feasibility test.
    """
    try:
        factory = _BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown LP backend {name!r}; known: {sorted(_BACKENDS)}") from None
    if trusted and normalized:
        data = LpData(cast(np.ndarray, lower), cast(np.ndarray, upper), cast(np.ndarray, G),
                      cast(np.ndarray, h), "")
    else:
        data = prepare_lp(lower, upper, G, h, normalized=normalized)
    return factory(data, **options)
