"""Seeded property-based fuzz of the core (issue #11): random cases, checks against independent
ground-truth LPs written from eq. 7 (HiGHS via scipy on the torque variables, not the y form of
core/formulation.py), mesh, volume and limit checks.

Used by test/test_core_fuzz.py (a short run) and tools/fuzz_core.py (the long run).

Checks of one result (`check_case`):
- the computer returns (never raises), and never FAILED on these valid inputs;
- OK / DEGENERATE: every number finite, torques within the torque limits;
- certificate: for every probe direction u, h_P(u) - h_H(u) <= 1.01 max_gap + slack, h_P from
  the ground-truth LP, h_H the polytope's support; and h_H(u) <= h_P(u) + slack (an inner
  approximation: vertices are reachable);
- EMPTY: the ground-truth LP is infeasible (a set thinner than the relative tolerance of
  core/reachable_space.py may be called either way);
- OK meshes: no two vertices within 1e-9 m, each H-rep row has a triangle on its plane, every
  directed edge used once and its reverse once (closed, consistently wound), Euler
  characteristic 2, outward winding, volume equal to the one of qhull on the vertices.
"""
from __future__ import annotations

import dataclasses
import traceback
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from reachable_space_ros.core import (
    Payload,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
)
from reachable_space_ros.core.polytope import Status

#: absolute slack of the LP comparisons (m): a probe compares two LP answers (the ground
#: truth's and the tested backend's). It matters only where max_gap is ~1e-7 itself: on a
#: needle between two slabs 8e-8 and 3e-7 m thin the ground truth (HiGHS, tolerances 1e-10)
#: contradicted itself by 2.3e-7 m (its supports along 6 axes put the set in a box whose
#: support along a 7th direction it exceeded)
LP_SLACK = 5e-7
#: a set whose ground-truth LP is infeasible by less than this (m along the plane normals;
#: without planes: unit rows in tau) is a sliver that either answer (EMPTY or a flat polytope)
#: describes (core's EMPTY_TOLERANCE is relative to the rows in y: far smaller)
NEAR_EMPTY = 1e-6
#: the ground truth's HiGHS tolerances (tighter than its defaults, 1e-7)
_LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


@dataclass
class Case:
    """One fuzz input."""

    q: np.ndarray
    dq: np.ndarray
    horizon: float
    planes: np.ndarray | None       # (k, 4) rows a, b: a.x <= b
    backend: str = "native"
    kind: str = "frame"             # "frame" | "arm"
    payload: Payload | None = None
    warm_repeats: int = 0           # extra computations along a small perturbation (warm start)
    label: str = ""

    def describe(self) -> str:
        planes = None if self.planes is None else self.planes.tolist()
        return (f"{self.label}: q={self.q.tolist()} dq={self.dq.tolist()} horizon={self.horizon!r}"
                f" backend={self.backend} kind={self.kind} payload={self.payload} planes={planes}")


@dataclass
class Tally:
    """Counts of a fuzz run."""

    cases: int = 0
    results: int = 0
    statuses: dict = field(default_factory=dict)
    probes: int = 0
    cert_violations: int = 0
    failed: int = 0
    mesh_defects: int = 0
    volume_errors: int = 0
    limit_violations: int = 0
    inner_violations: int = 0
    empty_errors: int = 0
    exceptions: int = 0
    worst_ratio: float = 0.0        # max over probes of (h_P - h_H) / max_gap
    slowest_ms: float = 0.0         # slowest compute_ms of a result
    problems: list = field(default_factory=list)
    echo: bool = False              # print each problem when found (long runs)

    def add_problem(self, kind: str, case: Case, detail: str) -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        text = f"{kind}: {detail}\n    {case.describe()}"
        if self.echo:
            print(text, flush=True)
        if len(self.problems) < 50:
            self.problems.append(text)

    @property
    def bad(self) -> int:
        return (self.cert_violations + self.failed + self.mesh_defects + self.volume_errors
                + self.limit_violations + self.inner_violations + self.empty_errors
                + self.exceptions)

    def summary(self) -> str:
        return (f"cases {self.cases}, results {self.results}, statuses {self.statuses}, "
                f"probe LPs {self.probes}; certificate violations {self.cert_violations} "
                f"(worst (h_P - h_H) / max_gap {self.worst_ratio:.3f}), FAILED {self.failed}, "
                f"mesh defects {self.mesh_defects}, volume errors {self.volume_errors}, "
                f"limit violations {self.limit_violations}, inner violations "
                f"{self.inner_violations}, EMPTY errors {self.empty_errors}, exceptions "
                f"{self.exceptions}; slowest result {self.slowest_ms:.1f} ms")


class Truth:
    """Ground truth of one state: max u.x over {x = x_free + J s M^-1 (tau - tau_d)} with
    tau, the velocity and position lines of eq. 7 and the planes, on the torque variables."""

    def __init__(self, robot: RobotModel, q, dq, horizon: float, frames, offsets,
                 planes: np.ndarray | None) -> None:
        ev = StateEvaluator(robot)
        dyn = ev.evaluate(q, dq)
        ps = ev.points(frames, offsets)
        L = robot.limits
        t = horizon
        Minv = np.linalg.inv(dyn.M)
        self.n = robot.n
        # q_next = q + dq t + (t^2/2) Minv (tau - tau_d); dq_next = dq + t Minv (tau - tau_d)
        A_rows, b_rows = [], []
        for S, lo, hi in ((t * Minv, L.dq_min - dq, L.dq_max - dq),
                          (0.5 * t * t * Minv, L.q_min - q - dq * t, L.q_max - q - dq * t)):
            off = S @ dyn.tau_d
            A_rows += [S, -S]
            b_rows += [hi + off, -(lo + off)]
        self.A_base = np.vstack(A_rows)
        self.b_base = np.concatenate(b_rows)
        self.bounds = list(zip(L.tau_min, L.tau_max))
        self.k = 0 if planes is None else len(planes)
        self.planes = planes
        self.points = []
        for i in range(len(ps)):
            Jy = ps.J[i] @ (0.5 * t * t * Minv)          # x = x_free + Jy (tau - tau_d)
            x0 = ps.free_positions(t)[i] - Jy @ dyn.tau_d
            A, b = self.A_base, self.b_base
            if planes is not None and len(planes):
                A = np.vstack([A, planes[:, :3] @ Jy])
                b = np.concatenate([b, planes[:, 3] - planes[:, :3] @ x0])
            scale = np.maximum(np.linalg.norm(A, axis=1), 1e-300)
            self.points.append((Jy, x0, A / scale[:, None], b / scale))

    def support(self, u: np.ndarray) -> float:
        """h_P(u) (max over the points: the envelope's support); -inf if every set is empty."""
        best = -np.inf
        for Jy, x0, A, b in self.points:
            r = linprog(-(Jy.T @ u), A_ub=A, b_ub=b, bounds=self.bounds, method="highs",
                        options=_LP_OPTIONS)
            if r.status == 0:
                best = max(best, float(u @ x0 - r.fun))
            elif r.status != 2:
                raise RuntimeError(f"ground-truth LP: {r.message}")
        return best

    def feasible_margin(self) -> float:
        """max over the points of the largest s with A tau <= b - s (s < 0: infeasible): with
        planes s loosens the plane rows only, in metres (a.x <= b - s), the joint rows hard;
        without, every row (unit rows in tau)."""
        best = -np.inf
        k = self.k
        for Jy, x0, A, b in self.points:
            m = A.shape[0]
            c = np.zeros(self.n + 1)
            c[-1] = -1.0
            col = np.ones((m, 1))
            if k:   # plane rows back in metres: a.(x0 + Jy tau) <= b_plane - s
                A = A.copy()
                b = b.copy()
                A[m - k:] = self.planes[:, :3] @ Jy
                b[m - k:] = self.planes[:, 3] - self.planes[:, :3] @ x0
                col[:m - k] = 0.0
            Aub = np.hstack([A, col])
            r = linprog(c, A_ub=Aub, b_ub=b, bounds=self.bounds + [(None, 1.0)], method="highs",
                        options=_LP_OPTIONS)
            if r.status == 0:
                best = max(best, -float(r.fun))
        return best


def mesh_defects(p) -> list[str]:
    """What is wrong with an OK polytope's mesh (empty list: nothing)."""
    V, T = np.asarray(p.vertices), np.asarray(p.triangles)
    out = []
    if V.shape[0] < 4 or T.shape[0] < 4:
        return [f"{V.shape[0]} vertices, {T.shape[0]} triangles"]
    d = np.linalg.norm(V[:, None] - V[None], axis=2)
    d[np.arange(len(V)), np.arange(len(V))] = np.inf
    if d.min() <= 1e-9:
        out.append(f"vertices {d.min():.3g} m apart")
    used = np.zeros(V.shape[0], bool)
    used[T.ravel()] = True
    if not used.all():
        out.append(f"{(~used).sum()} vertices in no triangle")
    edges = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    keys = edges[:, 0].astype(np.int64) * V.shape[0] + edges[:, 1]
    rkeys = edges[:, 1].astype(np.int64) * V.shape[0] + edges[:, 0]
    uniq, counts = np.unique(keys, return_counts=True)
    if (counts > 1).any():
        out.append(f"{(counts > 1).sum()} directed edges used twice")
    if not np.isin(rkeys, uniq).all():
        out.append("open mesh (an edge without its reverse)")
    euler = V.shape[0] - uniq.size // 2 + T.shape[0]
    if euler != 2:
        out.append(f"Euler characteristic {euler}")
    c = V.mean(axis=0)
    cr = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    area2 = np.linalg.norm(cr, axis=1)
    # outward: the triangle's normal points away from the centroid (counted on triangles whose
    # normal is well defined)
    side = np.einsum("ij,ij->i", cr, V[T].mean(axis=1) - c)
    scale = max(np.ptp(V, axis=0).max(), 1e-12)
    big = area2 > 1e-12 * scale * scale
    if (side[big] < 0).any():
        out.append(f"{(side[big] < 0).sum()} triangles wound inward")
    N, o = np.asarray(p.normals), np.asarray(p.offsets)
    if N.shape[0]:
        on = np.abs(V[T] @ N.T - o).max(axis=1) <= 1e-7 * max(1.0, scale)   # (F, K)
        if not on.any(axis=0).all():
            out.append(f"{(~on.any(axis=0)).sum()} H-rep rows with no triangle")
        if (V @ N.T - o > 1e-7 * max(1.0, scale)).any():
            out.append("a vertex violates the H-rep")
    return out


def probe_directions(p, rng, count: int) -> np.ndarray:
    """Random unit directions plus the polytope's worst places: facet normals, vertex
    directions from the centroid, and the in-plane directions of its thinnest axis."""
    U = [rng.normal(size=(count, 3))]
    V = np.asarray(p.vertices)
    if V.shape[0]:
        c = V.mean(axis=0)
        if p.normals.shape[0]:
            U.append(p.normals[rng.permutation(p.normals.shape[0])[:count]])
        U.append((V - c)[rng.permutation(V.shape[0])[:count]])
        if V.shape[0] >= 3:
            _, _, vt = np.linalg.svd(V - c)
            ang = rng.uniform(0, 2 * np.pi, count // 2 + 1)
            U.append(np.cos(ang)[:, None] * vt[0] + np.sin(ang)[:, None] * vt[1])
    U = np.vstack(U)
    norms = np.linalg.norm(U, axis=1)
    return U[norms > 1e-12] / norms[norms > 1e-12, None]


def check_result(p, truth: Truth, robot: RobotModel, case: Case, tally: Tally, rng,
                 probes: int) -> None:
    tally.results += 1
    tally.slowest_ms = max(tally.slowest_ms, float(p.compute_ms))
    tally.statuses[p.status.name] = tally.statuses.get(p.status.name, 0) + 1
    if p.status == Status.FAILED:
        tally.add_problem("failed", case, p.status_message)
        return
    if p.status == Status.EMPTY:
        margin = truth.feasible_margin()
        if margin > NEAR_EMPTY:
            tally.add_problem("empty_errors", case, f"EMPTY but feasible by {margin:.3g}")
        return
    if not p.is_finite():
        tally.add_problem("exceptions", case, "non-finite numbers in an OK/DEGENERATE result")
        return
    L = robot.limits
    tq = np.asarray(p.torques)
    slack = 1e-6 * np.maximum(1.0, np.abs(L.tau_max))
    if tq.size and ((tq > L.tau_max + slack).any() or (tq < L.tau_min - slack).any()):
        worst = max((tq - L.tau_max).max(), (L.tau_min - tq).max())
        tally.add_problem("limit_violations", case, f"torques beyond the limits by {worst:.3g}")
    if p.status == Status.OK:
        defects = mesh_defects(p)
        if defects:
            tally.add_problem("mesh_defects", case, "; ".join(defects))
        try:
            ref = ConvexHull(p.vertices).volume
        except QhullError:
            ref = 0.0
        if not (p.volume >= 0 and abs(p.volume - ref) <= 1e-6 * ref + 1e-15):
            tally.add_problem("volume_errors", case, f"volume {p.volume!r}, qhull {ref!r}")
    U = probe_directions(p, rng, probes)
    hH = (np.asarray(p.vertices) @ U.T).max(axis=0)
    for u, h in zip(U, hH):
        hp = truth.support(u)
        tally.probes += 1
        if hp == -np.inf:   # the ground truth calls the set empty: must be a sliver
            margin = truth.feasible_margin()
            if margin < -NEAR_EMPTY:
                tally.add_problem("inner_violations", case, f"{p.status.name} polytope of a set "
                                  f"infeasible by {-margin:.3g}")
            break
        excess = hp - h
        if p.max_gap > 0 and excess > LP_SLACK:
            tally.worst_ratio = max(tally.worst_ratio, excess / p.max_gap)
        if excess > 1.01 * p.max_gap + LP_SLACK:
            tally.add_problem("cert_violations", case,
                              f"h_P - h_H = {excess:.4g} > 1.01 max_gap = {1.01 * p.max_gap:.4g}"
                              f" along {u.tolist()} ({p.status.name}, backend {p.backend})")
            break
        if excess < -LP_SLACK:
            tally.add_problem("inner_violations", case, f"h_H beyond h_P by {-excess:.3g}")
            break


_ROBOT: RobotModel | None = None


def panda() -> RobotModel:
    global _ROBOT
    if _ROBOT is None:
        _ROBOT = RobotModel.panda()
    return _ROBOT


def random_case(rng: np.random.Generator, robot: RobotModel, index: int) -> Case:
    """One random input: uniform or near-singular states, log-uniform horizons, planes of
    several kinds (through the set, duplicate, near-parallel, near-tangent, emptying, thin
    slabs), payloads, both backends, envelopes, warm starts."""
    L = robot.limits
    q = rng.uniform(L.q_min, L.q_max)
    r = rng.random()
    if r < 0.2:      # near-singular: joints at 0 / pi-ish, or at a limit
        k = rng.integers(0, robot.n, size=rng.integers(1, 4))
        q[k] = np.clip(np.where(rng.random(k.size) < 0.5, 0.0, q[k]), L.q_min[k], L.q_max[k])
    elif r < 0.3:
        k = rng.integers(0, robot.n)
        q[k] = L.q_max[k] if rng.random() < 0.5 else L.q_min[k]
    dq = rng.uniform(-1, 1, robot.n) * rng.choice([0.0, 0.5, 1.0]) * L.dq_max
    horizon = float(10 ** rng.uniform(-3, 0.5)) if rng.random() < 0.85 else float(
        10 ** rng.uniform(-5, 1))
    case = Case(q=q, dq=dq, horizon=horizon, planes=None, label=f"case {index}")
    case.backend = "highs" if rng.random() < 0.15 else "native"
    if rng.random() < 0.08:
        case.kind = "arm"
    if rng.random() < 0.1:
        case.payload = Payload(float(rng.uniform(0.1, 20.0)), com=tuple(rng.uniform(-0.1, 0.1, 3)))
    if case.kind == "frame" and rng.random() < 0.15:
        case.warm_repeats = int(rng.integers(1, 4))
    if rng.random() < 0.6:
        case.planes = _planes_for(rng, robot, case)
    return case


def _planes_for(rng, robot, case: Case) -> np.ndarray | None:
    comp = ReachableSpaceComputer(robot.with_payload(case.payload) if case.payload else robot)
    base = comp.compute(case.q, case.dq, options=ReachableSpaceOptions(
        horizon=case.horizon, warm_start=False))
    if not base.ok or base.vertices.shape[0] == 0:
        return None
    V = base.vertices
    rows = []
    for _ in range(int(rng.integers(1, 6))):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        hi, lo = (V @ a).max(), (V @ a).min()
        w = max(hi - lo, 1e-12)
        kind = rng.choice(["through", "tangent", "emptying", "slab", "duplicate", "parallel"])
        if kind == "through" or not rows and kind in ("duplicate", "parallel"):
            rows.append([*a, lo + rng.uniform(0.05, 0.95) * w])
        elif kind == "tangent":   # just inside or just outside the set's lowest point along a
            rows.append([*(-a), -lo + w * 10 ** rng.uniform(-12, -3) * rng.choice([-1, 1])])
        elif kind == "emptying":
            rows.append([*(-a), -hi - w * rng.uniform(0.01, 0.5)])
        elif kind == "slab":      # two opposite planes a few um .. mm apart
            mid = lo + rng.uniform(0.1, 0.9) * w
            gap = w * 10 ** rng.uniform(-7, -2)
            rows += [[*a, mid + gap / 2], [*(-a), -(mid - gap / 2)]]
        elif kind == "duplicate":
            rows.append(list(rows[int(rng.integers(len(rows)))]))
        else:                     # near-parallel to an existing plane
            b = np.array(rows[int(rng.integers(len(rows)))], float)
            n = b[:3] + rng.normal(size=3) * 10 ** rng.uniform(-9, -3)
            s = np.linalg.norm(n)
            rows.append([*(n / s), b[3] / s])
    return np.array(rows, float)


def run_case(case: Case, tally: Tally, rng, probes: int = 24) -> None:
    """Compute `case` (and its warm repeats) and check every result."""
    tally.cases += 1
    robot = panda()
    if case.payload is not None:
        robot = robot.with_payload(case.payload)
    opts = ReachableSpaceOptions(horizon=case.horizon, backend=case.backend, planes=case.planes,
                                 warm_start=case.warm_repeats > 0)
    try:
        comp = ReachableSpaceComputer(robot, opts)
        if case.kind == "arm":
            spec = comp._arm_points()
            frames, offsets = spec.frames, spec.offsets
            results = [comp.compute_arm(case.q, case.dq)]
            states = [(case.q, case.dq)]
        else:
            frames, offsets = (robot.tip_frame,), np.zeros((1, 3))
            states = [(case.q, case.dq)]
            for _k in range(case.warm_repeats):
                states.append((np.clip(case.q + rng.normal(size=robot.n) * 1e-3,
                                       robot.limits.q_min, robot.limits.q_max),
                               case.dq + rng.normal(size=robot.n) * 1e-3))
            results = [comp.compute(q, dq) for q, dq in states]
    except Exception:  # noqa: BLE001 - the property under test: nothing escapes
        tally.add_problem("exceptions", case, traceback.format_exc(limit=3))
        return
    for (q, dq), p in zip(states, results):
        try:
            truth = Truth(robot, q, dq, case.horizon, frames, offsets, case.planes)
            sub = dataclasses.replace(case, q=q, dq=dq, warm_repeats=0)
            check_result(p, truth, robot, sub, tally, rng,
                         probes if case.kind == "frame" else max(4, probes // 4))
        except Exception:  # noqa: BLE001 - a checker failure is reported, not hidden
            tally.add_problem("exceptions", case, "checker: " + traceback.format_exc(limit=3))


def fuzz(seed: int, cases: int | None = None, seconds: float | None = None,
         probes: int = 24, progress=None, echo: bool = False) -> Tally:
    """Run `cases` random cases (or until `seconds` elapsed) from `seed`."""
    import time
    rng = np.random.default_rng(seed)
    robot = panda()
    tally = Tally(echo=echo)
    t0 = time.monotonic()
    i = 0
    while (cases is None or i < cases) and (seconds is None or time.monotonic() - t0 < seconds):
        case = random_case(rng, robot, i)
        run_case(case, tally, rng, probes)
        i += 1
        if progress is not None:
            progress(tally, time.monotonic() - t0)
    return tally
