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
``FEASIBILITY_TOLERANCE * max(1, |b|)``.  ``osqp`` is a first-order (ADMM) method run on the LP
(``P = 0``); even with solution polishing its answers are only ~1e-6..1e-4 accurate and its
argmax may violate rows by ~1e-6.  It is here for comparison, not for production.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable, ClassVar

import numpy as np

__all__ = [
    "FEASIBILITY_TOLERANCE",
    "LpData",
    "LpError",
    "LpStatus",
    "SupportSolver",
    "available_backends",
    "make_solver",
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


class LpError(RuntimeError):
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
        return int(self.lower.shape[0])

    @property
    def m(self) -> int:
        return int(self.G.shape[0])


def _as_vector(name: str, value: object) -> np.ndarray:
    arr = np.array(value, dtype=float, copy=True).reshape(-1) if np.ndim(value) <= 1 else None
    if arr is None:
        raise ValueError(f"{name} must be a 1-D array, got shape {np.shape(value)}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr


def prepare_lp(lower: object, upper: object, G: object, h: object) -> LpData:
    """Validate and normalise the feasible set (see the module docstring for the conventions).

    Raises ``ValueError`` for malformed input (shapes, NaN, non-finite G, ``lower = +inf``...).
    """
    lo = _as_vector("lower", lower)
    up = _as_vector("upper", upper)
    n = lo.shape[0]
    if n < 1 or up.shape != lo.shape:
        raise ValueError(f"lower and upper must have the same length n >= 1, got {lo.shape}, {up.shape}")
    if np.isposinf(lo).any() or np.isneginf(up).any():
        raise ValueError("lower must be < +inf and upper > -inf")
    Gm = np.array(G, dtype=float, copy=True)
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
    if np.isneginf(hv).any():
        reason = reason or f"h[{int(np.argmax(np.isneginf(hv)))}] = -inf"
    norms = np.linalg.norm(Gm, axis=1)
    scale = float(norms.max()) if norms.size else 0.0
    zero = norms <= 1e-14 * max(scale, 1e-300)
    bad_zero = zero & (hv < -FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(hv)))
    if bad_zero.any():
        reason = reason or f"row {int(np.argmax(bad_zero))} of G is zero with h < 0"
    keep = ~zero & ~np.isposinf(hv) & ~np.isneginf(hv)
    Gm = Gm[keep] / norms[keep, None]
    hv = hv[keep] / norms[keep]
    return LpData(lo, up, np.ascontiguousarray(Gm), np.ascontiguousarray(hv), reason)


class SupportSolver(ABC):
    """Support oracle of one fixed feasible set (built by :func:`make_solver`).

    ``maximize(C)`` returns ``(Y, values)`` with ``Y[i] = argmax C[i].y`` over the set and
    ``values[i] = C[i].Y[i]``.  ``C`` is (K, n); a single (n,) objective gives ((n,), float).
    """

    name: ClassVar[str] = ""
    #: True for the simplex backends (vertex answers, ~1e-9 accurate); False for osqp.
    exact: ClassVar[bool] = True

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
        Cm = np.asarray(C, dtype=float)
        single = Cm.ndim == 1
        Cm = np.ascontiguousarray(Cm.reshape(1, -1) if single else Cm)
        if Cm.ndim != 2 or Cm.shape[1] != self.n:
            raise ValueError(f"objectives must have shape (K, {self.n}), got {np.shape(C)}")
        if not np.isfinite(Cm).all():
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
# Registry
# ---------------------------------------------------------------------------------------------
_BACKENDS: dict[str, Callable[[LpData], SupportSolver]] = {"highs": HighsSolver}
_REQUIRES: dict[str, str] = {"highs": "highspy"}


def available_backends() -> tuple[str, ...]:
    """Names of the backends whose dependency imports on this machine (``native`` first)."""
    names = []
    for name in _BACKENDS:
        try:
            __import__(_REQUIRES[name])
        except ImportError:
            continue
        names.append(name)
    return tuple(names)


def make_solver(name: str, lower: object, upper: object, G: object, h: object) -> SupportSolver:
    """Build the support oracle ``name`` for ``{lower <= y <= upper, G y <= h}``.

    Raises ``ValueError`` for an unknown name or malformed data, ``ImportError`` when the
    backend's dependency is missing, ``LpError`` when the backend fails on the feasibility test.
    """
    try:
        factory = _BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown LP backend {name!r}; known: {sorted(_BACKENDS)}") from None
    return factory(prepare_lp(lower, upper, G, h))
