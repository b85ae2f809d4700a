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
1b. Corner starts (cold calls, ``corner_starts``): which way each joint pushes is the
   combinatorial part of a support query that a local search does not change, so the 2^n
   corners of the box of constant accelerations that keep each joint within its limits on its
   own are mapped to torques tau0 + M(q) a and scaled toward tau0 until admissible; each
   direction of step 2 starts from the best of tau0 and these in its direction.
2. Support queries, all m directions d_j (Fibonacci sphere) in one batch, ``iterations``
   sequential quadratic-programming steps (here: sequential *linear* programming with a trust
   region, the objective being linear in x): at the current admissible iterate tau_j,

       max_u  d_j . (x_N + S^x_N u)   s.t.  tau_min <= tau_j + u <= tau_max,  |u| <= rho_j,
              g_k + (d g_k / d tau) u <= 0   at every ``constraint_stride``-th step k

   with x_N, S^x_N, g_k and their Jacobians from one batched sensitivity rollout
   (``Rollout.simulate(sensitivities=True)``, the compiled kernel; step ``model_dt``), taken
   only where the iterate moved (distinct iterates once; the rows that cannot bind in the
   trust box screened out for all directions in one product). Each SQP step is one trial per
   direction, all directions in one plain batched rollout: the full step u is accepted when
   its simulated trajectory is admissible and improves d_j . x_N (rho_j grows by ``GROW``);
   otherwise rho_j shrinks by ``SHRINK`` and the next step re-solves the LP on the *same*
   linearisation in the smaller box (a trust-region step, which costs one LP and one plain
   rollout, no new sensitivities). A direction stops (is no longer linearised) once its LP
   step vanishes, its accepted step gains less than ``converge`` or its trust radius
   collapses. A step that breaks a limit backs the linearised
   limits of that direction off by ``MARGIN_GAIN`` times its violation (the curvature error),
   which is shrunk with the trust region and dropped when the LP cannot meet it. Rows that
   cannot bind in the trust box are dropped.
2b. ``extra_directions`` more directions e (another Fibonacci set; by default the 200 of the
   ground truth, evaluation/truth.py), each warm-started from the step-2 torque best in e
   (direction continuation: the neighbours' optimum is close) and refined by the same SQP for
   at most ``extra_iterations`` steps from the smaller trust radius ``extra_trust``. Then up to
   ``exchange_rounds`` neighbour exchanges: a direction for which another direction's torque
   does better by ``EXCHANGE_GAIN`` (a worse local optimum) restarts from that torque. With
   ``second_starts`` (cold calls; off by default: docs/CORE.md) every direction is also refined
   from a second start, the best in it of tau0 and random box torques scaled toward tau0,
   and keeps the better result, before the exchanges: the start best by value (a
   neighbour's optimum or a corner) leads some directions into a worse basin. With
   ``warm_start`` and the previous call's torques (the node's stream of nearby states) steps
   2-2b are replaced by a warm call: of those torques, the ones that owned a vertex of the
   previous polytope and those of a window of ``warm_directions`` directions that rotates
   from call to call are re-simulated here; the window takes ``warm_iterations`` SQP steps,
   and an owner that breaks a limit now (the support torques sit on a limit, which the moved
   state shifts) ``warm_repair_iterations`` restoration steps whose linearised limits back off
   by a share of its violation; every other direction takes the call's admissible torque best
   in it (an owner not restored is first shrunk towards tau0, ``WARM_SHRINK``). The support
   follows the state over the calls at a fraction of a cold call's cost. A cold call cut
   short by its ``time_limit`` before step 2b keeps that step's starts for the next call,
   which is warm.
2d. Facet pass (``facet_rounds`` > 0, cold calls only; by default one round of 5 steps): the
   fixed directions leave the support
   between them unasked, where the hull's facets are flat. Each round takes the hull of every
   admissible reference trajectory found so far and queries the SQP support (at the reference
   step, ``facet_iterations`` steps) along each of its facet normals n_f (merged within
   ``facet_angle``), started from the torque found so far best in n_f; the new torques join
   the set. A nonlinear gap check: the facet is pushed out where the simulated dynamics allow,
   not where a linearisation predicts.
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

import itertools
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
from .state_terms import StateEvaluator

__all__ = ["NonlinearSettings", "NonlinearModel", "NONLINEAR_PRESETS", "EMPTY_ADMISSIBLE",
           "fibonacci_directions"]

#: Start of status_message when no admissible constant torque exists (or none was found).
#: Step lengths tried along each SQP step (one batch), longest first.
#: Step lengths tried along each feasibility-restoration step, longest first.
LINE_SEARCH = (1.0, 0.5, 0.25)
#: Step lengths tried along each SQP step (a rejected pair is followed by a new LP on the same
#: linearisation in a smaller trust box, cheaper than a third trial).
SQP_STEPS = (1.0, 0.5)
#: Trust-radius factor after an accepted step.
GROW = 1.5
#: Trust-radius factor after a rejected step.
SHRINK = 0.4
#: Feasibility-restoration steps when the free motion's torque is not admissible.
RESTORATION_STEPS = 3
#: Back-off of the linearised limits after a rejected full step: this share of its violation
#: (rad, rad/s), at most MARGIN_CAP.
MARGIN_GAIN, MARGIN_CAP = 0.5, 0.2
#: Back-off of every linearised limit (rad, rad/s): the LP's steps land on a linearised
#: limit, which the simulation then breaks by rounding (1e-9) without it.
BACKOFF = 1e-5
#: Neighbour exchange (step 2b): another torque must beat a direction's own by this (m).
EXCHANGE_GAIN = 1e-4
#: Trust radius (share of the torque half-range) of directions warm-started from the previous
#: call's torque (a nearby state: the optimum moved little).
WARM_TRUST = 0.02
#: Shrink factors towards tau0 tried for a previous call's torque that still breaks a limit at
#: the new state after its restoration steps (warm calls), largest first.
WARM_SHRINK = (0.98, 0.9, 0.7)
#: A direction whose trust radius falls below this share of the start radius has converged.
TRUST_MIN = 1e-3
#: Scalings a of the torque box's corners toward tau0, tau0 + a (corner - tau0), tried largest
#: first (the corner starts).
CORNER_SCALES = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05, 0.02)
EMPTY_ADMISSIBLE = "no admissible constant torque keeps the joints within their limits"


def fibonacci_directions(m: int) -> np.ndarray:
    """M unit vectors (m, 3) spread over the sphere (Fibonacci lattice), deterministic."""
    i = np.arange(m) + 0.5
    z = 1.0 - 2.0 * i / m
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def merged_directions(normals: np.ndarray, cos_merge: float) -> np.ndarray:
    """The unit vectors (F, 3) of ``normals`` kept greedily in order, each dropped when within
    the angle arccos(cos_merge) of one already kept (near-parallel facets: one query).
    """
    kept = np.zeros((normals.shape[0], 3))
    k = 0
    for v in normals:
        if k == 0 or float((kept[:k] @ v).max()) < cos_merge:
            kept[k] = v
            k += 1
    return kept[:k]


@dataclass(frozen=True)
class NonlinearSettings:
    """Knobs of ``model: nonlinear`` (module docstring; cost/accuracy:
    benchmarks/bench_nonlinear.py).

    dt : reference step (s) of the simulation that produces the vertices (the evaluator's).
    model_dt : the SQP's internal model step (s) of its sensitivity rollouts and line-search
        trials, coarser than ``dt`` for speed (None: dt; measured in docs/CORE.md: a coarser
        model step loses most support points at the reference step, so it is off by default).
        The step used is the largest whole
        multiple r dt <= model_dt with r dividing N = t_h / dt (so any horizon of whole ``dt``
        steps works); the vertices are still simulated at ``dt`` (step 3).
    directions : support directions m (Fibonacci sphere) of step 2.
    iterations : SQP steps per direction of step 2.
    extra_directions : directions e of step 2b, warm-started from step 2's torques.
    extra_iterations : SQP steps per direction of step 2b.
    trust : initial trust radius, as a fraction of each joint's torque half-range.
    extra_trust : the same for step 2b (its starts are close to their optimum).
    constraint_stride : the linearised limits are imposed every this many linearisation steps
        (and at the last).
    hull_stride : every this many reference steps of each trajectory enter the hull (1: all).
    converge : a direction stops once an accepted SQP step gains less than this (m).
    exchange_rounds : neighbour exchanges after step 2b (0: none).
    polish_iterations : with a coarser ``model_dt``, SQP steps at the reference step ``dt``
        (step 2c) for the directions whose torque breaks a limit there (0: none).
    warm_directions : with ``warm_start``, directions refined per call (a window rotating over
        all m + e directions, plus those whose previous torque breaks a limit here;
        0: all); the others keep their previous torque where it is still admissible.
    warm_iterations : SQP steps per refined direction of such a warm call.
    warm_repair_iterations : SQP steps (restoration) of a warm call for a torque outside the
        window that owned a vertex of the previous polytope and breaks a limit at the new
        state (0: none; it then takes the call's admissible torque best in its direction).
    corner_starts : cold calls: each step-2 direction starts from the best of tau0 and the
        corner starts (step 1b), which also join step 2b's anchors (False: all from tau0).
    facet_rounds : rounds of the facet pass (step 2d; cold calls only; 0: none): each round
        queries the SQP support along every facet normal of the hull found so far (the default
        one round of ``facet_iterations`` = 5 steps: more coverage of the admissible set per
        CPU-s than more step-2b work or second starts, docs/CORE.md).
    facet_iterations : SQP steps per facet normal and round.
    facet_angle : facet normals within this angle (degrees) of one already taken in the round
        are merged (one query for the lot).
    second_starts : cold calls: step 2b also runs every direction from a second start, the
        best in it of tau0 and this many random torques of the box scaled toward tau0 until
        admissible, and keeps the better of its two results (0: none).
    second_directions : with ``second_starts``, only this many step-2b directions (spread over
        the set) take the second start; their results join the neighbour exchange's pool, which
        carries a better basin on to the other directions (0: all).
    """

    dt: float = DEFAULT_DT
    model_dt: float | None = None
    directions: int = 30
    iterations: int = 30
    extra_directions: int = 200
    extra_iterations: int = 20
    trust: float = 0.3
    extra_trust: float = 0.1
    constraint_stride: int = 2
    hull_stride: int = 1
    converge: float = 5e-5
    exchange_rounds: int = 2
    polish_iterations: int = 6
    warm_directions: int = 40
    warm_iterations: int = 3
    warm_repair_iterations: int = 1
    facet_rounds: int = 1
    facet_iterations: int = 5
    facet_angle: float = 3.0
    corner_starts: bool = True
    second_starts: int = 0
    second_directions: int = 0

    @classmethod
    def preset(cls, name: str) -> NonlinearSettings:
        """The settings of a named preset of ``NONLINEAR_PRESETS`` (ValueError if unknown)."""
        try:
            return NONLINEAR_PRESETS[name]
        except KeyError:
            raise ValueError(f"unknown nonlinear preset {name!r}; known: "
                             f"{sorted(NONLINEAR_PRESETS)}") from None


#: Named settings (docs/CORE.md, ``model: nonlinear``): "default" (what the node, the CLI and
#: ``evaluate`` use: one facet-pass round of 5 steps), "accurate" (two facet-pass rounds of 10
#: steps: ~2x the CPU of a cold default call, coverage of the admissible truth 0.96 at
#: t_h = 0.25 s), "fast" (the session-6 defaults: no corner starts, 10 step-2b steps, no facet
#: pass).
NONLINEAR_PRESETS: dict[str, NonlinearSettings] = {
    "default": NonlinearSettings(),
    "accurate": NonlinearSettings(facet_rounds=2, facet_iterations=10),
    "fast": NonlinearSettings(extra_iterations=10, corner_starts=False, facet_rounds=0),
}


class NonlinearModel:
    """Computes ``model: nonlinear`` polytopes of one robot's frames (module docstring).

    Keeps one reference and one linearisation ``Rollout`` per frame. Not thread-safe.
    """

    def __init__(self, robot, settings: NonlinearSettings | None = None) -> None:
        self.robot = robot
        self.settings = settings or NonlinearSettings()
        self._rollouts: dict[tuple[str, float], Rollout] = {}
        self._evaluator = StateEvaluator(robot)
        lim = robot.limits
        self._tau_lo = np.asarray(lim.tau_min, float)
        self._tau_hi = np.asarray(lim.tau_max, float)
        self._dirs = fibonacci_directions(max(4, int(self.settings.directions)))
        self._extra_dirs = fibonacci_directions(max(0, int(self.settings.extra_directions)))
        self._warm: dict[tuple[str, float], tuple[np.ndarray, np.ndarray]] = {}
        self._ticks: dict[tuple[str, float], int] = {}
        #: per (frame, horizon): the bytes of the torques that owned a vertex of the last
        #: polytope (the warm tick simulates those and its window only)
        self._owners: dict[tuple[str, float], set[bytes]] = {}
        #: torques of the last call not admissible at the reference step ``dt`` (step 3: they
        #: fell back to an older iterate or were dropped)
        self.stepped_back = 0
        #: {torque bytes: (positions, admissible)} of this call's reference trajectories that
        #: step 3 needs again (warm calls at the reference step, where the linearisation
        #: rollout is the reference one: ``_rollout`` keeps one per frame and step), or None
        self._simulated: dict | None = None

    def _rollout(self, frame: str, dt: float) -> Rollout:
        key = (frame, float(dt))
        if key not in self._rollouts:
            self._rollouts[key] = Rollout(self.robot, dt, frame)
        return self._rollouts[key]

    def model_step(self, steps: int) -> float:
        """The SQP's model step r dt for a horizon of N = ``steps`` reference steps: the largest
        divisor r of N with r dt <= ``model_dt`` (``NonlinearSettings``).
        """
        s = self.settings
        if s.model_dt is None or s.model_dt <= s.dt:
            return float(s.dt)
        r_max = max(1, int(np.floor(s.model_dt / s.dt + 1e-9)))
        r = max(d for d in range(1, min(r_max, steps) + 1) if steps % d == 0)
        return float(s.dt) * r

    # ------------------------------------------------------------------ pieces
    @staticmethod
    def _constraint_steps(N: int, stride: int) -> np.ndarray:
        return np.unique(np.append(np.arange(stride, N + 1, stride), N))

    def _rows(self, traj: Trajectory, ks: np.ndarray, planes: Planes | None):
        """Residuals g (B, R) <= 0 and their Jacobians G (B, R, n) of every trajectory at steps
        ks: the joint limits and the environment planes A x_k <= b.
        """
        B = traj.x.shape[0]
        g = traj.residuals(ks).reshape(B, -1)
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
        if not np.isfinite(G).all():
            return None
        norms = np.sqrt(np.einsum("rn,rn->r", G, G))
        zero = norms <= 1e-12
        if np.any(zero & (g > 0)):
            return None
        G, g, norms = G[~zero], g[~zero], norms[~zero]
        try:   # lo <= 0 <= hi, finite unit rows: trusted, no validation copies
            solver = lp_backends.make_solver(backend, lo, hi, G / norms[:, None], -g / norms,
                                             normalized=True, trusted=True)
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

    def _start_from_previous(self, ref: Rollout, q, dq, tau_bar, W: np.ndarray, opts):
        """A warm call's start when step 1 finds none (a state moving towards a limit, where
        the free motion's torque and its linearised restoration fail while the previous
        call's support torques may still be admissible): of the distinct torques of W (m, n)
        admissible here, the one nearest tau_bar in the torque box's scale; or None.
        """
        U = np.unique(W, axis=0)
        tr = ref.simulate(q, dq, U, opts.horizon, positions=self._trial_positions(opts.planes))
        ok = self._ok(tr, opts.planes)
        if not ok.any():
            return None
        half = 0.5 * (self._tau_hi - self._tau_lo)
        scale = np.where(half > 0, half, 1.0)   # a joint of zero torque range: no 0 / 0
        d = (np.abs(U[ok] - tau_bar) / scale).max(axis=1)
        return U[ok][int(np.argmin(d))]

    def _linearise(self, lin: Rollout, q, dq, tau0, horizon, planes, D, cur, cur_val, rho,
                   rho_cold, relin: np.ndarray, first: bool, restart: bool,
                   lin_rows: list, ks: np.ndarray | None) -> np.ndarray:
        """One batched sensitivity rollout at the distinct iterates of the directions ``relin``
        (every row sharing tau0 or a warm torque is linearised once); fills ``lin_rows[j]`` with
        (g, G, c): the limit residuals and Jacobians of the rows that can bind in j's trust box
        (screened for all directions at once) and the objective gradient c = d_j^T S^x_N, and
        ``cur_val`` with d_j . x_N. On the ``first`` iteration a warm torque that is not
        admissible gets the cold trust radius ``rho_cold`` and, with ``restart``, restarts
        from tau0 (else its linearised limits pull it back). Returns the constraint steps.
        """
        uniq, inv = np.unique(np.vstack([cur[relin], tau0[None]]), axis=0, return_inverse=True)
        inv = np.asarray(inv).reshape(-1)
        tr = lin.simulate(q, dq, uniq, horizon, sensitivities=True)
        if ks is None:
            ks = self._constraint_steps(tr.steps, max(1, int(self.settings.constraint_stride)))
        ok_here = self._ok(tr, planes)
        inv_r = inv[:-1]
        if first:                                   # a warm torque not admissible at this state
            bad = ~ok_here[inv_r]
            rho[relin[bad]] = rho_cold
            if restart:                             # restarts from tau0, else is pulled back
                cur[relin[bad]] = tau0
                inv_r = np.where(bad, inv[-1], inv_r)
        cur_val[relin] = np.where(ok_here[inv_r],
                                  np.einsum("md,md->m", D[relin], tr.x[inv_r, -1]), -np.inf)
        g_all, G_all = self._rows(tr, ks, planes)
        C = np.einsum("md,mdn->mn", D[relin], cast(np.ndarray, tr.sens_x)[inv_r, -1])
        # rows that cannot bind anywhere in the trust box (even backed off by MARGIN_CAP) are
        # dropped here, for every direction in one product
        lo = np.maximum(self._tau_lo - cur[relin], -rho[relin])
        hi = np.minimum(self._tau_hi - cur[relin], rho[relin])
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        Gr, gr = G_all[inv_r], g_all[inv_r]
        with np.errstate(invalid="ignore"):   # stacked matrix-vector products (BLAS): ~10x
            worst = (gr + np.matmul(Gr, mid[:, :, None])[..., 0]   # einsum's cost at m = 200
                     + np.matmul(np.abs(G_all)[inv_r], rad[:, :, None])[..., 0])
            keep = np.isfinite(worst) & (worst + MARGIN_CAP > 0.0)
        for i, j in enumerate(relin.tolist()):
            lin_rows[j] = (gr[i, keep[i]], Gr[i, keep[i]], C[i])
        return ks

    def _sqp(self, lin: Rollout, q, dq, tau0, horizon, planes, backend, warm=None,
             deadline: float = np.inf, D: np.ndarray | None = None,
             iterations: int | None = None, trust: float | None = None,
             warm_trust: float | None = None, restart: bool = True,
             margin0: np.ndarray | None = None):
        """The SQP support refinement of every direction (module docstring, step 2), from
        ``warm`` (m, n) (the previous call's torques; rows not admissible here restart from
        tau0) or from tau0. A direction stops once converged: its LP step vanishes, its accepted
        step gains less than ``converge`` (m), or its trust radius shrinks below ``TRUST_MIN``
        of the start radius; only the others are linearised again.

        Returns (best (m, n), history list of accepted (m, n) iterates, LPs solved, steps).
        """
        s = self.settings
        D = self._dirs if D is None else D
        iterations = int(s.iterations) if iterations is None else int(iterations)
        trust = float(s.trust) if trust is None else float(trust)
        m, n = D.shape[0], tau0.size
        half = 0.5 * (self._tau_hi - self._tau_lo)
        rho = np.full((m, 1), trust) * half[None, :]
        if warm is not None and warm_trust is not None:  # starts close to their optimum
            rho = np.full((m, 1), float(warm_trust)) * half[None, :]
        rho_min = TRUST_MIN * trust * half
        cur = np.tile(tau0, (m, 1)) if warm is None else np.array(warm, float)
        cur_val = np.full(m, -np.inf)
        # rows tightened by the curvature seen at rejected steps (``margin0``: from the start)
        margin = np.zeros(m) if margin0 is None else np.array(margin0, float)
        active = np.ones(m, dtype=bool)
        history = [cur.copy()]
        lps = steps = 0
        ks: np.ndarray | None = None
        # the linearisation of each direction at its current iterate: (g, G, c) with the rows
        # that can bind in its trust box (None: stale, the iterate moved)
        lin_rows: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = [None] * m
        alphas = np.asarray(SQP_STEPS)
        for it in range(iterations):
            if time.perf_counter() > deadline:
                break
            rows = np.flatnonzero(active)
            if rows.size == 0:
                break
            relin = np.array([j for j in rows.tolist() if lin_rows[j] is None], dtype=int)
            if relin.size:
                ks = self._linearise(lin, q, dq, tau0, horizon, planes, D, cur, cur_val, rho,
                                     trust * half, relin, it == 0, restart, lin_rows, ks)
            step = np.zeros((rows.size, n))
            for i, j in enumerate(rows.tolist()):
                g, G, c = cast(tuple, lin_rows[j])
                lo = np.maximum(self._tau_lo - cur[j], -rho[j])
                hi = np.minimum(self._tau_hi - cur[j], rho[j])
                u = self._lp_step(g + (margin[j] + BACKOFF), G, c, lo, hi, backend)
                lps += 1
                if u is None and margin[j] > 0.0:   # the back-off cannot be met: drop it
                    margin[j] *= 0.25
                    u = self._lp_step(g, G, c, lo, hi, backend)
                    lps += 1
                if u is not None:
                    step[i] = u
            steps += 1
            moving = np.abs(step).max(axis=1) > 1e-9
            active[rows[~moving]] = False
            moved, step = rows[moving], step[moving]
            if moved.size == 0:
                break
            # backtracking line search: the full steps of all rows in one batch, then the
            # shorter steps of the rows still without an accepted step
            cand = np.clip(cur[moved][None] + alphas[:, None, None] * step[None],
                           self._tau_lo, self._tau_hi)                     # (A, M, n)
            val = np.full((alphas.size, moved.size), -np.inf)
            okt = np.zeros((alphas.size, moved.size), dtype=bool)
            viol_full = np.zeros(moved.size)
            todo = np.arange(moved.size)
            for ai in range(alphas.size):
                trial = lin.simulate(q, dq, cand[ai, todo], horizon, "admissible",
                                     positions=self._trial_positions(planes))
                val[ai, todo] = np.einsum("md,md->m", D[moved[todo]], trial.x[:, -1])
                okt[ai, todo] = self._ok(trial, planes)
                if ai == 0:
                    viol_full = trial.violation()
                todo = todo[~(okt[ai, todo] & (val[ai, todo] > cur_val[moved[todo]] + 1e-12))]
                if todo.size == 0:
                    break
            good = okt & (val > cur_val[moved][None] + 1e-12)
            first = np.where(good.any(axis=0), good.argmax(axis=0), -1)
            for i, j in enumerate(moved.tolist()):
                a = first[i]
                if a >= 0:
                    if val[a, i] - cur_val[j] < float(s.converge):
                        active[j] = False
                    cur[j], cur_val[j] = cand[a, i], val[a, i]
                    lin_rows[j] = None                  # linearised again at the new iterate
                    if a == 0:
                        rho[j] *= GROW
                else:                                   # same linearisation, smaller box
                    rho[j] *= SHRINK
                    margin[j] *= SHRINK ** 2  # the curvature error scales with the step squared
                    if np.all(rho[j] < rho_min):
                        active[j] = False
                if not okt[0, i]:
                    # back off the linearised limits by the curvature error of the full step
                    margin[j] = max(margin[j], MARGIN_GAIN * float(min(viol_full[i], MARGIN_CAP)))
            history.append(cur.copy())
        return cur, history, lps, steps

    def _refine_extra(self, ref: Rollout, lin: Rollout, q, dq, tau0, anchors, horizon, planes,
                      backend, warm, deadline, ends: dict | None = None):
        """Step 2b: the ``extra_directions`` directions e (Fibonacci), each started from the
        step-2 torque best in e (or from the previous call's torque of e, ``warm``) and refined
        by at most ``extra_iterations`` SQP steps from a trust radius ``extra_trust``; then the
        second starts and the neighbour exchanges (module docstring). ``ends``: the end
        positions of this call's rollouts at ``lin`` (``_ends``; the corner starts'), which
        the start scoring takes instead of simulating those torques again.

        Returns (best (E, n), history, LPs, steps).
        """
        s = self.settings
        E = self._extra_dirs
        ends = {} if ends is None else ends
        warm_previous = warm is not None
        if warm is None:
            warm = self._best_in(lin, q, dq, anchors, E, horizon, planes, ends)
        previous = WARM_TRUST if warm_previous else None
        best, history, lps, steps = self._sqp(lin, q, dq, tau0, horizon, planes, backend, warm,
                                              deadline, D=E, iterations=int(s.extra_iterations),
                                              trust=float(s.extra_trust), warm_trust=previous)
        if not warm_previous and int(s.second_starts) > 0 and time.perf_counter() <= deadline:
            # a second start per direction, the best in it of tau0 and random torques scaled
            # toward tau0: a local optimum is set by its start, and the start best by value
            # (an optimum of a neighbouring direction, or a corner) leads some directions into
            # a worse basin; each direction keeps the better of its two results
            # (``second_directions``: only a spread subset, the exchanges below carrying a
            # better basin on to the neighbours)
            gentle = self._random_starts(lin, q, dq, tau0, horizon, planes, ends)
            k = int(s.second_directions)
            rows = (np.arange(E.shape[0]) if k <= 0 or k >= E.shape[0]
                    else np.unique(np.linspace(0, E.shape[0] - 1, k).round().astype(int)))
            Er = E[rows]
            second, _, lps2, steps2 = self._sqp(
                lin, q, dq, tau0, horizon, planes, backend,
                self._best_in(lin, q, dq, gentle, Er, horizon, planes, ends),
                deadline, D=Er, iterations=int(s.extra_iterations), trust=float(s.extra_trust))
            X, ok = self._ends(lin, q, dq, np.vstack([best[rows], second]), horizon, planes,
                               ends)
            v = np.where(ok, np.einsum("md,md->m", np.vstack([Er, Er]), X), -np.inf)
            best = best.copy()
            best[rows] = np.where((v[rows.size:] > v[:rows.size])[:, None], second, best[rows])
            lps += lps2
            steps += steps2
            history.append(best.copy())
            anchors = np.vstack([anchors, gentle] + ([second] if rows.size < E.shape[0] else []))
        for _ in range(int(s.exchange_rounds)):
            # neighbour exchange: a direction stuck in a worse local optimum than another
            # direction's torque restarts from that torque
            pool = np.vstack([best, anchors])
            vals = self._scores(lin, q, dq, pool, E, horizon, planes, ends)
            own = vals[np.arange(E.shape[0]), np.arange(E.shape[0])]
            pick = vals.argmax(axis=1)
            worse = np.flatnonzero(vals[np.arange(E.shape[0]), pick] > own + EXCHANGE_GAIN)
            if worse.size == 0 or time.perf_counter() > deadline:
                break
            sub, hist_s, lps_s, steps_s = self._sqp(
                lin, q, dq, tau0, horizon, planes, backend, pool[pick[worse]], deadline,
                D=E[worse], iterations=int(s.extra_iterations), trust=float(s.extra_trust))
            best = best.copy()
            best[worse] = sub
            lps += lps_s
            steps += steps_s
            history.append(best.copy())
        return best, history, lps, steps

    # ------------------------------------------------------------------ the polytope
    def reset_warm_start(self) -> None:
        """Forget the previous calls' support torques (the next call starts cold)."""
        self._warm.clear()
        self._ticks.clear()
        self._owners.clear()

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
        self._simulated = None      # filled by this call's warm tick only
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
            N = steps_for(opts.horizon, ref.dt)
            lin = self._rollout(frame, self.model_step(N))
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
            key = (frame, float(opts.horizon))
            warm = self._warm.get(key) if warm_start else None
            if tau0 is None and warm is not None:
                tau0 = self._start_from_previous(ref, q, dq, tau_bar, np.vstack(warm), opts)
            if tau0 is None:
                return fail(Status.EMPTY, f"{EMPTY_ADMISSIBLE}: none found from the free "
                                          "motion's torque nor its linearised restoration"
                                          + (" nor the previous call's torques"
                                             if warm is not None else ""), x0)
            deadline = np.inf if opts.time_limit is None else t0 + 0.8 * opts.time_limit
            if warm is not None and (warm[0].shape[0] != self._dirs.shape[0]
                                     or warm[1].shape[0] != self._extra_dirs.shape[0]):
                warm = None      # the previous call stopped early (time limit): cold call
            warm1, warm2 = warm if warm is not None else (None, None)
            best2 = np.zeros((0, n))
            corners = np.zeros((0, n))
            ends: dict = {}      # end positions of this call's rollouts at lin (``_ends``)
            if warm is not None and int(s.warm_iterations) > 0:
                best, best2, history, lps, steps = self._warm_tick(lin, q, dq, tau0, key, warm,
                                                                   opts, deadline)
            else:
                start1 = warm1
                trust1: float | None = WARM_TRUST
                if warm is None and s.corner_starts:
                    corners = self._corner_starts(lin, q, dq, tau0, opts.horizon, opts.planes,
                                                  ends)
                    start1 = self._best_in(lin, q, dq, np.vstack([tau0[None], corners]),
                                           self._dirs, opts.horizon, opts.planes, ends)
                    trust1 = None
                best, history, lps, steps = self._sqp(lin, q, dq, tau0, opts.horizon,
                                                      opts.planes, opts.backend, start1, deadline,
                                                      warm_trust=trust1)
            if warm is None and int(s.extra_directions) > 0 and time.perf_counter() <= deadline:
                best2, hist2, lps2, steps2 = self._refine_extra(
                    ref, lin, q, dq, tau0, np.vstack([best, corners]), opts.horizon,
                    opts.planes, opts.backend, warm2, deadline, ends)
                lps += lps2
                steps += steps2
                L = max(len(history), len(hist2))
                history = [np.vstack([history[min(i, len(history) - 1)],
                                      hist2[min(i, len(hist2) - 1)]]) for i in range(L)]
            if warm_start:
                kept2 = best2
                if warm is None and best2.shape[0] != self._extra_dirs.shape[0]:
                    # cut short by the time limit before step 2b (the node: a cold call needs
                    # seconds): its starts, the torque best in each of its directions, are
                    # kept, so the next call is warm and refines them instead of another cut
                    # cold call
                    kept2 = self._best_in(lin, q, dq, np.vstack([tau0[None], best, corners]),
                                          self._extra_dirs, opts.horizon, opts.planes, ends)
                self._warm[key] = (best, kept2)
            best = np.vstack([best, best2])
            if lin.dt != ref.dt and int(s.polish_iterations) > 0:
                best, history, lps_p, steps_p = self._polish(ref, q, dq, tau0, best, history,
                                                             opts, deadline)
                lps += lps_p
                steps += steps_p
            facet = np.zeros((0, n))
            if warm is None and int(s.facet_rounds) > 0 and time.perf_counter() <= deadline:
                facet, lps_f, steps_f = self._facet_pass(ref, q, dq, tau0, best, opts, deadline)
                lps += lps_f
                steps += steps_f
            taus, X = self._verify(ref, q, dq, tau0, best, history, opts, facet)
        except SimulationError as exc:
            return fail(Status.FAILED, f"model nonlinear: {exc}", x0)
        poly = self._assemble(taus, X, x0, x_free, lps + lps0, steps, opts, base, t0)
        if warm_start and warm is not None:
            self._owners[key] = {t.tobytes() for t in poly.torques}
        else:   # a cold call's vertices are mostly its facet pass's (not kept): all are live
            self._owners.pop(key, None)
        if poly.ok and steps < int(s.iterations) and time.perf_counter() > deadline:
            note = (f"time limit {opts.time_limit:g} s: {steps} of {s.iterations} SQP steps "
                    "(an inner set, less refined)")
            poly.status_message = f"{poly.status_message}; {note}" if poly.status_message else note
        return poly

    def _warm_tick(self, lin: Rollout, q, dq, tau0, key, warm, opts, deadline):
        """A warm call (``warm_start`` with the previous call's torques W of this frame and
        horizon; module docstring, step 2 with ``warm_start``). Simulated at this state: the
        torques that owned a vertex of the previous call's polytope and those of a window of
        ``warm_directions`` directions that rotates from call to call (the other directions'
        torques were dominated: they are not simulated). The window's directions are refined
        by at most ``warm_iterations`` SQP steps from the small radius ``WARM_TRUST``; a
        vertex-owning torque outside the window that breaks a limit here (the support torques
        sit on a limit, which the moved state shifts) takes one SQP step (restoration), its
        linearised limits backed off by ``MARGIN_GAIN`` times its limit violation
        (``Trajectory.violation``; one outside only a plane gets none, as in ``_sqp``) from
        the start.
        A simulated torque still not admissible is shrunk towards tau0, tau0 + a (tau - tau0)
        for a in ``WARM_SHRINK`` (the first admissible); every direction whose torque is then
        still not admissible, or was not simulated, takes the admissible torque of this call
        best in it, max d . x_N (tau0 or another direction's). After a cold call (whose
        vertices are mostly its facet pass's torques, not kept) every torque is simulated.
        No neighbour exchange.

        Returns (best (m, n), best2 (e, n), history, LPs, steps).
        """
        s = self.settings
        w1, w2 = warm
        W = np.vstack([w1, w2])
        M = W.shape[0]
        D = np.vstack([self._dirs, self._extra_dirs])[:M]
        # at the reference step these trajectories are step 3's (``_verify``): simulated with
        # every position and kept for it
        keep = lin.dt == float(s.dt)
        pos = "all" if keep else self._trial_positions(opts.planes)
        memo: dict = {}
        k = int(s.warm_directions)
        tick = self._ticks.get(key, 0)
        self._ticks[key] = tick + 1
        window = (np.arange(M) if k <= 0 or k >= M
                  else np.unique((tick * k + np.arange(k)) % M))
        owned = self._owners.get(key)
        live = np.zeros(M, dtype=bool)
        live[window] = True
        if owned is None:
            live[:] = True
        else:
            live |= np.array([t.tobytes() in owned for t in W], dtype=bool)
        rows_live = np.flatnonzero(live)
        ok = self._simulate_once(lin, q, dq, W[rows_live], opts, pos, memo)
        bad = rows_live[~ok]
        margin0 = np.zeros(M)
        margin0[bad] = [MARGIN_GAIN * min(memo[t.tobytes()][2], MARGIN_CAP) for t in W[bad]]
        best = W.copy()
        lps = steps = 0
        for rows, its in ((window, int(s.warm_iterations)),
                          (np.setdiff1d(bad, window), int(s.warm_repair_iterations))):
            if rows.size == 0 or its <= 0:
                continue
            sub, _, lps_r, steps_r = self._sqp(
                lin, q, dq, tau0, opts.horizon, opts.planes, opts.backend, W[rows], deadline,
                D=D[rows], iterations=its, trust=float(s.extra_trust), warm_trust=WARM_TRUST,
                restart=False, margin0=margin0[rows])
            best[rows] = sub
            lps += lps_r
            steps = max(steps, steps_r)
        ok = self._simulate_once(lin, q, dq, best[rows_live], opts, pos, memo)
        bad = rows_live[~ok]
        for a in WARM_SHRINK:   # not restored: shrunk towards tau0 (the first admissible)
            if bad.size == 0:
                break
            cand = tau0 + a * (best[bad] - tau0)
            okc = self._simulate_once(lin, q, dq, cand, opts, pos, memo)
            best[bad[okc]] = cand[okc]
            bad = bad[~okc]
        ok = ~np.isin(rows_live, bad)
        pool = np.vstack([tau0[None], best[rows_live[ok]]])
        self._simulate_once(lin, q, dq, pool, opts, pos, memo)
        X = np.array([memo[t.tobytes()][0][-1] for t in pool])
        swap = np.union1d(np.flatnonzero(~live), rows_live[~ok])
        if swap.size:
            best[swap] = pool[(D[swap] @ X.T).argmax(axis=1)]
        if keep:
            self._simulated = memo
        m = w1.shape[0]
        return best[:m], best[m:], [W, best], lps, steps

    def _polish(self, ref: Rollout, q, dq, tau0, best, history, opts, deadline):
        """Step 2c (a coarser ``model_dt``): the torques that break a limit at the reference
        step ``dt`` (they sit on a limit of the coarse model) are refined by at most
        ``polish_iterations`` SQP steps on the reference rollout itself, started where they
        are (an inadmissible start: its linearised limits pull it back, and any admissible
        step is accepted), from the trust radius ``extra_trust``.

        Returns (best, history, LPs, steps).
        """
        s = self.settings
        D = np.vstack([self._dirs, self._extra_dirs])[:best.shape[0]]
        tr = ref.simulate(q, dq, best, opts.horizon, positions=self._trial_positions(opts.planes))
        bad = np.flatnonzero(~self._ok(tr, opts.planes))
        if bad.size == 0:
            return best, history, 0, 0
        sub, hist, lps, steps = self._sqp(
            ref, q, dq, tau0, opts.horizon, opts.planes, opts.backend, best[bad], deadline,
            D=D[bad], iterations=int(s.polish_iterations), trust=float(s.extra_trust),
            warm_trust=float(s.extra_trust), restart=False)
        out = best.copy()
        out[bad] = sub
        history = list(history)
        for h in hist[1:]:
            step = out.copy()
            step[bad] = h
            history.append(step)
        return out, history, lps, steps

    def _ends(self, lin: Rollout, q, dq, pool, horizon, planes, ends: dict | None = None):
        """(x_N (B, 3), admissible (B,)) of each torque of ``pool`` (B, n) simulated at ``lin``
        (the SQP trials' positions and limits, ``_trial_positions`` and ``_ok``). ``ends``
        ({torque bytes: (x_N, admissible)}, this call's earlier rollouts of the same state,
        horizon and rollout) spares the torques already simulated (each row of a batched
        rollout is computed on its own: the same numbers) and takes the new ones.
        """
        ends = {} if ends is None else ends
        keys = [t.tobytes() for t in pool]
        todo = [i for i, k in enumerate(keys) if k not in ends]
        if todo:
            tr = lin.simulate(q, dq, pool[todo], horizon, positions=self._trial_positions(planes))
            # copies: a view would keep the whole (B, N, 3) trajectory alive with the dict
            for i, x, a in zip(todo, tr.x[:, -1].copy(), self._ok(tr, planes)):
                ends[keys[i]] = (x, bool(a))
        X = np.array([ends[k][0] for k in keys]).reshape(-1, 3)
        return X, np.array([ends[k][1] for k in keys], dtype=bool)

    def _scores(self, lin: Rollout, q, dq, pool, D, horizon, planes,
                ends: dict | None = None) -> np.ndarray:
        """The start scoring of steps 1b-2b: (len(D), B) d . x_N of each torque of ``pool``
        (B, n) in each direction d (rows of D), -inf where it is not admissible (``_ends``).
        """
        X, ok = self._ends(lin, q, dq, pool, horizon, planes, ends)
        return np.where(ok[None, :], D @ X.T, -np.inf)

    def _best_in(self, lin: Rollout, q, dq, pool, D, horizon, planes,
                 ends: dict | None = None) -> np.ndarray:
        """For each direction d (rows of D), the admissible torque of ``pool`` best in d,
        max d . x_N (pool[0] must be admissible; ``_scores``).
        """
        return pool[self._scores(lin, q, dq, pool, D, horizon, planes, ends).argmax(axis=1)]

    def _corner_starts(self, lin: Rollout, q, dq, tau0, horizon, planes,
                       ends: dict | None = None) -> np.ndarray:
        """Starts in the other basins (``corner_starts``): the corners of the box of constant
        accelerations a that keep each joint within its limits on its own, which way each
        joint pushes being the combinatorial part a local search does not change (all 2^n for
        n <= 8, else 256 fixed pseudo-random ones): for joint i pushing up,
        a_i = min((dq_max,i - dq_i) / t_h, 2 (q_max,i - q_i - dq_i t_h) / t_h^2) (>= 0; down
        alike), as the torque tau0 + M(q) a (eq. 1, the torque box clipped), scaled toward tau0,
        tau0 + s (tau - tau0), with the largest s of ``CORNER_SCALES`` whose trajectory is
        admissible (corners with none dropped; the coupling at speed is what breaks s = 1).
        ``ends``: as in ``_scaled_admissible``.

        Returns (C, n).
        """
        n = tau0.size
        if n <= 8:
            signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
        else:
            signs = np.random.default_rng(0).choice((-1.0, 1.0), size=(256, n))
        lim = self.robot.limits
        up = np.minimum((np.asarray(lim.dq_max) - dq) / horizon,
                        2.0 * (np.asarray(lim.q_max) - q - dq * horizon) / horizon ** 2)
        down = np.minimum((dq - np.asarray(lim.dq_min)) / horizon,
                          2.0 * (q - np.asarray(lim.q_min) + dq * horizon) / horizon ** 2)
        acc = np.where(signs > 0, np.maximum(up, 0.0), -np.maximum(down, 0.0))
        M = self._evaluator.evaluate(q, dq).M
        return self._scaled_admissible(lin, q, dq, tau0, tau0 + acc @ M.T, horizon, planes,
                                       ends)

    def _scaled_admissible(self, lin: Rollout, q, dq, tau0, taus, horizon, planes,
                           ends: dict | None = None) -> np.ndarray:
        """Each torque of ``taus`` (B, n), clipped to the torque box, scaled toward tau0,
        tau0 + a (tau - tau0), with the largest a of ``CORNER_SCALES`` whose trajectory is
        admissible (rows with none dropped). ``ends`` ({torque bytes: (x_N, admissible)},
        ``_ends``) takes the end positions of the kept torques, which the start scoring needs.
        Returns (C, n).
        """
        left = np.clip(taus, self._tau_lo, self._tau_hi)
        out = [np.zeros((0, tau0.size))]
        pos = self._trial_positions(planes)
        for a in CORNER_SCALES:
            cand = tau0 + a * (left - tau0)
            tr = lin.simulate(q, dq, cand, horizon, positions=pos)
            ok = self._ok(tr, planes)
            if ends is not None:
                for t, x in zip(cand[ok], tr.x[ok, -1]):   # (boolean indexing: a copy)
                    ends[t.tobytes()] = (x, True)
            out.append(cand[ok])
            left = left[~ok]
            if left.shape[0] == 0:
                break
        return np.vstack(out)

    def _random_starts(self, lin: Rollout, q, dq, tau0, horizon, planes,
                       ends: dict | None = None) -> np.ndarray:
        """tau0 and ``second_starts`` torques drawn uniformly in the torque box (a fixed seed),
        each scaled toward tau0 until admissible (``_scaled_admissible``, ``ends`` alike): the
        pool of step 2b's second starts. Returns (C, n).
        """
        rng = np.random.default_rng(0)
        X = rng.uniform(self._tau_lo, self._tau_hi, size=(int(self.settings.second_starts),
                                                         tau0.size))
        return np.vstack([tau0[None], self._scaled_admissible(lin, q, dq, tau0, X, horizon,
                                                              planes, ends)])

    def _facet_pass(self, ref: Rollout, q, dq, tau0, best, opts, deadline):
        """Step 2d, the facet pass (cold calls; ``facet_rounds`` > 0): a support query along
        every facet normal of the nonlinear hull found so far, the gap the fixed directions do
        not ask about. Per round: the hull of every admissible reference trajectory of the pool
        (tau0, step 2's and 2b's torques, the earlier rounds' results); its facet normals n_f,
        merged within ``facet_angle``; each started from the pool torque best in n_f,
        max_tau n_f . x (over the trajectory's positions), and refined by at most
        ``facet_iterations`` SQP steps on the reference rollout from the trust radius
        ``extra_trust`` / 2. A facet whose support the SQP cannot raise costs one step.

        Returns (the new torques (F, n), LPs, steps).
        """
        s = self.settings
        n = tau0.size
        cos_merge = float(np.cos(np.radians(float(s.facet_angle))))
        pool = np.vstack([tau0[None], best])
        found: list[np.ndarray] = []
        lps = steps = 0
        for _ in range(int(s.facet_rounds)):
            if time.perf_counter() > deadline:
                break
            tr = ref.simulate(q, dq, pool, opts.horizon)
            ok = self._ok(tr, opts.planes)
            pool, X = pool[ok], tr.x[ok]
            if pool.shape[0] == 0:
                break
            try:
                hull = convex_hull(X.reshape(-1, 3), flat_tolerance=opts.tolerance * 1e-3)
            except HullError:
                break
            if hull.dimension < 3:
                break
            normals = merged_directions(np.asarray(hull.normals, float), cos_merge)
            vals = np.einsum("fd,bkd->fbk", normals, X).max(axis=2)             # (F, B)
            start = pool[vals.argmax(axis=1)]
            sub, _, lps_r, steps_r = self._sqp(
                ref, q, dq, tau0, opts.horizon, opts.planes, opts.backend, start, deadline,
                D=normals, iterations=int(s.facet_iterations), trust=float(s.extra_trust),
                warm_trust=0.5 * float(s.extra_trust), restart=False)
            lps += lps_r
            steps += steps_r
            found.append(sub)
            pool = np.vstack([pool, sub])
        return (np.vstack(found) if found else np.zeros((0, n))), lps, steps

    def _simulate_once(self, roll: Rollout, q, dq, taus: np.ndarray, opts, positions: str,
                       memo: dict) -> np.ndarray:
        """(B,) admissible (``_ok``) of each torque of ``taus`` (B, n) at ``roll``; each
        distinct torque not yet in ``memo`` ({torque bytes: (positions (NX, 3), admissible)},
        this call's rollouts at ``roll`` with ``positions``) is simulated once and added (each
        row of a batched rollout is computed on its own: the same numbers as simulating every
        row, duplicates included).
        """
        keys = [t.tobytes() for t in taus]
        todo: dict[bytes, int] = {}
        for i, k in enumerate(keys):
            if k not in memo and k not in todo:
                todo[k] = i
        if todo:
            rows = list(todo.values())
            tr = roll.simulate(q, dq, taus[rows], opts.horizon, positions=positions)
            for k, x, a, v in zip(todo, tr.x, self._ok(tr, opts.planes), tr.violation()):
                memo[k] = (x, bool(a), float(v))
        return np.array([memo[k][1] for k in keys], dtype=bool)

    def _verify(self, ref: Rollout, q, dq, tau0, best, history, opts, extra):
        """Step 3: (torques (T, n), positions (T, N+1, 3)) of admissible reference rollouts
        (the extra directions' torques are dropped when not admissible at the reference).
        Torques already simulated at the reference step in this call (a warm call's previous
        torques, ``_simulate_once``) are not simulated again: each row of a batched rollout is
        computed on its own, so their positions are the same numbers.
        """
        taus = np.vstack([tau0[None], np.unique(best, axis=0), extra])
        memo = {} if self._simulated is None else self._simulated
        self._simulated = None

        def positions_of(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            ok = self._simulate_once(ref, q, dq, cand, opts, "all", memo)
            X = np.empty((cand.shape[0], steps_for(opts.horizon, ref.dt) + 1, 3))
            for i, t in enumerate(cand):
                X[i] = memo[t.tobytes()][0]
            return X, ok

        X, ok = positions_of(taus)
        self.stepped_back = int((~ok).sum())
        keep_t, keep_x = [taus[ok]], [X[ok]]
        bad = set(map(bytes, (t.tobytes() for t in taus[~ok])))
        for past in reversed(history[:-1]):  # older accepted iterates of the failing rows
            if not bad:
                break
            rows = [j for j in range(best.shape[0]) if best[j].tobytes() in bad]
            cand = np.unique(past[rows], axis=0)
            if cand.shape[0] == 0:
                break
            Xc, okc = positions_of(cand)   # a row that has not moved: not simulated again
            keep_t.append(cand[okc])
            keep_x.append(Xc[okc])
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
