"""The y-formulation of eq. 7/10, its zonotope bounds, and plane validation/pruning."""
import numpy as np
import pytest
from scipy.optimize import linprog

from reachable_space_ros.core import PlaneError, Planes, RobotModel, StateEvaluator
from reachable_space_ros.core.formulation import build_constraints, plane_rows
from reachable_space_ros.core.planes import prune_planes


@pytest.fixture(scope="module")
def state():
    robot = RobotModel.panda()
    q = np.array([0.2, -0.3, 0.1, -2.1, 0.2, 1.9, 0.4])
    dq = np.array([0.4, -0.3, 0.5, 0.2, -0.6, 0.3, 0.8])
    ev = StateEvaluator(robot)
    dyn = ev.evaluate(q, dq)
    return robot, dyn, ev.point(robot.tip_frame)


def _eq7_holds(robot, dyn, tau, h):
    """The constraints of eq. 7 written in tau, exactly as in the paper."""
    L = robot.limits
    acc = np.linalg.solve(dyn.M, tau - dyn.tau_d)
    dq1 = acc * h + dyn.dq
    q1 = acc * h * h / 2 + dyn.dq * h + dyn.q
    eps = 1e-9
    return ((tau >= L.tau_min - eps).all() and (tau <= L.tau_max + eps).all()
            and (dq1 >= L.dq_min - eps).all() and (dq1 <= L.dq_max + eps).all()
            and (q1 >= L.q_min - eps).all() and (q1 <= L.q_max + eps).all())


@pytest.mark.parametrize("h", [0.05, 0.15, 0.5])
def test_y_constraints_equal_eq7(state, h):
    robot, dyn, pt = state
    cons = build_constraints(dyn, robot.limits, h)
    rng = np.random.default_rng(0)
    # sample around the box (uniform torques would almost never respect the velocity lines)
    mid, rad = (cons.upper + cons.lower) / 2, (cons.upper - cons.lower) / 2
    Y0 = mid + rng.uniform(-1.3, 1.3, size=(3000, 7)) * rad
    taus = dyn.tau_d + (2 / h ** 2) * Y0 @ dyn.M
    Y = (h * h / 2) * np.linalg.solve(dyn.M, (taus - dyn.tau_d).T).T
    in_y = ((Y >= cons.lower - 1e-9).all(1) & (Y <= cons.upper + 1e-9).all(1)
            & (Y @ cons.G.T <= cons.h + 1e-9).all(1))
    in_tau = np.array([_eq7_holds(robot, dyn, t, h) for t in taus])
    assert (in_y == in_tau).all() and in_tau.any() and not in_tau.all()
    # tau <-> y round trip, and eq. 6: x_{k+1} = x_free + J y = J M^-1 t^2/2 tau + x*
    np.testing.assert_allclose(cons.torques(Y), taus, atol=1e-8)
    x_star = pt.free_position(h) - pt.J @ np.linalg.solve(dyn.M, dyn.tau_d) * h * h / 2
    np.testing.assert_allclose(pt.free_position(h) + Y[:5] @ pt.J.T,
                               (pt.J @ np.linalg.solve(dyn.M, taus[:5].T)).T * h * h / 2 + x_star,
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cons.G, axis=1), 1.0)


def test_support_bound_is_an_upper_bound(state):
    robot, dyn, pt = state
    cons = build_constraints(dyn, robot.limits, 0.15)
    rng = np.random.default_rng(1)
    C = rng.normal(size=(20, 7))
    bound = cons.support_bound(C)
    for c, b in zip(C, bound):
        res = linprog(-c, A_ub=cons.G, b_ub=cons.h, bounds=list(zip(cons.lower, cons.upper)),
                      method="highs")
        assert res.status == 0 and -res.fun <= b + 1e-9


def test_box_conflict_reason(state):
    robot, dyn, _ = state
    far = dyn.__class__(q=dyn.q.copy(), dq=dyn.dq.copy(), M=dyn.M, tau_d=dyn.tau_d)
    far.q[3] = robot.limits.q_max[3] + 0.5  # beyond the limit, velocity cannot bring it back
    cons = build_constraints(far, robot.limits, 0.15, robot.joint_names)
    assert cons.box_conflict is not None and "panda_joint4" in cons.box_conflict


def test_planes_validation_and_normalisation():
    p = Planes.from_rows([[0, 0, 2, 1], [3, 4, 0, 10]])
    np.testing.assert_allclose(p.A, [[0, 0, 1], [0.6, 0.8, 0]])
    np.testing.assert_allclose(p.b, [0.5, 2.0])
    assert Planes.coerce(None) is None and Planes.coerce(np.zeros((0, 4))) is None
    assert len(Planes.coerce((np.eye(3), np.ones(3)))) == 3
    with pytest.raises(PlaneError, match="plane 1 has a zero normal"):
        Planes.from_rows([[0, 0, 1, 1], [0, 0, 0, 1]])
    with pytest.raises(PlaneError, match="NaN"):
        Planes.from_rows([[np.nan, 0, 1, 1]])
    with pytest.raises(PlaneError, match=r"\(k, 4\)"):
        Planes.from_rows(np.zeros((2, 3)))


def test_pruning_is_exact_and_vectorised(state):
    robot, dyn, pt = state
    h = 0.15
    cons = build_constraints(dyn, robot.limits, h)
    xf = pt.free_position(h)
    rng = np.random.default_rng(2)
    k = 10000
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    b = A @ xf + rng.uniform(-0.5, 0.5, k)
    pruned = prune_planes(Planes(A, b), pt.J, xf, cons.support_bound)
    assert 0 < pruned.dropped < k and pruned.excluded_by is not None
    # a dropped plane never cuts: its max over the true polytope (LP) is <= b
    kept = {tuple(a) for a in np.round(pruned.A, 12)}
    dropped = [i for i in range(200) if tuple(np.round(A[i], 12)) not in kept]
    for i in dropped[:20]:
        res = linprog(-(A[i] @ pt.J), A_ub=cons.G, b_ub=cons.h,
                      bounds=list(zip(cons.lower, cons.upper)), method="highs")
        assert A[i] @ xf - res.fun <= b[i] + 1e-9
    # the plane that excludes everything really excludes the polytope's minimum
    e = pruned.excluded_by
    res = linprog(A[e] @ pt.J, A_ub=cons.G, b_ub=cons.h, bounds=list(zip(cons.lower, cons.upper)),
                  method="highs")
    assert A[e] @ xf + res.fun > b[e]


def test_plane_rows_in_y(state):
    robot, dyn, pt = state
    xf = pt.free_position(0.15)
    A = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    b = A @ xf + [0.01, -0.02]
    G, hh = plane_rows(A, b, pt.J, xf)
    y = np.random.default_rng(3).normal(size=(100, 7)) * 0.05
    x = xf + y @ pt.J.T
    np.testing.assert_array_equal((x @ A.T <= b).all(1), (y @ G.T <= hh).all(1))


def test_native_terms_equal_the_numpy_reference():
    """core/_terms.c (one point's terms, the constraints in y) against the numpy path over
    random states, horizons and offsets: equal to rounding, the same box conflicts (message
    included), y = 0 feasibility and finiteness flags; the polytope of both paths too."""
    from reachable_space_ros.core import ReachableSpaceComputer, state_terms
    from reachable_space_ros.core.formulation import _terms

    assert _terms is not None and state_terms._terms is not None   # built (setup.py _terms)
    robot = RobotModel.panda()
    L = robot.limits
    native, ref = StateEvaluator(robot), StateEvaluator(robot, native=False)
    assert native.native and not ref.native
    rng = np.random.default_rng(3)
    conflicts = zeros = 0
    for i in range(300):
        q = rng.uniform(L.q_min - 0.05, L.q_max + 0.05)   # a few beyond: box conflicts
        dq = rng.uniform(L.dq_min, L.dq_max)
        h = float(rng.choice([0.02, 0.15, 0.25, 1.0]))
        da, db = native.evaluate(q, dq), ref.evaluate(q, dq)
        off = None if i % 3 else rng.normal(size=(1, 3)) * 0.1
        pa, pb = native.points([robot.tip_frame], off, h), ref.points([robot.tip_frame], off)
        for name in ("x", "J", "dJdq"):
            np.testing.assert_allclose(getattr(pa, name), getattr(pb, name), rtol=0,
                                       atol=1e-14 * (1 + np.abs(getattr(pb, name)).max()))
        np.testing.assert_allclose(pa.free_positions(h), pb.free_positions(h), rtol=0,
                                   atol=1e-13)
        ca = build_constraints(da, L, h, robot.joint_names)
        cb = build_constraints(db, L, h, robot.joint_names, native=False)
        for name in ("lower", "upper", "G", "h"):
            want = getattr(cb, name)
            np.testing.assert_allclose(getattr(ca, name), want, rtol=0,
                                       atol=1e-14 * (1 + np.abs(want).max()))
        assert ca.box_conflict == cb.box_conflict
        zero = bool((cb.lower <= 0).all() and (cb.upper >= 0).all() and (cb.h >= 0).all())
        assert ca.zero_feasible == zero and ca.h_finite is True
        assert cb.zero_feasible is None and cb.h_finite is None
        conflicts += ca.box_conflict is not None
        zeros += zero
    assert 0 < conflicts < 300 and 0 < zeros < 300
    # the polytope of both paths (the computer follows its evaluator's switch): the same to
    # the LPs' rounding (statuses, vertex counts, volume)
    a, b = ReachableSpaceComputer(robot), ReachableSpaceComputer(robot)
    b.evaluator = StateEvaluator(robot, native=False)
    q, dq = robot.neutral(), np.full(robot.n, 0.3)
    pa, pb = a.compute(q, dq), b.compute(q, dq)
    assert pa.status == pb.status and pa.vertices.shape == pb.vertices.shape
    assert abs(pa.volume - pb.volume) <= 1e-8 * pb.volume


def test_native_terms_reject_bad_arrays():
    """core/_terms.c's bindings: inconsistent shapes raise ValueError, a non-contiguous array
    ValueError (the buffer protocol's), a non-float64 one TypeError (never a read out of
    bounds)."""
    from reachable_space_ros.core.formulation import _terms

    assert _terms is not None
    n = 7
    good = [np.eye(4), np.zeros((6, n)), np.zeros(6), np.zeros(6), np.zeros(3), np.zeros(n)]
    out = np.empty(9 + 3 * n)
    _terms.point(*good, 0.1, out)   # the consistent call runs
    with pytest.raises(ValueError):
        _terms.point(*good, 0.1, np.empty(8 + 3 * n))
    with pytest.raises(ValueError):
        _terms.point(np.eye(3), *good[1:], 0.1, out)
    with pytest.raises(ValueError, match="contiguous"):
        _terms.point(np.asfortranarray(np.arange(16.0).reshape(4, 4)), *good[1:], 0.1, out)
    with pytest.raises(TypeError):
        _terms.point(np.eye(4, dtype=np.float32), *good[1:], 0.1, out)
    args = [np.eye(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((6, n))]
    with pytest.raises(ValueError):
        _terms.constraints(*args, 0.1, np.empty(4 * n + 2 * n * n - 1))
    with pytest.raises(ValueError):
        _terms.constraints(np.eye(n + 1), *args[1:], 0.1, np.empty(4 * n + 2 * n * n))
