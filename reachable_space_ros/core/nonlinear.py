"""``model: nonlinear``: a polytope whose every vertex is reached by its own admissible torque.

The set approximated is the ``admissible`` semantics (core/rollout.py, docs/EVALUATION.md): the
positions x_k, k = 0..N (t = k dt in [0, t_h]) of the frame under a constant torque tau in the
torque box whose trajectory keeps q_k and dq_k within their limits at every step, under the
nonlinear dynamics of eq. 18. The result is the convex hull of positions *actually simulated*
from admissible constant torques (at the reference step ``dt``), so it is an inner set of that
semantics' convex hull: each vertex is x_k(tau_i) of a published torque ``torques[i]`` whose
whole trajectory x_0..x_N is admissible and lies in the polytope.

Why not the paper's LP alone: the admissible constant torques form a thin, curved set (the
wrists' small inertia turns the change of gravity and coupling along the motion into large
accelerations), so the LP optimum of the linear model, held constant, leaves the velocity
limits by several rad/s beyond ~0.1 s, and even a time-varying linearisation about the free
trajectory is off by that much at the LP's vertices. Each support point is therefore refined on
the simulated trajectory itself.

Algorithm (one call; the knobs are ``NonlinearSettings``)
--------------------------------------------------------
1. Start: tau_0 = clip(tau_d, torque box), tau_d = C(q, dq) dq + g(q) (eq. 1), if admissible;
   else one feasibility-restoration step on its linearisation. None admissible: EMPTY.
2. Support queries, all m directions d_j (Fibonacci sphere) in one batch, ``iterations``
   sequential quadratic-programming steps (here: sequential *linear* programming with a trust
   region, the objective being linear in x): at the current admissible iterate tau_j,

       max_u  d_j . (x_N + S^x_N u)   s.t.  tau_min <= tau_j + u <= tau_max,  |u| <= rho_j,
              g_k + (d g_k / d tau) u <= 0   at every ``constraint_stride``-th step k

   with x_N, S^x_N, g_k and their Jacobians from one batched sensitivity rollout
   (``Rollout.simulate(sensitivities=True)``, step ``linearisation_dt``). The step u is tried
   at lengths a in ``LINE_SEARCH`` (one batch); the longest whose simulated trajectory is
   admissible and improves d_j . x_N is accepted (the trust radius rho_j grows after a full
   step, shrinks when none is accepted). A full step that breaks a limit backs the linearised
   limits of that direction off by ``MARGIN_GAIN`` times its violation (the curvature error),
   which is shrunk with the trust region and dropped when the LP cannot meet it. Rows that
   cannot bind in the trust box are dropped.
2b. ``extra_directions`` more directions e, each one LP step (with the same line search) from
   the converged torque best in e, on that torque's linearisation: more support points for
   about a third of the cost of as many SQP directions.
3. The best iterate of every direction is re-simulated at the reference step ``dt``; one that is
   not admissible there falls back to its last iterate that is (or to tau_0).
4. The polytope is the hull of every ``hull_stride``-th position (and the last) of every
   admissible trajectory; ``torques[i]`` is the torque whose trajectory gives vertex i.

``lp_count`` counts the LPs; ``iterations`` the SQP steps; ``max_gap`` is 0 and ``converged``
False: the nonlinear set has no certificate (compare it with ``evaluate --truth``).

Empty or failing cases return a status, never NaN: the start state outside its limits or no
admissible constant torque found (EMPTY, e.g. a joint at its position limit moving outwards
faster than the torque can stop it), a diverging nominal simulation (FAILED).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import cast

import numpy as np

from . import lp_backends
from .hull import HullError, convex_hull
from .planes import Planes
from .polytope import Polytope, Status
from .rollout import Rollout, Trajectory
from .simulation import DEFAULT_DT, SimulationError, steps_for

__all__ = ["NonlinearSettings", "NonlinearModel", "EMPTY_ADMISSIBLE", "fibonacci_directions"]

#: Start of status_message when no admissible constant torque exists (or none was found).
#: Step lengths tried along each SQP step (one batch), longest first.
LINE_SEARCH = (1.0, 0.5, 0.25)
GROW = 1.5
#: Feasibility-restoration steps when the free motion's torque is not admissible.
RESTORATION_STEPS = 3
#: Back-off of the linearised limits after a rejected full step: this share of its violation
#: (rad, rad/s), at most MARGIN_CAP.
MARGIN_GAIN, MARGIN_CAP = 0.5, 0.2
EMPTY_ADMISSIBLE = "no admissible constant torque keeps the joints within their limits"


def fibonacci_directions(m: int) -> np.ndarray:
    """M unit vectors (m, 3) spread over the sphere (Fibonacci lattice), deterministic."""
    i = np.arange(m) + 0.5
    z = 1.0 - 2.0 * i / m
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


@dataclass(frozen=True)
class NonlinearSettings:
    """Knobs of ``model: nonlinear`` (module docstring; cost/accuracy:
    benchmarks/bench_nonlinear.py).

    dt : reference step (s) of the simulation that produces the vertices (the evaluator's).
    linearisation_dt : step of the SQP's sensitivity rollouts (None: dt); t_h must be a whole
        number of it.
    directions : support directions m (Fibonacci sphere).
    iterations : SQP steps per direction.
    extra_directions : directions e refined by one step from the converged torques (step 2b).
    trust : initial trust radius, as a fraction of each joint's torque half-range.
    constraint_stride : the linearised limits are imposed every this many linearisation steps
        (and at the last).
    hull_stride : every this many reference steps of each trajectory enter the hull (1: all).
    """

    dt: float = DEFAULT_DT
    linearisation_dt: float | None = None
    directions: int = 50
    iterations: int = 15
    extra_directions: int = 150
    trust: float = 0.3
    constraint_stride: int = 2
    hull_stride: int = 1


class NonlinearModel:
    """Computes ``model: nonlinear`` polytopes of one robot's frames (module docstring).

    Keeps one reference and one linearisation ``Rollout`` per frame. Not thread-safe.
    """

    def __init__(self, robot, settings: NonlinearSettings | None = None) -> None:
        self.robot = robot
        self.settings = settings or NonlinearSettings()
        self._rollouts: dict[tuple[str, float], Rollout] = {}
        lim = robot.limits
        self._tau_lo = np.asarray(lim.tau_min, float)
        self._tau_hi = np.asarray(lim.tau_max, float)
        self._dirs = fibonacci_directions(max(4, int(self.settings.directions)))
        self._warm: dict[tuple[str, float], np.ndarray] = {}

    def _rollout(self, frame: str, dt: float) -> Rollout:
        key = (frame, float(dt))
        if key not in self._rollouts:
            self._rollouts[key] = Rollout(self.robot, dt, frame)
        return self._rollouts[key]

    # ------------------------------------------------------------------ pieces
    @staticmethod
    def _constraint_steps(N: int, stride: int) -> np.ndarray:
        return np.unique(np.append(np.arange(stride, N + 1, stride), N))

    def _rows(self, traj: Trajectory, ks: np.ndarray, planes: Planes | None):
        """Residuals g (B, R) <= 0 and their Jacobians G (B, R, n) of every trajectory at steps
        ks: the joint limits and the environment planes A x_k <= b.
        """
        B = traj.x.shape[0]
        g = traj.residuals()[:, ks].reshape(B, -1)
        sens_q, sens_dq = cast(np.ndarray, traj.sens_q), cast(np.ndarray, traj.sens_dq)
        sq, sv = sens_q[:, ks], sens_dq[:, ks]  # rollouts with sensitivities
        G = np.concatenate([sq, -sq, sv, -sv], axis=-2).reshape(B, g.shape[1], -1)
        if planes is not None and len(planes) > 0:
            gp = (traj.x[:, ks] @ planes.A.T - planes.b).reshape(B, -1)
            sens_x = cast(np.ndarray, traj.sens_x)
            Gp = np.einsum("pd,bsdn->bspn", planes.A, sens_x[:, ks]).reshape(
                B, gp.shape[1], -1)
            g, G = np.concatenate([g, gp], axis=1), np.concatenate([G, Gp], axis=1)
        return g, G

    def _lp_step(self, g, G, c, lo, hi, backend: str):
        """Argmax c.u over {lo <= u <= hi, g + G u <= 0} (rows that cannot bind in the box
        dropped), or None when that set is empty or the LP fails.
        """
        keep = np.isfinite(g)
        g, G = g[keep], G[keep]
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        worst = g + G @ mid + np.abs(G) @ rad
        act = worst > 0
        g, G = g[act], G[act]
        norms = np.linalg.norm(G, axis=1)
        zero = norms <= 1e-12
        if np.any(zero & (g > 0)):
            return None
        G, g, norms = G[~zero], g[~zero], norms[~zero]
        try:
            solver = lp_backends.make_solver(backend, lo, hi, G / norms[:, None], -g / norms,
                                             normalized=True)
            if not solver.feasible:
                return None
            u, _ = solver.maximize(c)
        except ImportError:
            return self._lp_step(g, G, c, lo, hi, "highs") if backend != "highs" else None
        except (lp_backends.LpError, ValueError):
            return None
        return np.asarray(u, float)

    @staticmethod
    def _trial_positions(planes: Planes | None) -> str:
        """SQP trials need x_N only, unless planes must be checked along the trajectory."""
        return "all" if planes is not None and len(planes) > 0 else "last"

    def _ok(self, traj: Trajectory, planes: Planes | None) -> np.ndarray:
        """(B,) admissible, and every position x_1..x_N within the environment planes."""
        ok = traj.admissible()
        if planes is not None and len(planes) > 0:
            viol = np.einsum("bkd,pd->bkp", traj.x[:, 1:], planes.A) - planes.b
            ok &= ~(viol > 1e-9).any(axis=(1, 2))
        return ok

    def _start(self, ref: Rollout, lin: Rollout, q, dq, tau_bar, horizon, planes, backend):
        """An admissible start torque (module docstring, step 1), or None; and the LPs used.

        tau_bar if admissible; else up to ``RESTORATION_STEPS`` feasibility steps: a torque of
        the linearised set {box, g + G u <= -margin} (margins tried largest first), shortened
        until the simulated trajectory is admissible, the linearisation renewed at the result.
        """
        if self._ok(ref.simulate(q, dq, tau_bar, horizon), planes)[0]:
            return tau_bar, 0
        lps = 0
        tau = tau_bar
        stride = max(1, int(self.settings.constraint_stride))
        for _ in range(RESTORATION_STEPS):
            nom = lin.simulate(q, dq, tau, horizon, sensitivities=True)
            g, G = self._rows(nom, self._constraint_steps(nom.steps, stride), planes)
            g, G = g[0], G[0]
            lo, hi = self._tau_lo - tau, self._tau_hi - tau
            step = None
            for margin in (0.2, 0.05, 0.0):
                lps += 1
                step = self._lp_step(g + margin, G, np.zeros(tau.size), lo, hi, backend)
                if step is not None:
                    break
            if step is None:
                return None, lps
            trials = np.clip(tau + np.asarray(LINE_SEARCH)[:, None] * step[None, :],
                             self._tau_lo, self._tau_hi)
            ok = self._ok(ref.simulate(q, dq, trials, horizon), planes)
            if ok.any():
                return trials[int(np.argmax(ok))], lps
            tau = trials[0]
        return None, lps

    def _sqp(self, lin: Rollout, q, dq, tau0, horizon, planes, backend, warm=None,
             deadline: float = np.inf):
        """The SQP support refinement of every direction (module docstring, step 2), from
        ``warm`` (m, n) (the previous call's torques; rows not admissible here restart from
        tau0) or from tau0.

        Returns (best (m, n), history list of accepted (m, n) iterates, LPs solved, steps).
        """
        s = self.settings
        D = self._dirs
        m, n = D.shape[0], tau0.size
        half = 0.5 * (self._tau_hi - self._tau_lo)
        rho = np.full((m, 1), float(s.trust)) * half[None, :]
        cur = np.tile(tau0, (m, 1)) if warm is None else np.array(warm, float)
        cur_val = np.full(m, -np.inf)
        margin = np.zeros(m)        # rows tightened by the curvature seen at rejected steps
        history = [cur.copy()]
        lps = steps = 0
        stride = max(1, int(s.constraint_stride))
        alphas = np.asarray(LINE_SEARCH)
        for _ in range(int(s.iterations)):
            if time.perf_counter() > deadline:
                break
            # linearise at every distinct iterate (all rows share tau0 at the first step)
            uniq, inv = np.unique(np.vstack([cur, tau0[None]]), axis=0, return_inverse=True)
            inv = np.asarray(inv).reshape(-1)
            tr = lin.simulate(q, dq, uniq, horizon, sensitivities=True)
            ks = self._constraint_steps(tr.steps, stride)
            ok_here = self._ok(tr, planes)
            restart = ~ok_here[inv[:m]]            # a warm torque not admissible at this state
            cur[restart] = tau0
            inv = np.where(restart, inv[m], inv[:m])
            cur_val = np.where(ok_here[inv], np.einsum("md,md->m", D, tr.x[inv, -1]), -np.inf)
            g_all, G_all = self._rows(tr, ks, planes)
            step = np.zeros_like(cur)
            for j in range(m):
                b = inv[j]
                g, G = g_all[b], G_all[b]
                lo = np.maximum(self._tau_lo - cur[j], -rho[j])
                hi = np.minimum(self._tau_hi - cur[j], rho[j])
                c = D[j] @ cast(np.ndarray, tr.sens_x)[b, -1]
                u = self._lp_step(g + margin[j], G, c, lo, hi, backend)
                lps += 1
                if u is None and margin[j] > 0.0:   # the back-off cannot be met: drop it
                    margin[j] *= 0.25
                    u = self._lp_step(g, G, c, lo, hi, backend)
                    lps += 1
                if u is not None:
                    step[j] = u
            steps += 1
            moved = np.flatnonzero(np.abs(step).max(axis=1) > 1e-9)
            if moved.size == 0:
                break
            # line search, all rows and step lengths in one batch
            cand = np.clip(cur[moved][None] + alphas[:, None, None] * step[moved][None],
                           self._tau_lo, self._tau_hi)                     # (A, M, n)
            trial = lin.simulate(q, dq, cand.reshape(-1, n), horizon, "admissible",
                                 positions=self._trial_positions(planes))
            val = np.einsum("amd,amd->am", np.broadcast_to(D[moved], cand.shape[:2] + (3,)),
                            trial.x[:, -1].reshape(alphas.size, moved.size, 3))
            okt = self._ok(trial, planes).reshape(alphas.size, moved.size)
            good = okt & (val > cur_val[moved][None] + 1e-12)
            first = np.where(good.any(axis=0), good.argmax(axis=0), -1)
            viol_full = trial.violation().reshape(alphas.size, moved.size)[0]
            for i, j in enumerate(moved.tolist()):
                a = first[i]
                if a >= 0:
                    cur[j] = cand[a, i]
                    if a == 0:
                        rho[j] *= GROW
                else:
                    rho[j] *= 0.4
                    margin[j] *= 0.16  # the curvature error scales with the step squared
                if not okt[0, i]:
                    # back off the linearised limits by the curvature error of the full step
                    margin[j] = max(margin[j], MARGIN_GAIN * float(min(viol_full[i], MARGIN_CAP)))
            history.append(cur.copy())
        self._last = (rho, margin)
        return cur, history, lps, steps

    def _densify(self, lin: Rollout, q, dq, anchors, horizon, planes, backend):
        """Step 2b: support points in ``extra_directions`` more directions for the cost of one
        SQP step each, on the linearisations of the converged torques of step 2: direction e
        starts from the anchor best in e and takes one trust-region LP step with a line search.

        Returns (admissible torques (E', n) at the linearisation step, LPs solved).
        """
        s = self.settings
        E = fibonacci_directions(int(s.extra_directions))
        rho, margin = self._last
        uniq, inv = np.unique(anchors, axis=0, return_inverse=True)
        inv = np.asarray(inv).reshape(-1)
        tr = lin.simulate(q, dq, uniq, horizon, sensitivities=True)
        ok = self._ok(tr, planes)
        ks = self._constraint_steps(tr.steps, max(1, int(s.constraint_stride)))
        g_all, G_all = self._rows(tr, ks, planes)
        vals = np.where(ok[None, :], E @ tr.x[:, -1].T, -np.inf)       # (E, U)
        pick = vals.argmax(axis=1)
        # the trust radius and back-off of the anchor direction that found that torque
        owner = np.array([int(np.flatnonzero(inv == b)[0]) for b in range(uniq.shape[0])])
        n = anchors.shape[1]
        cand = []
        base_val = []
        for e in range(E.shape[0]):
            b = pick[e]
            if not ok[b]:
                continue
            j = owner[b]
            lo = np.maximum(self._tau_lo - uniq[b], -rho[j])
            hi = np.minimum(self._tau_hi - uniq[b], rho[j])
            tip_sens = cast(np.ndarray, tr.sens_x)[b, -1]
            u = self._lp_step(g_all[b] + margin[j], G_all[b], E[e] @ tip_sens, lo, hi, backend)
            if u is not None and np.abs(u).max() > 1e-9:
                cand.append((e, uniq[b], u))
                base_val.append(vals[e, b])
        lps = E.shape[0]
        if not cand:
            return np.zeros((0, n)), lps
        alphas = np.asarray(LINE_SEARCH[:2])
        T = np.array([[np.clip(t + a * u, self._tau_lo, self._tau_hi) for _, t, u in cand]
                      for a in alphas])                                   # (A, C, n)
        trial = lin.simulate(q, dq, T.reshape(-1, n), horizon, "admissible",
                             positions=self._trial_positions(planes))
        okt = self._ok(trial, planes).reshape(alphas.size, -1)
        dirs = E[[e for e, _, _ in cand]]
        val = np.einsum("cd,acd->ac", dirs, trial.x[:, -1].reshape(alphas.size, -1, 3))
        good = okt & (val > np.asarray(base_val)[None, :])
        first = np.where(good.any(axis=0), good.argmax(axis=0), -1)
        keep = np.flatnonzero(first >= 0)
        return T[first[keep], keep], lps

    # ------------------------------------------------------------------ the polytope
    def reset_warm_start(self) -> None:
        """Forget the previous calls' support torques (the next call starts cold)."""
        self._warm.clear()

    def compute(self, q, dq, tau_d, frame: str, opts, label: str | None = None,
                t0: float | None = None, warm_start: bool = False) -> Polytope:
        """The nonlinear polytope of ``frame`` at (q, dq) (``opts``: ReachableSpaceOptions for
        horizon, tolerance, backend and planes; ``tau_d`` = C(q, dq) dq + g(q) at the state).

        ``warm_start``: start each direction's SQP from the previous call's torque (same frame
        and horizon) where it is still admissible (a stream of nearby states converges over
        the calls at the cost of a few steps each).

        Never raises on numeric trouble: a Polytope with a status and a reason.
        """
        t0 = time.perf_counter() if t0 is None else t0
        s = self.settings
        n = self.robot.n
        label = frame if label is None else label
        base = dict(frame=label, base_frame=self.robot.base_frame, kind="frame",
                    horizon=opts.horizon, tolerance=opts.tolerance)

        def fail(status: Status, msg: str, x=None) -> Polytope:
            return Polytope(status=status, status_message=msg, torques=np.zeros((0, n)),
                            current_position=np.zeros(3) if x is None else x,
                            free_position=np.zeros(3) if x is None else x,
                            compute_ms=(time.perf_counter() - t0) * 1e3, backend="", **base)
        try:
            ref = self._rollout(frame, s.dt)
            lin = self._rollout(frame, s.linearisation_dt or s.dt)
            steps_for(opts.horizon, ref.dt)
            steps_for(opts.horizon, lin.dt)
            q = np.asarray(q, float)
            dq = np.asarray(dq, float)
            tau_bar = np.clip(np.asarray(tau_d, float), self._tau_lo, self._tau_hi)
            nom = ref.simulate(q, dq, tau_bar, opts.horizon)
        except SimulationError as exc:
            return fail(Status.FAILED, f"model nonlinear: {exc}")
        x0 = nom.x[0, 0].copy()
        x_free = nom.x[0, -1].copy()
        if nom.diverged[0]:
            return fail(Status.FAILED, "model nonlinear: the nominal simulation diverged", x0)
        start = nom.residuals()[0, 0]
        if np.any(start > 0):
            j = int(np.argmax(start)) % n
            return fail(Status.EMPTY, f"{EMPTY_ADMISSIBLE}: joint {self.robot.joint_names[j]} "
                                      "starts outside its position/velocity limits", x0)
        try:
            tau0, lps0 = self._start(ref, lin, q, dq, tau_bar, opts.horizon, opts.planes,
                                     opts.backend)
            if tau0 is None:
                return fail(Status.EMPTY, f"{EMPTY_ADMISSIBLE}: none found from the free "
                                          "motion's torque nor its linearised restoration", x0)
            key = (frame, float(opts.horizon))
            warm = self._warm.get(key) if warm_start else None
            deadline = np.inf if opts.time_limit is None else t0 + 0.8 * opts.time_limit
            best, history, lps, steps = self._sqp(lin, q, dq, tau0, opts.horizon, opts.planes,
                                                  opts.backend, warm, deadline)
            if warm_start:
                self._warm[key] = best
            extra = np.zeros((0, n))
            if int(s.extra_directions) > 0 and time.perf_counter() <= deadline:
                extra, lps_x = self._densify(lin, q, dq, best, opts.horizon, opts.planes,
                                             opts.backend)
                lps += lps_x
            taus, X = self._verify(ref, q, dq, tau0, best, history, opts, extra)
        except SimulationError as exc:
            return fail(Status.FAILED, f"model nonlinear: {exc}", x0)
        poly = self._assemble(taus, X, x0, x_free, lps + lps0, steps, opts, base, t0)
        if poly.ok and steps < int(s.iterations) and time.perf_counter() > deadline:
            note = (f"time limit {opts.time_limit:g} s: {steps} of {s.iterations} SQP steps "
                    "(an inner set, less refined)")
            poly.status_message = f"{poly.status_message}; {note}" if poly.status_message else note
        return poly

    def _verify(self, ref: Rollout, q, dq, tau0, best, history, opts, extra):
        """Step 3: (torques (T, n), positions (T, N+1, 3)) of admissible reference rollouts
        (the extra directions' torques are dropped when not admissible at the reference).
        """
        taus = np.vstack([tau0[None], np.unique(best, axis=0), extra])
        tr = ref.simulate(q, dq, taus, opts.horizon)
        ok = self._ok(tr, opts.planes)
        keep_t, keep_x = [taus[ok]], [tr.x[ok]]
        bad = set(map(bytes, (t.tobytes() for t in taus[~ok])))
        for past in reversed(history[:-1]):  # older accepted iterates of the failing rows
            if not bad:
                break
            rows = [j for j in range(best.shape[0]) if best[j].tobytes() in bad]
            cand = np.unique(past[rows], axis=0)
            if cand.shape[0] == 0:
                break
            trc = ref.simulate(q, dq, cand, opts.horizon)
            okc = self._ok(trc, opts.planes)
            keep_t.append(cand[okc])
            keep_x.append(trc.x[okc])
            if okc.all():
                break
            best = np.where(np.isin(np.arange(best.shape[0]), rows)[:, None], past, best)
            bad = set(map(bytes, (t.tobytes() for t in cand[~okc])))
        return np.vstack(keep_t), np.concatenate(keep_x, axis=0)

    def _assemble(self, taus, X, x0, x_free, lp_count, iterations, opts, base, t0) -> Polytope:
        n = self.robot.n
        if taus.shape[0] == 0:
            return Polytope(status=Status.EMPTY, status_message=f"{EMPTY_ADMISSIBLE}: none of "
                            "the refined torques is admissible at the reference step",
                            torques=np.zeros((0, n)), current_position=x0, free_position=x_free,
                            compute_ms=(time.perf_counter() - t0) * 1e3, **base)
        stride = max(1, int(self.settings.hull_stride))
        N = X.shape[1] - 1
        ks = np.unique(np.append(np.arange(0, N + 1, stride), N))
        pts = X[:, ks].reshape(-1, 3)
        owner = np.repeat(np.arange(X.shape[0]), ks.size)
        try:
            hull = convex_hull(pts, flat_tolerance=opts.tolerance * 1e-3)
        except HullError as exc:
            return Polytope(status=Status.FAILED, status_message=f"model nonlinear: {exc}",
                            torques=np.zeros((0, n)), current_position=x0, free_position=x_free,
                            compute_ms=(time.perf_counter() - t0) * 1e3, **base)
        torques = taus[owner[hull.source_indices]]
        status, msg = Status.OK, ""
        if hull.dimension < 3:
            status = Status.DEGENERATE
            msg = f"lower-dimensional polytope (dimension {hull.dimension})"
        return Polytope(
            vertices=hull.vertices, triangles=hull.triangles, normals=hull.normals,
            offsets=hull.offsets, volume=float(hull.volume), status=status, status_message=msg,
            lp_count=int(lp_count), max_gap=0.0, iterations=int(iterations),
            compute_ms=(time.perf_counter() - t0) * 1e3, torques=torques, current_position=x0,
            free_position=np.asarray(x_free, float), converged=False, backend=opts.backend,
            **base)
