"""Ground truth of the reachable space, independent of any approximation (docs/EVALUATION.md).

The set (one ``semantics`` of ``SEMANTICS``, stated in docs/EVALUATION.md, "Semantics"): every
position x_k = f_DK(q_k), k = 0..N (N = t_h / dt), of the frame on the trajectories of the
nonlinear dynamics (eq. 18, ``core.simulation``) from (q, dq) whose torque is

- ``admissible``: constant in the torque box, q_k and dq_k within their limits at every step;
- ``clamp``: constant in the torque box, the hardware saturating velocity and position
  (``TorqueSimulator(limits="clamp")``), so every torque counts;
- ``any``: piecewise constant over K segments in the torque box, q_k and dq_k within their limits
  at every step.

Its convex hull is estimated from inside by support points: for each direction d of a Fibonacci
sphere, the best position found, argmax d.x over every admissible trajectory the optimiser
visited. Each direction is a nonlinear programme over the torque profile u (scaled to [-1, 1]),

    max_u  d . x_N(u)    s.t.  -1 <= u <= 1,  limit margins of every step >= 0,

solved by scipy's SLSQP (sequential quadratic programming: the problem is small and dense, 7 or
7K variables and 4 n r limit rows, per joint and bound the r smallest margins over the
trajectory, or 4 n r K for a profile: the r smallest of each segment's steps; SLSQP handles
such inequality-constrained problems with exact gradients in a few iterations, with no extra
dependency) with the analytic sensitivities of the
rollout (Pinocchio's ABA derivatives, ``core.nonlinear``). Starts: the linear model's LP optimum in
that direction (the P_x vertex torque, scaled toward the holding torque until admissible), the
best solution of the neighbouring directions already solved, and, for every ``restart_every``-th
direction, random admissible torques. The solves run ``batch`` at a time in lockstep (one thread
each, meeting at every rollout: the pending iterates are simulated in one batched
``Rollout.simulate`` call, which costs less per trajectory than one call each; a point whose
gradient SLSQP has not asked for, a line-search trial, is simulated without sensitivities, with
bit for bit the same values, and again with them only when asked); the first pass
goes through the directions in waves of ``batch``, each wave started from the waves before.
Refinement rounds restart every direction from its neighbours' solutions when one of them is
better in its direction; the gain of the last round and the spread between restarts are the
reported convergence. Interior samples: the positions of
random admissible torques (profiles).

Only admissible trajectories (violation <= ``feasibility_tol`` at every step) ever contribute a
point, so every truth point is truly reachable (an inner estimate of the set's hull).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog, minimize

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.hull import HullGeometry, convex_hull
from reachable_space_ros.core.nonlinear import fibonacci_directions
from reachable_space_ros.core.polytope import Polytope, Status
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import SEMANTICS, Rollout, Trajectory, segment_of_step
from reachable_space_ros.core.simulation import DEFAULT_DT, SimulationError, steps_for

#: The default semantics (docs/EVALUATION.md, "Semantics"; the names: core.rollout.SEMANTICS).
DEFAULT_SEMANTICS = SEMANTICS[0]
#: SLSQP iterations of a profile's segment-by-segment solves (K > 1, untied; at least
#: TruthSettings.maxiter).
PROFILE_MAXITER = 100


class TruthError(ReachableSpaceError, ValueError):
    """Bad ground-truth input (semantics, horizon not a whole number of steps, state shape)."""


@dataclass(frozen=True)
class TruthSettings:
    """How hard the ground truth is searched for.

    directions: support directions (Fibonacci sphere); segments: K torque segments of ``any``;
    dt: simulation step (s); rounds: at most this many refinement rounds after the first pass
    (they stop once a round adds less than 0.1 mm to every support value); restart_every /
    restarts: every restart_every-th direction is also solved from ``restarts`` random admissible
    starts (the spread statistic); interior: interior samples, the positions at t_h/4, t_h/2,
    3t_h/4 and t_h of interior/4 random admissible torques (profiles); maxiter: SLSQP iterations
    per solve (a profile's segment-by-segment solves at least PROFILE_MAXITER); rows: limit
    rows per joint and bound (its smallest margins over the trajectory, of each segment for a
    profile, see _Problem._row_steps); feasibility_tol: limit
    violation (rad, rad/s) still counted admissible; neighbours: directions whose solutions seed
    a direction; batch: solves run in lockstep, their rollouts simulated as one batch (the
    first pass and the refinement rounds go through the directions ``batch`` at a time, each
    wave started from the solutions of the waves before); unit_accel: the objective's unit is
    L = unit_accel t_h^2 / 2 (m; 1 mm at 0.05 s, 0.1 m at 0.5 s), i.e. SLSQP maximises
    d.(x_N - x_0) / L; ftol: SLSQP's stopping tolerance on that scaled objective (so ftol L on
    the support value); polish: at most this many compass-search steps polishing every
    direction's solution after the first pass (``clamp`` only, ``_polish``).

    Why the unit grows with t_h^2: SLSQP starts its quasi-Newton Hessian at the identity, so the
    objective's scale sets the length of its first steps against the limit rows (in mrad and per
    mille of the velocity limit). With a fixed mm unit the gradients at 0.5-1 s are hundreds of
    units per unit torque, the first steps jump to the torque box's corners and most of the
    ``maxiter`` iterations are spent coming back within the limits; in units of L the step
    lengths match the motion the horizon allows (measured, benchmarks/bench_truth.py, config 0
    at 0.5 s: 3.2x fewer CPU-s and a 2 % larger hull than the fixed mm unit; 1.0 s: 1.4x fewer
    and 43 % larger).
    """

    directions: int = 200
    segments: int = 4
    dt: float = DEFAULT_DT
    rounds: int = 4
    restart_every: int = 20
    restarts: int = 2
    interior: int = 200
    maxiter: int = 20
    rows: int = 3
    feasibility_tol: float = 1e-6
    neighbours: int = 6
    batch: int = 32
    ftol: float = 1e-3
    unit_accel: float = 0.8
    polish: int = 24

    def __post_init__(self) -> None:
        if int(self.directions) < 4:
            raise TruthError("at least 4 directions are needed")
        if int(self.segments) < 1 or int(self.rows) < 1:
            raise TruthError("segments and rows must be >= 1")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise TruthError(f"dt must be a positive number of seconds, got {self.dt}")
        if min(int(self.rounds), int(self.restarts), int(self.interior)) < 0:
            raise TruthError("rounds, restarts and interior must be >= 0")
        if min(int(self.restart_every), int(self.maxiter), int(self.neighbours),
               int(self.batch)) < 1:
            raise TruthError("restart_every, maxiter, neighbours and batch must be >= 1")
        if int(self.polish) < 0:
            raise TruthError("polish must be >= 0")
        if not (math.isfinite(self.ftol) and self.ftol > 0):
            raise TruthError(f"ftol must be a positive number, got {self.ftol}")
        if not (math.isfinite(self.unit_accel) and self.unit_accel > 0):
            raise TruthError(f"unit_accel must be a positive number, got {self.unit_accel}")

    def replace(self, **changes) -> TruthSettings:
        return dataclasses.replace(self, **changes)


@dataclass
class GroundTruth:
    """The ground truth of one (state, horizon, semantics).

    status "OK" (points and a hull), "EMPTY" (no admissible torque exists: certified by the first
    step's LP, or the start violates the limits), "FAILED" (no admissible torque found, or a
    degenerate hull), always with ``reason``. ``points`` are the truth points T (support points,
    interior samples and the start position); ``hull`` = CH(T).
    """

    semantics: str
    horizon: float
    status: str
    reason: str = ""
    directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    support_values: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (D,) d.x [m]
    support_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    profiles: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))  # (D, K, n) [Nm]
    interior_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    hull: HullGeometry | None = None
    last_round_gain_mm: float = 0.0          # max over directions, gain of the last round
    last_round_gain_median_mm: float = 0.0
    restart_spread_mm: float = 0.0           # median over restarted directions
    restart_spread_max_mm: float = 0.0
    extra_rounds: int = 0                    # refinement rounds run by TruthSolver.refine
    rollouts: int = 0                        # rollouts with sensitivities
    solves: int = 0                          # SLSQP runs
    compute_s: float = 0.0                   # wall time
    cpu_s: float = 0.0                       # CPU time of this process

    @property
    def ok(self) -> bool:
        return self.status == "OK"

    @property
    def volume(self) -> float:
        return float(self.hull.volume) if self.hull is not None else 0.0

    _ARRAYS = ("directions", "support_values", "support_points", "profiles", "interior_points",
               "points")

    def save(self, path) -> None:
        """Write to ``path`` (.npz: the arrays and the scalars as JSON; the hull is rebuilt)."""
        import json
        np.savez_compressed(path, summary=np.array(json.dumps(self.summary(), allow_nan=False)),
                            **{k: getattr(self, k) for k in self._ARRAYS})

    @classmethod
    def load(cls, path) -> GroundTruth:
        """Read what ``save`` wrote (TruthError when the file is unreadable)."""
        import json
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["summary"]))
                arrays = {k: np.array(z[k]) for k in cls._ARRAYS}
        except (OSError, KeyError, ValueError) as exc:
            raise TruthError(f"cannot read the ground truth {path}: {exc}") from exc
        keep = {f.name for f in dataclasses.fields(cls)}
        out = cls(**{k: v for k, v in meta.items() if k in keep and k not in cls._ARRAYS},
                  **arrays)
        if out.status == "OK":
            out.hull = convex_hull(out.points)
        return out

    def summary(self) -> dict:
        """The scalars (JSON-ready)."""
        return {"semantics": self.semantics, "horizon": self.horizon, "status": self.status,
                "reason": self.reason, "volume": self.volume,
                "n_points": int(self.points.shape[0]),
                "directions": int(self.directions.shape[0]),
                "last_round_gain_mm": self.last_round_gain_mm,
                "last_round_gain_median_mm": self.last_round_gain_median_mm,
                "restart_spread_mm": self.restart_spread_mm,
                "restart_spread_max_mm": self.restart_spread_max_mm,
                "extra_rounds": self.extra_rounds, "rollouts": self.rollouts,
                "solves": self.solves, "compute_s": self.compute_s, "cpu_s": self.cpu_s}


def single_threaded_blas() -> int:
    """Limit every OpenBLAS loaded in this process (numpy's, scipy's) to one thread; the number
    of libraries limited (0 where /proc/self/maps does not exist).

    SLSQP's dense steps are tiny (7-28 variables): OpenBLAS threads only add synchronisation,
    which on a loaded 2-core machine made each SLSQP iteration 20x slower (measured: 28
    variables, 84 rows, 600 ms -> 23 ms per solve). Worker processes also get
    OPENBLAS_NUM_THREADS=1 (truth_run), this covers the calling process.
    """
    import ctypes
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()
                     and line.split()[-1].startswith("/")}
    except OSError:
        return 0
    count = 0
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(1)
                count += 1
                break
    return count


class _Pool:
    """The admissible positions found so far, kept only as their support in the directions D:
    per direction the largest d.x and its first point. Chunks are folded in the order they
    came (a strictly larger value replaces), so the result equals argmax over the whole pool,
    without holding every position of every rollout (millions at 1 s: their projections alone
    were 4 GB) or projecting them all again at each call."""

    BLOCK = 20000     # points projected at a time

    def __init__(self, x0: np.ndarray) -> None:
        self.pending: list[np.ndarray] = [np.asarray(x0, float).reshape(1, 3)]
        self.count = 0
        self.D: np.ndarray | None = None
        self.val = np.zeros(0)
        self.pt = np.zeros((0, 3))

    def add(self, points: np.ndarray) -> None:
        self.pending.append(points)

    def support(self, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(max over the pool of d.x per row d of D (m), the first point reaching it)."""
        if self.D is None:
            self.D = np.array(D, float)
            self.val = np.full(D.shape[0], -math.inf)
            self.pt = np.zeros((D.shape[0], 3))
        elif not np.array_equal(D, self.D):
            raise ValueError("the pool's directions are fixed by its first support query")
        if self.pending:
            pts = np.vstack(self.pending)
            self.pending = []
            self.count += pts.shape[0]
            for lo in range(0, pts.shape[0], self.BLOCK):
                blk = pts[lo:lo + self.BLOCK]
                v = blk @ self.D.T
                # the block's maxima, then the first point reaching it only in the directions
                # it improves (after the first blocks, few): argmax down all columns of v
                # cost 2-5x the rest (measured: 180,000 points, 200 directions)
                m = v.max(axis=0)
                cols = np.flatnonzero(m > self.val)
                if cols.size:
                    self.val[cols] = m[cols]
                    self.pt[cols] = blk[v[:, cols].argmax(axis=0)]
        return self.val.copy(), self.pt.copy()

    @property
    def size(self) -> int:
        return self.count + sum(p.shape[0] for p in self.pending)


class _Problem:
    """One (state, horizon, semantics): the rollouts, the limit margins and the pool of
    admissible positions found so far."""

    MEMO = 1024     # rollout results kept (evaluate_batch; ~10 MB at 1.0 s)

    def __init__(self, solver: TruthSolver, q0: np.ndarray, dq0: np.ndarray, horizon: float,
                 semantics: str) -> None:
        s = solver.settings
        self.solver, self.settings = solver, s
        self.q0, self.dq0, self.horizon, self.semantics = q0, dq0, horizon, semantics
        self.steps = steps_for(horizon, s.dt)
        self.K = s.segments if semantics == "any" else 1
        self.K = min(self.K, self.steps)
        n = solver.n
        self.n, self.P = n, self.K * n
        lim = solver.robot.limits
        self.tau_c = 0.5 * (np.asarray(lim.tau_max) + np.asarray(lim.tau_min))
        self.tau_h = 0.5 * (np.asarray(lim.tau_max) - np.asarray(lim.tau_min))
        self.q_lo, self.q_hi = np.asarray(lim.q_min, float), np.asarray(lim.q_max, float)
        self.v_lo, self.v_hi = np.asarray(lim.dq_min, float), np.asarray(lim.dq_max, float)
        self.constrained = semantics != "clamp"
        self.rows = max(1, min(int(s.rows), self.steps))
        seg = segment_of_step(self.steps, self.K)
        self.segment_steps = [np.flatnonzero(seg == j) for j in range(self.K)]
        self.n_rows = 4 * n * (sum(min(self.rows, ks.size) for ks in self.segment_steps)
                               if self.K > 1 else self.rows)
        n_ = solver.n
        self.row_scale = np.concatenate([np.ones(2 * n_), 1.0 / self.v_hi, 1.0 / self.v_hi])
        self.x0 = solver.rollout.positions(q0[None])[0]
        # the objective's unit (m): the distance a_u t_h^2 / 2 covered at a_u = unit_accel
        self.unit = 0.5 * float(s.unit_accel) * horizon ** 2
        self.rollouts = 0
        self.solves = 0
        self.pool = _Pool(self.x0)
        #: the results of the last MEMO distinct profiles simulated: u.tobytes() -> (the
        #: evaluate_batch result, whether it joined the pool, simulated with derivatives)
        self.memo: OrderedDict[bytes, tuple[tuple | None, bool, bool]] = OrderedDict()
        self.lock = threading.RLock()   # the rollout (one Pinocchio data) is not thread-safe

    # -- torque profile <-> u --------------------------------------------------------------
    def taus(self, u: np.ndarray) -> np.ndarray:
        return self.tau_c + self.tau_h * np.asarray(u, float).reshape(self.K, self.n)

    def u_of(self, taus: np.ndarray) -> np.ndarray:
        t = np.broadcast_to(np.asarray(taus, float), (self.K, self.n))
        return np.clip((t - self.tau_c) / self.tau_h, -1.0, 1.0).reshape(-1)

    # -- rollouts with sensitivities, batched over the solves in flight ----------------------
    def evaluate_batch(self, U: np.ndarray, grads=True, admit=True) -> list[tuple | None]:
        """One batched rollout of the rows of U (B, P): per row (x (N+1, 3), dx_N/du (3, P),
        margins (M,), dmargins/du (M, P), violation), or None when that simulation diverged.
        ``grads``: True, False or a (B,) mask of the rows that need the derivatives (the
        others' are None: their rollout runs without sensitivities, a third of the cost, with
        bit for bit the same x, margins and violation, ``Rollout.simulate``'s
        ``like_sensitivities``). Admissible rows join the pool of truth positions (in row
        order: deterministic) when ``admit`` (True, False or a (B,) mask).

        A row whose u was simulated in the last ``MEMO`` distinct profiles (with the
        derivatives when it needs them) is not simulated again: its result is the kept one
        (a row's rollout and margins do not depend on the rest of its batch, so it is bit for
        bit what a new rollout would give; 14 % of the rollouts with derivatives at 0.25 s, 7 %
        at 1.0 s: starts shared by neighbouring directions, two solves asking for the same
        point in one batch), and a profile joins the pool once."""
        U = np.atleast_2d(np.asarray(U, float))
        B = U.shape[0]
        need = np.broadcast_to(np.asarray(grads, bool), (B,))
        wants = np.broadcast_to(np.asarray(admit, bool), (B,))
        keys = [U[b].tobytes() for b in range(B)]
        first: dict[bytes, int] = {}          # each profile to simulate: its first row
        sens: dict[bytes, bool] = {}          # ... and whether with the derivatives
        plain: dict[bytes, int] = {}          # ... and its first row without them
        for b, key in enumerate(keys):
            kept = self.memo.get(key)
            if kept is not None and (kept[2] if need[b] else not kept[2] or kept[0] is not None):
                continue   # (a None of a rollout with derivatives may be finite without them)
            first.setdefault(key, b)
            sens[key] = sens.get(key, False) or bool(need[b])
            if not need[b]:
                plain.setdefault(key, b)
        for want in (True, False):
            rows = np.array([b for key, b in first.items() if sens[key] == want], int)
            self._simulate(U, keys, rows, want)
        # a profile asked for with and without the derivatives in this batch was simulated once,
        # with them: where their rollout is None (non-finite derivatives) its values may still
        # be finite, so the rows without them get their own rollout, as in a batch of their own
        redo = {key: b for key, b in plain.items() if sens[key] and self.memo[key][0] is None}
        values = dict(zip(redo, self._simulate(U, keys, np.array(list(redo.values()), int),
                                               False, keep=False)))
        out: list[tuple | None] = []
        for b, key in enumerate(keys):
            res, admitted, with_sens = self.memo[key]
            self.memo.move_to_end(key)
            if not need[b] and key in values:
                res = values[key]
            if wants[b] and not admitted and self.admit(res):
                self.memo[key] = (self.memo[key][0], True, with_sens)
            out.append(res)
        while len(self.memo) > self.MEMO:     # the least recently used go
            self.memo.popitem(last=False)
        return out

    def _simulate(self, U: np.ndarray, keys: list[bytes], rows: np.ndarray, grads: bool,
                  keep: bool = True) -> list[tuple | None]:
        """The rollout results of the rows ``rows`` of U (one batched rollout, with or without
        the derivatives); ``keep``: into the memo (keys[r] -> (result, whether it joined the
        pool: kept from an earlier entry, with the derivatives: ``grads``))."""
        if not rows.size:
            return []
        if grads:
            self.rollouts += rows.size
        with self.lock:
            traj = self.solver.rollout.simulate(
                self.q0, self.dq0,
                self.tau_c + self.tau_h * U[rows].reshape(rows.size, self.K, self.n),
                self.horizon, self.semantics, sensitivities=grads,
                like_sensitivities=not grads)
        results = self._margins(traj, grads)
        if keep:
            for r, res in zip(rows, results):
                old = self.memo.pop(keys[r], None)
                self.memo[keys[r]] = (res, old is not None and old[1], grads)
        return results

    def _margins(self, traj: Trajectory, grads: bool = True) -> list[tuple | None]:
        gain = np.tile(self.tau_h, self.K)                            # d tau / d u
        B = traj.x.shape[0]
        x = traj.x
        finite = ~traj.diverged & np.isfinite(x).all(axis=(1, 2))
        dx = traj.sens_x[:, -1] * gain if grads else None
        if dx is not None:
            finite &= np.isfinite(dx).all(axis=(1, 2))
        if not self.constrained:
            none_m, none_g = np.zeros(0), np.zeros((0, self.P))
            return [(x[b], None if dx is None else dx[b], none_m, none_g if grads else None,
                     0.0) if finite[b] else None for b in range(B)]
        # margins -g_k of steps 1..N (B, N, 4n): rad for positions, velocities as a share of the
        # velocity limit; per joint and bound only the `rows` smallest over the trajectory (of
        # each segment for a profile; the near-active steps, in margin order): few rows, and the
        # steps next to the binding one are in the QP, so a switch of the binding step is seen
        # before it happens
        m = -traj.residuals()[:, 1:] * self.row_scale
        finite &= np.isfinite(m).all(axis=(1, 2))
        k = self._row_steps(m)
        margins = np.take_along_axis(m, k, axis=1).reshape(B, -1)
        viol = np.maximum(0.0, -m.min(axis=(1, 2)))
        if dx is None:
            return [(x[b], None, margins[b], None, float(viol[b])) if finite[b] else None
                    for b in range(B)]
        # their gradients, gathered from the sensitivities of the selected steps only (the
        # Jacobian of every step, Trajectory.residual_jacobians, is ~N/rows times larger):
        # the rows (+-S^q, +-S^v) of residual_jacobians, scaled the same way
        n = self.n
        kk = k + 1                                                       # steps 1..N
        bb = np.arange(B)[:, None, None]
        jj = np.arange(n)[None, None, :]
        sq, sv = traj.sens_q, traj.sens_dq
        raw = np.concatenate([sq[bb, kk[:, :, :n], jj], -sq[bb, kk[:, :, n:2 * n], jj],
                              sv[bb, kk[:, :, 2 * n:3 * n], jj], -sv[bb, kk[:, :, 3 * n:], jj]],
                             axis=2)                                      # (B, r, 4n, P)
        dm = (-raw * (self.row_scale[:, None] * gain)).reshape(B, -1, self.P)
        finite &= np.isfinite(dm).all(axis=(1, 2))
        return [(x[b], dx[b], margins[b], dm[b], float(viol[b])) if finite[b] else None
                for b in range(B)]

    def _row_steps(self, m: np.ndarray) -> np.ndarray:
        """The steps (indices into m's axis 1) of the limit rows, (B, R, 4n): per joint and
        bound the ``rows`` smallest margins over the trajectory, in margin order; for a profile
        (K > 1) the ``rows`` smallest among each segment's own steps instead (K rows per joint
        and bound): from a constant-torque optimum, whose velocities grow to their limits at
        the last steps, the rows over the whole trajectory are all there, and a step that
        speeds the first segment up (reach the limit early, then hold it: up to twice the
        distance) breaks limits at steps the QP does not see, so SLSQP never leaves the
        constant torque (measured, TRUTH_VERSION["any"] 3: docs/EVALUATION.md)."""
        if self.K > 1:
            parts = [self._smallest(m[:, ks], ks) for ks in self.segment_steps]
            return np.concatenate(parts, axis=1)
        return self._smallest(m, np.arange(m.shape[1]))

    def _smallest(self, m: np.ndarray, steps: np.ndarray) -> np.ndarray:
        r = self.rows
        if r < m.shape[1]:
            k = self._smallest_distinct(m, r)
            if k is not None:
                return steps[k]
            k = np.argpartition(m, r - 1, axis=1)[:, :r]                 # (B, r, 4n)
            k = np.take_along_axis(k, np.argsort(np.take_along_axis(m, k, axis=1), axis=1), 1)
        else:
            k = np.broadcast_to(np.arange(m.shape[1])[None, :, None], m.shape)
        return steps[k]

    @staticmethod
    def _smallest_distinct(m: np.ndarray, r: int) -> np.ndarray | None:
        """The indices along axis 1 of the r smallest of m (B, S, C), r < S, in increasing
        order, by r + 1 successive argmins; None unless every value is finite and, in every
        column, the r + 1 smallest are distinct: then those r are one set in one order, so
        this equals argpartition + argsort (``_smallest``) bit for bit, at 0.4 of their cost
        (measured: (8, 200, 28), 1.44 -> 0.58 ms; numpy's partition along a middle axis
        copies every column)."""
        if not np.isfinite(m).all():
            return None
        B, S, C = m.shape
        w = np.array(m, float, order="C")
        flat = w.reshape(-1)
        base = np.arange(B)[:, None] * (S * C) + np.arange(C)[None, :]      # (B, C)
        ks, vals = [], []
        for _ in range(r + 1):
            a = w.argmin(axis=1)                                             # (B, C)
            at = base + a * C
            vals.append(flat[at])
            ks.append(a)
            flat[at] = np.inf
        if not all((hi > lo).all() for lo, hi in itertools.pairwise(vals)):
            return None
        return np.stack(ks[:r], axis=1)

    # -- the pool of admissible positions ---------------------------------------------------
    def admit(self, result) -> bool:
        if result is None or result[4] > self.settings.feasibility_tol:
            return False
        self.pool.add(result[0][1:])
        return True

    # -- SLSQP solves in lockstep ----------------------------------------------------------------
    def solve_many(self, tasks: list[tuple[np.ndarray, np.ndarray]],
                   refine: bool = False) -> list[tuple]:
        """Solve every task (d, u0) (``solve``, with ``refine``), ``settings.batch`` at a time
        in lockstep: each solve runs in its own thread, and once every solve in flight waits for
        a rollout they are all simulated in one batched call (``evaluate_batch``).
        Deterministic: a batch is the same set of iterates whatever the thread timing, simulated
        in task order."""
        out: list[tuple] = []
        W = max(1, int(self.settings.batch))
        for lo in range(0, len(tasks), W):
            chunk = tasks[lo:lo + W]
            if len(chunk) == 1:
                out.append(self.solve(chunk[0][0], chunk[0][1], self._direct, refine))
                continue
            out.extend(_Lockstep(self, chunk, refine).run())
        return out

    def _direct(self, u: np.ndarray, grads: bool = True, admit: bool = True) -> tuple | None:
        return self.evaluate_batch(u[None], grads, admit)[0]

    # -- one SLSQP solve in direction d from u0 ------------------------------------------------
    def solve(self, d: np.ndarray, u0: np.ndarray, evaluate, refine: bool = False) -> tuple[
            float, np.ndarray, np.ndarray | None]:
        """(best admissible d.x_N visited [m], its u, its x_N); -inf when none was admissible.
        ``evaluate(u, grads, admit)`` gives the rollout result of u (``evaluate_batch``'s
        row): SLSQP asks for the derivatives only at the points it accepts (about half of
        the points it visits, the others line-search trials), so a point is first simulated
        without them, then again with them (not joining the pool twice) when asked.

        Profiles (K > 1) are first optimised as constant torques (7 variables: the admissible
        problem, whose optimum is a feasible profile), then segment by segment from there, so
        the `any` truth is never below the constant-torque one. ``refine`` (the refinement
        rounds, whose u0 is a neighbour's profile): also segment by segment from u0 itself,
        which the tying (its mean torque) would throw away; the best of both."""
        if self.K == 1:
            return self._solve(d, u0, False, evaluate)
        direct = self._solve(d, u0, False, evaluate) if refine else None
        tied = self._solve(d, u0, True, evaluate)
        free = self._solve(d, tied[1], False, evaluate)
        return max((r for r in (direct, free, tied) if r is not None), key=lambda r: r[0])

    def _solve(self, d: np.ndarray, u0: np.ndarray, tied: bool, evaluate) -> tuple[
            float, np.ndarray, np.ndarray | None]:
        """One SLSQP run; ``tied``: the K segments share one torque (u = T v)."""
        T = np.tile(np.eye(self.n), (self.K, 1)) if tied else np.eye(self.P)
        if tied:
            u0 = np.tile(np.asarray(u0, float).reshape(self.K, self.n).mean(axis=0), self.K)
        best: list = [-math.inf, np.asarray(u0, float), None]
        cache: list = [None, None]      # the last point visited (its key) and its result
        scale = 1.0 / self.unit
        self.solves += 1
        tol = self.settings.feasibility_tol

        def visit(u, grads=False):
            key = np.asarray(u, float).tobytes()
            if key == cache[0]:
                res = cache[1]
                if grads and res is not None and res[1] is None:   # now with the derivatives
                    cache[1] = evaluate(np.asarray(u, float), True, False)
                return cache[1]
            res = evaluate(np.asarray(u, float), grads, True)
            cache[0], cache[1] = key, res
            if res is not None and res[4] <= tol:
                val = float(d @ res[0][-1])
                if val > best[0]:
                    best[0], best[1], best[2] = val, np.array(u, float), res[0][-1].copy()
            return res

        def fun(v):
            res = visit(T @ v)
            return 1e6 if res is None else -scale * float(d @ (res[0][-1] - self.x0))

        def jac(v):
            res = visit(T @ v, True)
            return np.zeros(T.shape[1]) if res is None else -scale * (d @ res[1]) @ T

        cons = []
        if self.constrained:
            # rows in 1e-3 units (mrad, per mille of the velocity limit), tightened by
            # feasibility_tol: SLSQP ends within ftol of its rows, so its end point is admissible
            rows = self.n_rows
            tight = 1e3 * tol

            def cfun(v):
                res = visit(T @ v)
                return -np.ones(rows) if res is None else 1e3 * res[2] - tight

            def cjac(v):
                res = visit(T @ v, True)
                return np.zeros((rows, T.shape[1])) if res is None else 1e3 * res[3] @ T
            cons = [{"type": "ineq", "fun": cfun, "jac": cjac}]
        v0 = best[1][:self.n] if tied else best[1]
        maxiter = int(self.settings.maxiter)
        if self.K > 1 and not tied:
            maxiter = max(maxiter, PROFILE_MAXITER)
        try:
            u_end = T @ minimize(fun, v0, jac=jac, bounds=[(-1.0, 1.0)] * T.shape[1],
                                 constraints=cons, method="SLSQP",
                                 options={"maxiter": maxiter,
                                          "ftol": self.settings.ftol}).x
        except (ValueError, ArithmeticError):  # an optimiser failure: keep what was visited
            u_end = None
        if u_end is not None and self.constrained:
            res = visit(u_end)
            if res is not None and res[4] > tol and float(d @ res[0][-1]) > best[0]:
                # SLSQP may end just outside the limits: the admissible point on the way back
                # to the holding torque (the largest admissible scaling, one batched rollout)
                with self.lock:
                    repaired = self.solver.repair(self, u_end)
                if repaired is not None:
                    visit(repaired)
        return best[0], best[1], best[2]


class _Lockstep:
    """Runs solves in threads that meet at every rollout: the last one to ask simulates all the
    pending iterates in one batch (in task order) and wakes the others."""

    def __init__(self, prob: _Problem, tasks: list[tuple[np.ndarray, np.ndarray]],
                 refine: bool = False) -> None:
        self.prob, self.tasks, self.refine = prob, tasks, refine
        self.cond = threading.Condition(prob.lock)
        self.alive = len(tasks)
        self.pending: dict[int, tuple[np.ndarray, bool, bool]] = {}   # (u, grads, admit)
        self.results: dict[int, tuple | None] = {}
        self.outputs: list = [None] * len(tasks)
        self.errors: list[BaseException] = []

    def _flush(self) -> None:
        idx = sorted(self.pending)
        try:
            rows = [self.pending[i] for i in idx]
            res = self.prob.evaluate_batch(np.stack([r[0] for r in rows]),   # in task order
                                           np.array([r[1] for r in rows]),
                                           np.array([r[2] for r in rows]))
        except BaseException as exc:    # handed to every waiting solve, re-raised by run()
            self.errors.append(exc)
            res = [None] * len(idx)
        self.pending.clear()
        self.results.update(zip(idx, res))
        self.cond.notify_all()

    def evaluate(self, i: int, u: np.ndarray, grads: bool = True,
                 admit: bool = True) -> tuple | None:
        with self.cond:
            self.pending[i] = (u, grads, admit)
            if len(self.pending) == self.alive:
                self._flush()
            while i not in self.results:
                self.cond.wait()
            return self.results.pop(i)

    def _worker(self, i: int) -> None:
        d, u0 = self.tasks[i]
        try:
            self.outputs[i] = self.prob.solve(
                d, u0, lambda u, g=True, a=True: self.evaluate(i, u, g, a), self.refine)
        except BaseException as exc:
            self.errors.append(exc)
            self.outputs[i] = (-math.inf, np.asarray(u0, float), None)
        finally:
            with self.cond:
                self.alive -= 1
                if self.alive and len(self.pending) == self.alive:
                    self._flush()

    def run(self) -> list[tuple]:
        threads = [threading.Thread(target=self._worker, args=(i,), daemon=True)
                   for i in range(len(self.tasks))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if self.errors:
            raise self.errors[0]
        return self.outputs


class TruthSolver:
    """Computes ground truths for one robot (one instance per process; see the module doc)."""

    #: the scalings a of ``repair``, tau_d + a (tau - tau_d), the largest admissible wins
    REPAIR_SCALES = np.array([1.0, 0.995, 0.99, 0.98, 0.96, 0.93, 0.9, 0.85, 0.8, 0.7, 0.5, 0.3])

    def __init__(self, robot: RobotModel | None = None,
                 settings: TruthSettings | None = None) -> None:
        self.robot = robot or RobotModel.panda()
        self.settings = settings or TruthSettings()
        self.n = self.robot.n
        single_threaded_blas()
        self.rollout = Rollout(self.robot, self.settings.dt)
        self._model = self.robot.model
        self._data = self._model.createData()

    # -- helpers -------------------------------------------------------------------------------
    def _holding_torque(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """tau_d = C(q, dq) dq + g(q): the torque of zero acceleration at the start."""
        import pinocchio as pin
        return np.array(pin.rnea(self._model, self._data, q, dq, np.zeros(self.n)), float)

    def _first_step_feasible(self, prob: _Problem) -> str | None:
        """None when some torque in the box keeps step 1 within the limits, else why not.

        Step 1 is affine in tau (w = M^-1 (tau - tau_d), q_1 = q + dq dt + w dt^2/2,
        dq_1 = dq + w dt): an exact LP, so a "no" certifies the admissible set empty."""
        import pinocchio as pin
        dt, q, dq = self.settings.dt, prob.q0, prob.dq0
        M = np.array(pin.crba(self._model, self._data, q), float)
        M = np.triu(M) + np.triu(M, 1).T
        tau_d = self._holding_torque(q, dq)
        lim = self.robot.limits
        lo = np.maximum((prob.q_lo - q - dq * dt) * 2 / dt ** 2, (prob.v_lo - dq) / dt)
        hi = np.minimum((prob.q_hi - q - dq * dt) * 2 / dt ** 2, (prob.v_hi - dq) / dt)
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            return f"joint {int(bad[0]) + 1} cannot stay within its limits in the first step"
        A = np.vstack([M, -M])
        b = np.concatenate([np.asarray(lim.tau_max) - tau_d, tau_d - np.asarray(lim.tau_min)])
        res = linprog(np.zeros(self.n), A_ub=A, b_ub=b, bounds=list(zip(lo, hi)),
                      method="highs")
        if res.status == 2:
            return ("no torque in the torque box keeps the positions and velocities within "
                    "their limits in the first step")
        return None

    def _admissible_batch(self, prob: _Problem, profiles: np.ndarray) -> tuple[np.ndarray,
                                                                               np.ndarray]:
        """Which profiles (B, K, n) are admissible, and their end positions (B, 3) (one batched
        rollout without sensitivities; diverged rows are flagged, never admissible)."""
        traj = self.rollout.simulate(prob.q0, prob.dq0, profiles, prob.horizon, prob.semantics,
                                     positions="last")
        return traj.admissible(self.settings.feasibility_tol), traj.x[:, -1]

    def _corner_starts(self, prob: _Problem, tau_d: np.ndarray,
                       rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The corners of the torque box (all 2^n, or 256 random ones for n > 8) as constant
        profiles made admissible by scaling toward tau_d: u (C, P) and end points (C, 3)."""
        n = self.n
        if n <= 8:
            signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
        else:
            signs = rng.choice((-1.0, 1.0), size=(256, n))
        prof = np.repeat((prob.tau_c + prob.tau_h * signs)[:, None, :], prob.K, axis=1)
        prof = self._scaled_admissible(prob, prof, tau_d)
        if prof.shape[0] == 0:
            return np.zeros((0, prob.P)), np.zeros((0, 3))
        _, ends = self._trajectory_points(prob, prof)
        return np.stack([prob.u_of(p) for p in prof]), ends

    def repair(self, prob: _Problem, u: np.ndarray) -> np.ndarray | None:
        """The admissible profile nearest to u along the way back to the holding torque."""
        tau_d = self._holding_torque(prob.q0, prob.dq0)
        prof = prob.taus(u)[None]
        # the scalings a walked down 3 at a time, stopping at the first group with an
        # admissible one (a row's rollout does not depend on its batch: the same answer as
        # all 12 in one batch, with 3-6 rollouts instead of 12 where SLSQP ended just outside)
        for lo in range(0, self.REPAIR_SCALES.size, 3):
            alphas = self.REPAIR_SCALES[lo:lo + 3]
            cand = tau_d + alphas[:, None, None] * (prof - tau_d)
            ok, _ = self._admissible_batch(prob, cand)
            if ok.any():
                return prob.u_of(cand[int(ok.argmax())])
        return None

    def _scaled_admissible(self, prob: _Problem, profiles: np.ndarray, tau_d: np.ndarray,
                           keep_order: bool = False) -> np.ndarray:
        """Each profile (B, K, n) scaled toward the holding torque, tau_d + a (tau - tau_d), with
        the largest a of a fixed grid that is admissible; rows with none are NaN (dropped
        unless ``keep_order``). The grid is walked down one value at a time, simulating only
        the rows still without an admissible scaling."""
        if not prob.constrained:
            return profiles
        out = np.full_like(np.asarray(profiles, float), np.nan)
        left = np.arange(profiles.shape[0])
        for a in (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05, 0.02, 0.0):
            if not left.size:
                break
            cand = tau_d + a * (profiles[left] - tau_d)
            ok, _ = self._admissible_batch(prob, cand)
            out[left[ok]] = cand[ok]
            left = left[~ok]
        found = np.isfinite(out).all(axis=(1, 2))
        return out if keep_order else out[found]

    # -- the ground truth ------------------------------------------------------------------------
    def solve(self, q, dq, horizon: float, semantics: str = DEFAULT_SEMANTICS,
              linear: Polytope | None = None, seed: int = 0,
              rotate: bool = False) -> GroundTruth:
        """The ground truth at (q, dq) for ``horizon`` under ``semantics``.

        ``linear``: the linear model's polytope at the same state and horizon (its vertex torques
        are the LP starts; without it the starts are the neighbours' and random ones).
        ``seed``: the random starts and interior samples; ``rotate``: turn the direction set by a
        random rotation of that seed (an independent set of directions). Raises TruthError on bad
        input;
        numeric trouble gives a GroundTruth with status EMPTY or FAILED, never NaN.
        """
        t0 = time.perf_counter(), time.process_time()
        if semantics not in SEMANTICS:
            raise TruthError(f"semantics must be one of {SEMANTICS}, got {semantics!r}")
        q = np.asarray(q, float).reshape(-1)
        dq = np.asarray(dq, float).reshape(-1)
        if q.shape != (self.n,) or dq.shape != (self.n,) or not (
                np.isfinite(q).all() and np.isfinite(dq).all()):
            raise TruthError(f"q and dq must be {self.n} finite numbers")
        try:
            prob = _Problem(self, q, dq, float(horizon), semantics)
        except SimulationError as exc:
            raise TruthError(str(exc)) from exc
        out = GroundTruth(semantics=semantics, horizon=float(horizon), status="FAILED")
        if prob.constrained:
            viol = np.concatenate([q - prob.q_hi, prob.q_lo - q, dq - prob.v_hi, prob.v_lo - dq])
            if viol.max() > self.settings.feasibility_tol:
                out.status, out.reason = "EMPTY", "the start state violates the joint limits"
                return self._finish(out, prob, t0)
            why = self._first_step_feasible(prob)
            if why is not None:
                out.status, out.reason = "EMPTY", why
                return self._finish(out, prob, t0)
        rng = np.random.default_rng([int(seed), 7])
        D = fibonacci_directions(self.settings.directions)
        if rotate:
            Qr, Rr = np.linalg.qr(rng.normal(size=(3, 3)))
            D = D @ (Qr * np.sign(np.diag(Rr))).T
        self._search(prob, out, linear, rng, D)
        return self._finish(out, prob, t0)

    def refine(self, truth: GroundTruth, q: np.ndarray, dq: np.ndarray,
               rounds: int, stop_mm: float = 0.1) -> GroundTruth:
        """``rounds`` more refinement rounds continuing ``truth`` (computed by this solver's
        settings at (q, dq)): resumable, so a cached truth can grow without being computed
        again.

        A truth whose last round gained less than ``stop_mm`` (``last_round_gain_mm``; the
        search's own rule: 0.1 mm) stopped on its own: it is returned as it is (the same
        object, bit for bit); with ``settings.rounds`` 0 no round ran, so the rounds start.
        Otherwise its round limit stopped it: the rounds continue from its
        state, i.e. per direction its profile (simulated again: the same end point and value,
        -inf where it is not admissible) and a pool of its support points (the same support),
        and stop once a round adds less than ``stop_mm`` to every support value (or after
        ``rounds``; ``extra_rounds`` counts the rounds run over all calls). The result keeps the
        interior samples and the restart spread; support values only grow; its
        ``last_round_gain_mm`` is that of the last round run (the convergence to report),
        rollouts, solves, compute_s and cpu_s add this call's. Calling it again continues
        further (one round per call gives each round's gain). The profiles are stored as
        torques, so their u = (tau - tau_c) / tau_h may differ from the solver's in the last
        bit: a continued round is not bit for bit the same round of one longer search."""
        t0 = time.perf_counter(), time.process_time()
        # a truth of a solver without rounds reports a gain of 0 without having run one
        if (not truth.ok or int(rounds) <= 0
                or (self.settings.rounds > 0 and truth.last_round_gain_mm < stop_mm)):
            return truth
        q = np.asarray(q, float).reshape(-1)
        dq = np.asarray(dq, float).reshape(-1)
        try:
            prob = _Problem(self, q, dq, truth.horizon, truth.semantics)
        except SimulationError as exc:
            raise TruthError(str(exc)) from exc
        D = np.asarray(truth.directions, float)
        if truth.profiles.shape != (D.shape[0], prob.K, self.n):
            raise TruthError(f"the truth's profiles {truth.profiles.shape} do not fit this "
                             f"solver ({D.shape[0]} directions, {prob.K} x {self.n})")
        s = self.settings
        U = np.stack([prob.u_of(p) for p in truth.profiles])
        val = np.full(D.shape[0], -math.inf)
        ends = np.tile(prob.x0, (D.shape[0], 1))
        for lo in range(0, D.shape[0], max(1, int(s.batch))):
            rows = prob.evaluate_batch(U[lo:lo + s.batch], False, False)
            for i, res in enumerate(rows, lo):
                if res is not None and res[4] <= s.feasibility_tol:
                    val[i], ends[i] = float(D[i] @ res[0][-1]), res[0][-1].copy()
        prob.pool.add(np.asarray(truth.support_points, float))
        nbr = np.argsort(-(D @ D.T), axis=1)[:, 1:s.neighbours + 1]
        gains, done = self._rounds(prob, D, nbr, val, U, ends, int(rounds), stop_mm / 1e3)
        support, points = prob.pool.support(D)
        out = dataclasses.replace(
            truth, support_values=support, support_points=points,
            profiles=np.stack([prob.taus(u) for u in U]),
            points=np.vstack([points, truth.interior_points]),
            last_round_gain_mm=float(gains.max()) * 1e3,
            last_round_gain_median_mm=float(np.median(gains)) * 1e3,
            extra_rounds=truth.extra_rounds + done)
        out.hull = convex_hull(out.points)
        self._finish(out, prob, t0)
        out.rollouts += truth.rollouts
        out.solves += truth.solves
        out.compute_s += truth.compute_s
        out.cpu_s += truth.cpu_s
        return out

    def _search(self, prob: _Problem, out: GroundTruth, linear: Polytope | None,
                rng: np.random.Generator, D: np.ndarray) -> None:
        s = self.settings
        tau_d = self._holding_torque(prob.q0, prob.dq0)
        n_dir = D.shape[0]
        # candidate starts, each with its end point (so picking the best along d is free):
        # the LP optimum per direction (the linear model's vertex torque, made admissible),
        # random admissible profiles (also the interior samples), the solved neighbours
        lp_u = np.full((n_dir, prob.P), np.nan)
        lp_end = np.full((n_dir, 3), np.nan)
        if linear is not None and linear.ok and linear.torques.shape[0]:
            best_v = (D @ linear.vertices.T).argmax(axis=1)
            uniq, inv = np.unique(best_v, return_inverse=True)
            lo, hi = np.asarray(self.robot.limits.tau_min), np.asarray(self.robot.limits.tau_max)
            prof = np.clip(np.repeat(linear.torques[uniq][:, None, :], prob.K, axis=1), lo, hi)
            prof = self._scaled_admissible(prob, prof, tau_d, keep_order=True)
            good = np.isfinite(prof).all(axis=(1, 2))
            if good.any():
                _, lp_ends = self._trajectory_points(prob, prof[good])
                rows = np.full((prof.shape[0], 3), np.nan)
                rows[good] = lp_ends
                for j in np.flatnonzero(good):
                    lp_u[inv == j] = prob.u_of(prof[j])
                    lp_end[inv == j] = rows[j]
        # full-effort starts: every corner of the torque box (each joint at one of its limits:
        # which way each joint goes is the combinatorial part a local optimiser cannot find),
        # scaled like the LP ones
        corner_u, corner_end = self._corner_starts(prob, tau_d, rng)
        rand = prob.tau_c + prob.tau_h * rng.uniform(
            -1, 1, size=(max(1, -(-s.interior // 4)), prob.K, self.n))
        interior = self._scaled_admissible(prob, rand, tau_d)
        interior = interior[np.isfinite(interior).all(axis=(1, 2))]
        if interior.shape[0]:
            inner_pts, inner_ends = self._trajectory_points(prob, interior)
        else:
            inner_pts, inner_ends = np.zeros((0, 3)), np.zeros((0, 3))
        hold = prob.u_of(np.broadcast_to(tau_d, (prob.K, self.n)))
        # first pass, directions in spiral order, `batch` at a time (a wave), each from its best
        # start among the ones above and the neighbours solved in the waves before
        nbr = np.argsort(-(D @ D.T), axis=1)[:, 1:s.neighbours + 1]
        val = np.full(n_dir, -math.inf)
        U = np.tile(hold, (n_dir, 1))
        ends = np.tile(prob.x0, (n_dir, 1))

        def first_start(i: int) -> np.ndarray:
            cands: list[tuple[float, np.ndarray]] = [(float(D[i] @ prob.x0), hold)]
            if np.isfinite(lp_u[i]).all():
                cands.append((float(D[i] @ lp_end[i]), lp_u[i]))
            if corner_end.shape[0]:
                k = int((corner_end @ D[i]).argmax())
                cands.append((float(D[i] @ corner_end[k]), corner_u[k]))
            if inner_ends.shape[0]:
                k = int((inner_ends @ D[i]).argmax())
                cands.append((float(D[i] @ inner_ends[k]), prob.u_of(interior[k])))
            cands += [(float(D[i] @ ends[j]), U[j]) for j in nbr[i] if math.isfinite(val[j])]
            return max(cands, key=lambda c: c[0])[1]

        W = max(1, int(s.batch))
        for lo in range(0, n_dir, W):
            idx = list(range(lo, min(n_dir, lo + W)))
            self._take(val, U, ends, idx, prob.solve_many([(D[i], first_start(i)) for i in idx]))
        if prob.semantics == "clamp" and s.polish:
            self._polish(prob, D, val, U, ends)
        # refinement rounds: restart a direction from a neighbour whose end point beats its own
        gains, _ = self._rounds(prob, D, nbr, val, U, ends, s.rounds)
        # restarts from random admissible starts: the spread between local optima
        spreads = []
        if s.restarts and interior.shape[0]:
            idx = list(range(0, n_dir, s.restart_every))
            tasks = [(D[i], prob.u_of(interior[rng.integers(interior.shape[0])]))
                     for i in idx for _ in range(s.restarts)]
            res = prob.solve_many(tasks)
            for a, i in enumerate(idx):
                mine = res[a * s.restarts:(a + 1) * s.restarts]
                vals = [val[i]] + [v for v, _, _ in mine]
                self._take(val, U, ends, [i] * len(mine), mine)
                finite = [x for x in vals if math.isfinite(x)]
                if len(finite) > 1:
                    spreads.append(max(finite) - min(finite))
        support, support_points = prob.pool.support(D)
        if not np.isfinite(val).any() and prob.pool.size <= 1:
            out.status = "FAILED"
            out.reason = ("no admissible torque found (the first step is feasible, so the set is "
                          "not certified empty)")
            return
        out.directions, out.support_values = D, support
        out.support_points = support_points
        out.profiles = np.stack([prob.taus(u) for u in U])
        out.interior_points = np.vstack([inner_pts, prob.x0[None, :]])
        out.points = np.vstack([out.support_points, out.interior_points])
        out.last_round_gain_mm = float(gains.max()) * 1e3 if s.rounds else 0.0
        out.last_round_gain_median_mm = float(np.median(gains)) * 1e3 if s.rounds else 0.0
        if spreads:
            out.restart_spread_mm = float(np.median(spreads)) * 1e3
            out.restart_spread_max_mm = float(np.max(spreads)) * 1e3
        hull = convex_hull(out.points)
        out.hull = hull
        if hull.dimension < 3:
            out.status = "FAILED"
            out.reason = f"the truth points span dimension {hull.dimension} only"
        else:
            out.status, out.reason = "OK", ""

    def _rounds(self, prob: _Problem, D: np.ndarray, nbr: np.ndarray, val: np.ndarray,
                U: np.ndarray, ends: np.ndarray, rounds: int,
                stop: float = 1e-4) -> tuple[np.ndarray, int]:
        """At most ``rounds`` refinement rounds (stopping after one that adds less than
        ``stop`` (m; 0.1 mm) to every support value): every direction i with a neighbour j
        whose end point beats its own (d_i . x_j > val_i) is solved again from the best such
        neighbour's profile, ``settings.batch`` at a time; val, U and ends (per direction: its
        best end value, profile and end point) are updated in place. The gains of the last
        round run (m, per direction, of the pool's support) and the number of rounds run."""
        W = max(1, int(self.settings.batch))
        gains = np.zeros(D.shape[0])
        done = 0
        for r in range(rounds):   # until a round adds less than `stop` anywhere
            if r and gains.max() < stop:
                break
            before = self._support(prob, D)
            todo = [i for i in range(D.shape[0]) if any(
                math.isfinite(val[j]) and float(D[i] @ ends[j]) > val[i] + 1e-6 for j in nbr[i])]
            for lo in range(0, len(todo), W):
                idx, tasks = [], []
                for i in todo[lo:lo + W]:
                    j = max((j for j in nbr[i] if math.isfinite(val[j])),
                            key=lambda j: float(D[i] @ ends[j]), default=None)
                    if j is not None and float(D[i] @ ends[j]) > val[i] + 1e-6:
                        idx.append(i)
                        tasks.append((D[i], U[j]))
                self._take(val, U, ends, idx, prob.solve_many(tasks, refine=True))
            gains = np.maximum(self._support(prob, D) - before, 0.0)
            done += 1
        return gains, done

    def _polish(self, prob: _Problem, D: np.ndarray, val: np.ndarray, U: np.ndarray,
                ends: np.ndarray) -> None:
        """Compass search from every direction's solution, all directions in one batch per step.

        The clamp map is piecewise smooth: a saturated velocity or position has derivative 0,
        so where a joint saturates SLSQP's gradient sees nothing of what its torque still does
        through the coupling, and stalls on a flat piece. The polish needs no derivative: per
        direction, the 2P points u +- h e_j (clipped to the box) are simulated (plain rollouts,
        end positions only); the best one replaces u when it gains, else h halves, from 2 (a
        flip of one torque to its opposite bound: which way a joint pushes is what a local
        step cannot change) down to 1/64, or ``settings.polish`` steps. Every simulated end
        point joins the pool (all are reachable under clamp), so the support never
        decreases."""
        P = prob.P
        h = np.full(D.shape[0], 2.0)
        E = np.concatenate([np.eye(P), -np.eye(P)])                    # (2P, P)
        for _ in range(int(self.settings.polish)):
            act = np.flatnonzero(h >= 1.0 / 64)
            if not act.size:
                break
            cand = np.clip(U[act, None, :] + h[act, None, None] * E[None], -1.0, 1.0)
            flat = cand.reshape(-1, P)
            ok, xN = self._admissible_batch(
                prob, prob.tau_c + prob.tau_h * flat.reshape(-1, prob.K, self.n))
            prob.pool.add(xN[ok])
            v = np.einsum("ak,ack->ac", D[act], xN.reshape(act.size, 2 * P, 3))
            v[~ok.reshape(act.size, 2 * P)] = -math.inf
            b = v.argmax(axis=1)
            vb = v[np.arange(act.size), b]
            better = vb > val[act] + 1e-7
            moved = act[better]
            U[moved] = cand[better, b[better]]
            val[moved] = vb[better]
            ends[moved] = xN.reshape(act.size, 2 * P, 3)[better, b[better]]
            h[act[~better]] *= 0.5

    def _trajectory_points(self, prob: _Problem, profiles: np.ndarray) -> tuple[np.ndarray,
                                                                                np.ndarray]:
        """(positions at every few steps, end positions (B, 3)) of admissible profiles
        (B, K, n): the interior samples and the starts' end points."""
        traj = self.rollout.simulate(prob.q0, prob.dq0, profiles, prob.horizon, prob.semantics)
        at = np.unique(np.ceil(np.arange(1, 5) * prob.steps / 4).astype(int))
        return traj.x[:, at].reshape(-1, 3), traj.x[:, -1]

    @staticmethod
    def _take(val: np.ndarray, U: np.ndarray, ends: np.ndarray, idx,
              results: list[tuple]) -> None:
        """Per direction i of ``idx``, the solve result (value, u, end point) of ``results``
        replaces its best (val[i], U[i], ends[i]) when strictly better (in place)."""
        for i, (v, u, e) in zip(idx, results):
            if v > val[i]:
                val[i], U[i], ends[i] = v, u, e

    @staticmethod
    def _support(prob: _Problem, D: np.ndarray) -> np.ndarray:
        return prob.pool.support(D)[0]

    def _finish(self, out: GroundTruth, prob: _Problem, t0: tuple[float, float]) -> GroundTruth:
        out.rollouts, out.solves = prob.rollouts, prob.solves
        out.compute_s = time.perf_counter() - t0[0]
        out.cpu_s = time.process_time() - t0[1]
        if out.status != "OK":
            out.points = np.zeros((0, 3))
            out.hull = None
        return out


def linear_start(robot: RobotModel, q, dq, horizon: float) -> Polytope:
    """The linear model's polytope (the LP starts of the truth), cold and without time budget."""
    from reachable_space_ros.core.reachable_space import (
        ReachableSpaceComputer,
        ReachableSpaceOptions,
    )
    opts = ReachableSpaceOptions(horizon=horizon, warm_start=False, time_limit=None)
    return ReachableSpaceComputer(robot, opts).compute(q, dq)


__all__ = ["SEMANTICS", "DEFAULT_SEMANTICS", "TruthError", "TruthSettings", "GroundTruth",
           "TruthSolver", "fibonacci_directions", "linear_start", "Status"]
