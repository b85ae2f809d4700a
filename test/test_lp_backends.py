"""Correctness of the LP support oracles (core/lp_backends.py, core/_simplex.c).

Reference: HiGHS (``highs`` backend, tightened tolerances) and, where it exists, a closed form.
Every exact backend must match the reference value within VALUE_TOL (relative to max(1, |v|)),
return an argmax that satisfies every row within FEAS_TOL * max(1, |b|) and whose objective is the
reported value.  ``osqp`` (ADMM, documented inexact) is held to OSQP_VALUE_TOL / OSQP_FEAS_TOL.
"""
from __future__ import annotations

import numpy as np
import pytest

from reachable_space_ros.core import _simplex
from reachable_space_ros.core.lp_backends import (
    FEASIBILITY_TOLERANCE,
    LpError,
    LpStatus,
    available_backends,
    make_solver,
    prepare_lp,
)

VALUE_TOL = 1e-9
FEAS_TOL = 1e-9
OSQP_VALUE_TOL = 2e-3
OSQP_FEAS_TOL = 2e-3
EXACT = ("native", "highs", "glpk", "scipy")
ALL = EXACT + ("osqp",)


# ---------------------------------------------------------------------------------------------
# Problem generators (each returns lower, upper, G, h of a NON-EMPTY set)
# ---------------------------------------------------------------------------------------------
def _unit_rows(rng: np.random.Generator, m: int, n: int) -> np.ndarray:
    G = rng.normal(size=(m, n))
    return G / np.linalg.norm(G, axis=1, keepdims=True)


def random_set(rng, n=7, m=14, width=1.0):
    """Box around 0, rows whose half-spaces keep an interior point x0 strictly inside."""
    lo = -rng.uniform(0.2, 1.0, n) * width
    up = rng.uniform(0.2, 1.0, n) * width
    x0 = rng.uniform(0.5 * lo, 0.5 * up)
    G = _unit_rows(rng, m, n) * rng.uniform(0.5, 3.0, (m, 1))  # unnormalised on purpose
    h = G @ x0 + rng.uniform(0.01, 0.5, m) * width * np.linalg.norm(G, axis=1)
    return lo, up, G, h


def degenerate_set(rng, n=7, m=200):
    """Many rows through one box corner v (box-tight + row-tight), plus duplicated rows."""
    lo, up = -np.ones(n), np.ones(n)
    v = np.where(rng.random(n) < 0.5, lo, up)
    x0 = 0.3 * rng.uniform(-1, 1, n)
    G = _unit_rows(rng, m, n)
    G[G @ (x0 - v) > 0] *= -1.0          # x0 strictly inside every row through v
    h = G @ v
    k = m // 4                            # a quarter of the rows are far from v
    h[:k] += rng.uniform(0.0, 0.5, k)
    G = np.vstack([G, G[:20], 3.0 * G[20:40]])   # exact and scaled duplicates
    h = np.concatenate([h, h[:20], 3.0 * h[20:40]])
    return lo, up, G, h


def integer_set(rng, n=7, m=60):
    """Rows in {-1,0,1}^n with right-hand sides in {0,1}: massively degenerate vertices."""
    G = rng.integers(-1, 2, size=(m, n)).astype(float)
    G = G[np.abs(G).sum(axis=1) > 0]
    h = rng.integers(0, 2, size=G.shape[0]).astype(float)
    return -np.ones(n), np.ones(n), G, h


def panda_like_set(rng, n=7, k=100):
    """The shape of our formulation: box, 2n torque rows (+-M rows), k plane rows."""
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    lo = -rng.uniform(0.001, 0.05, n)
    up = rng.uniform(0.001, 0.05, n)
    tau = rng.uniform(0.5, 2.0, n)
    G = np.vstack([M, -M, _unit_rows(rng, k, n)])
    h = np.concatenate([tau, tau, rng.uniform(0.0, 0.03, k)])
    return lo, up, G, h


def directions(rng, K, n):
    D = rng.normal(size=(K, n))
    return D / np.linalg.norm(D, axis=1, keepdims=True)


def walk_directions(rng, K, n, step=0.1):
    """Consecutive directions close to each other, like the ICHM face normals."""
    out = np.empty((K, n))
    c = rng.normal(size=n)
    for i in range(K):
        c = c / np.linalg.norm(c)
        out[i] = c
        c = c + step * rng.normal(size=n)
    return out


# ---------------------------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------------------------
def assert_feasible(lo, up, G, h, Y, tol=FEAS_TOL):
    d = prepare_lp(lo, up, G, h)
    with np.errstate(invalid="ignore"):
        over = np.where(np.isfinite(d.upper), (Y - d.upper) / np.maximum(1.0, np.abs(d.upper)), 0)
        under = np.where(np.isfinite(d.lower), (d.lower - Y) / np.maximum(1.0, np.abs(d.lower)), 0)
    worst = max(over.max(), under.max())
    assert worst <= tol, f"box violated by {worst}"
    if d.m:
        rows = (Y @ d.G.T - d.h) / np.maximum(1.0, np.abs(d.h))
        assert rows.max() <= tol, f"row violated by {rows.max()}"


def assert_values_close(v, ref, tol):
    err = np.abs(v - ref) / np.maximum(1.0, np.abs(ref))
    assert err.max() <= tol, f"value error {err.max()} (index {int(err.argmax())})"


def check_backend(name, data, C, ref_values):
    return check_backend_solver(make_solver(name, *data), data, C, ref_values)


def check_backend_solver(s, data, C, ref_values):
    lo, up, G, h = data
    assert s.feasible
    Y, v = s.maximize(C)
    assert Y.shape == C.shape and v.shape == (C.shape[0],)
    assert np.isfinite(Y).all() and np.isfinite(v).all()
    vtol, ftol = (VALUE_TOL, FEAS_TOL) if s.exact else (OSQP_VALUE_TOL, OSQP_FEAS_TOL)
    assert_feasible(lo, up, G, h, Y, ftol)
    np.testing.assert_allclose(np.einsum("ij,ij->i", C, Y), v, rtol=0, atol=1e-12)
    assert_values_close(v, ref_values, vtol)
    return Y, v


def reference(data, C):
    s = make_solver("highs", *data)
    assert s.feasible
    return s.maximize(C)[1]


# ---------------------------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------------------------
def test_all_backends_available():
    assert set(available_backends()) == set(ALL)
    assert available_backends()[0] == "native"


def test_status_codes_match_c_module():
    assert _simplex.OPTIMAL == LpStatus.OPTIMAL
    assert _simplex.INFEASIBLE == LpStatus.INFEASIBLE
    assert _simplex.UNBOUNDED == LpStatus.UNBOUNDED
    assert _simplex.ITERATION_LIMIT == LpStatus.ITERATION_LIMIT
    assert _simplex.NUMERICAL == LpStatus.NUMERICAL
    assert _simplex.FEASIBILITY_TOLERANCE == FEASIBILITY_TOLERANCE


@pytest.mark.parametrize("name", ALL)
def test_box_only_matches_closed_form(name):
    rng = np.random.default_rng(1)
    n = 7
    lo, up = -rng.uniform(0.1, 1, n), rng.uniform(0.1, 1, n)
    C = directions(rng, 30, n)
    expected = np.where(C > 0, up, lo)
    s = make_solver(name, lo, up, np.zeros((0, n)), np.zeros(0))
    Y, v = s.maximize(C)
    tol = 1e-9 if s.exact else 1e-3
    np.testing.assert_allclose(Y, expected, atol=tol)
    assert_values_close(v, np.einsum("ij,ij->i", C, expected), tol)


@pytest.mark.parametrize("name", EXACT)
@pytest.mark.parametrize("m", [14, 50, 300])
def test_random_sets_agree_with_highs(name, m):
    rng = np.random.default_rng(100 + m)
    data = random_set(rng, m=m)
    C = walk_directions(rng, 40, 7) if name != "scipy" else directions(rng, 15, 7)
    check_backend(name, data, C, reference(data, C))


def test_osqp_documented_accuracy():
    """OSQP's contract: answers within OSQP_VALUE_TOL / OSQP_FEAS_TOL, or LpError(ITERATION_LIMIT)
    on a small fraction of LPs (ADMM stalls on LPs), never a silently wrong answer."""
    rng = np.random.default_rng(31)
    failures = total = 0
    for data in (random_set(rng, m=14), random_set(rng, m=40), panda_like_set(rng, k=10)):
        C = walk_directions(rng, 30, 7)
        ref = reference(data, C)
        s = make_solver("osqp", *data)
        assert s.feasible
        for c, r in zip(C, ref):
            total += 1
            try:
                y, v = s.maximize(c)
            except LpError as err:
                assert err.status == LpStatus.ITERATION_LIMIT
                failures += 1
                continue
            assert_feasible(*data, y[None], OSQP_FEAS_TOL)
            assert_values_close(np.array([v]), np.array([r]), OSQP_VALUE_TOL)
    assert failures <= 0.1 * total


@pytest.mark.parametrize("name", EXACT)
@pytest.mark.parametrize("make", [degenerate_set, integer_set, panda_like_set])
def test_degenerate_sets_agree_with_highs(name, make):
    rng = np.random.default_rng(7)
    data = make(rng)
    C = np.vstack([walk_directions(rng, 30, 7), directions(rng, 20, 7)])
    if name == "scipy":
        C = C[::4]
    check_backend(name, data, C, reference(data, C))


def test_native_large_degenerate_plane_sets():
    """k ~ 1000 plane rows, many through one vertex, ICHM-like direction sequence."""
    rng = np.random.default_rng(11)
    for data in (degenerate_set(rng, m=1000), panda_like_set(rng, k=1000),
                 random_set(rng, m=1000)):
        C = np.vstack([walk_directions(rng, 150, 7, step=0.05), directions(rng, 50, 7)])
        check_backend("native", data, C, reference(data, C))


@pytest.mark.parametrize("n", [2, 3, 5, 12, 20])
@pytest.mark.parametrize("name", EXACT)
def test_other_dimensions(name, n):
    rng = np.random.default_rng(200 + n)
    for data in (random_set(rng, n=n, m=3 * n), degenerate_set(rng, n=n, m=5 * n + 40)):
        C = directions(rng, 25 if name != "scipy" else 6, n)
        check_backend(name, data, C, reference(data, C))


@pytest.mark.parametrize("name", ALL)
def test_tiny_and_flat_boxes(name):
    rng = np.random.default_rng(3)
    n = 7
    lo, up, G, h = random_set(rng, m=30, width=1e-6)
    up[2] = lo[2] = 0.0               # a fixed variable (zero-width box side)
    G = np.vstack([G, np.eye(n)[3]])  # and a row that coincides with an upper bound
    h = np.concatenate([h, [up[3]]])
    data = (lo, up, G, h)
    C = directions(rng, 20, n)
    Y, _ = check_backend(name, data, C, reference(data, C))
    assert np.abs(Y[:, 2]).max() <= (1e-9 if name != "osqp" else 1e-3)


def test_single_point_set():
    """Rows through a corner from all sides: the set is that one point."""
    n = 7
    lo, up = -np.ones(n), np.ones(n)
    rng = np.random.default_rng(5)
    G = _unit_rows(rng, 40, n)
    G = np.vstack([G, -G])
    h = np.zeros(G.shape[0])
    for name in EXACT:
        s = make_solver(name, lo, up, G, h)
        assert s.feasible
        Y, v = s.maximize(directions(rng, 10, n))
        np.testing.assert_allclose(Y, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_infeasible_sets(name):
    n = 7
    lo, up = -np.ones(n), np.ones(n)
    cases = [
        (np.ones((1, n)), np.array([-n - 0.1])),  # below the box minimum (barely: see below)
        (np.vstack([np.eye(n)[0], -np.eye(n)[0]]), np.array([-0.5, -0.5])),  # y0<=-.5, y0>=.5
    ]
    rng = np.random.default_rng(9)
    G, h = _unit_rows(rng, 50, n), np.full(50, 0.1)
    G = np.vstack([G, np.ones(n)])
    h = np.concatenate([h, [-n - 0.1]])
    cases.append((G, h))
    for G, h in cases:
        s = make_solver(name, lo, up, G, h)
        assert not s.feasible
        with pytest.raises(LpError) as err:
            s.maximize(np.ones(n))
        assert err.value.status == LpStatus.INFEASIBLE
    # empty from the data alone
    assert not make_solver(name, up, lo, np.zeros((0, n)), np.zeros(0)).feasible
    assert not make_solver(name, lo, up, np.ones((1, n)), [-np.inf]).feasible
    assert not make_solver(name, lo, up, np.zeros((1, n)), [-1.0]).feasible


@pytest.mark.parametrize("name", EXACT)
def test_barely_infeasible_and_barely_feasible(name):
    n = 7
    lo, up = -np.ones(n), np.ones(n)
    g = np.ones((1, n)) / np.sqrt(n)
    corner = -np.sqrt(n)               # min of g.y over the box
    assert not make_solver(name, lo, up, g, [corner - 1e-6]).feasible
    s = make_solver(name, lo, up, g, [corner + 1e-7])
    assert s.feasible
    Y, v = s.maximize(np.eye(n))
    assert_feasible(lo, up, g, [corner + 1e-7], Y)


@pytest.mark.parametrize("name", EXACT)
def test_unbounded_raises(name):
    """Infinite bounds are allowed; an objective unbounded on the set raises UNBOUNDED."""
    n = 7
    lo, up = np.full(n, -np.inf), np.ones(n)
    s = make_solver(name, lo, up, np.zeros((0, n)), np.zeros(0))
    assert s.feasible
    with pytest.raises(LpError) as err:
        s.maximize(-np.eye(n)[0])
    assert err.value.status == LpStatus.UNBOUNDED
    y, v = s.maximize(np.ones(n))      # bounded direction still works afterwards
    assert v == pytest.approx(n, abs=1e-9)


@pytest.mark.parametrize("name", EXACT)
def test_infinite_bounds_closed_by_rows(name):
    """No box at all, a bounded polytope from rows only, and a free variable with c_j = 0."""
    rng = np.random.default_rng(4)
    n = 6
    lo, up = np.full(n, -np.inf), np.full(n, np.inf)
    # y_j <= 1 and -(y_0 + ... + y_4) <= 1 bound y_0..y_4; y_5 appears in no row.
    sum_row = -np.r_[np.ones(5), 0.0]
    G = np.vstack([np.eye(n)[:5], sum_row, _unit_rows(rng, 20, n) * np.r_[np.ones(5), 0.0]])
    h = np.concatenate([np.ones(5), [1.0], rng.uniform(0.1, 1.0, 20)])
    C = directions(rng, 15, n)
    C[:, 5] = 0.0                      # y5 is free and does not matter
    data = (lo, up, G, h)
    check_backend(name, data, C, reference(data, C))


@pytest.mark.parametrize("name", ALL)
def test_batched_and_single_calls_agree(name):
    rng = np.random.default_rng(21)
    data = random_set(rng, m=40)
    C = walk_directions(rng, 12, 7)
    Yb, vb = make_solver(name, *data).maximize(C)
    s = make_solver(name, *data)
    singles = [s.maximize(c) for c in C]
    assert all(y.shape == (7,) and np.ndim(v) == 0 for y, v in singles)
    vs = np.array([v for _, v in singles])
    assert_values_close(vs, vb, VALUE_TOL if name != "osqp" else OSQP_VALUE_TOL)
    if name == "native":
        # batched in the given order (no nearest-neighbour reordering) = the same warm-start
        # sequence as the single calls: bit-identical
        raw = make_solver(name, *data)._s
        Y, v = np.empty_like(C), np.empty(len(C))
        st = np.empty(len(C), dtype=np.int32)
        assert raw.maximize_into(C, Y, v, st, reorder=False) == 0
        assert np.array_equal(Y, np.array([y for y, _ in singles]))
        assert np.array_equal(v, vs)


@pytest.mark.parametrize("name", EXACT)
def test_warm_start_order_does_not_change_values(name):
    rng = np.random.default_rng(22)
    data = degenerate_set(rng, m=120)
    C = directions(rng, 30 if name != "scipy" else 8, 7)
    _, v = make_solver(name, *data).maximize(C)
    perm = rng.permutation(C.shape[0])
    s = make_solver(name, *data)
    _, vp = s.maximize(C[perm])
    _, vr = s.maximize(C[::-1])      # and continuing from wherever the last walk ended
    assert_values_close(vp, v[perm], VALUE_TOL)
    assert_values_close(vr, v[::-1], VALUE_TOL)


def test_native_deterministic_and_reset():
    rng = np.random.default_rng(23)
    data = degenerate_set(rng, m=300)
    C = directions(rng, 60, 7)
    a = make_solver("native", *data)
    b = make_solver("native", *data)
    Ya, va = a.maximize(C)
    Yb, vb = b.maximize(C)
    assert np.array_equal(Ya, Yb) and np.array_equal(va, vb)
    a.reset()
    Yc, vc = a.maximize(C)
    assert np.array_equal(Ya, Yc) and np.array_equal(va, vc)
    assert a.pivots > 0


def test_native_warm_start_is_cheap():
    """Repeating an objective from its own optimum needs no pivot (the warm-start contract)."""
    rng = np.random.default_rng(24)
    s = make_solver("native", *panda_like_set(rng, k=300))
    c = directions(rng, 1, 7)
    s.maximize(c)
    before = s.pivots
    s.maximize(np.repeat(c, 50, axis=0))
    assert s.pivots == before


def test_native_fallback_when_walks_fail():
    """A pivot cap of 1 defeats the warm and both cold walks on LPs that need more pivots:
    those LPs are re-solved by HiGHS (and checked), or raise with fallback=None."""
    rng = np.random.default_rng(25)
    data = random_set(rng, m=60)
    C = directions(rng, 20, 7)
    ref = reference(data, C)
    s = make_solver("native", *data, max_iter=1)
    Y, v = check_backend_solver(s, data, C, ref)
    assert s.fallbacks > 0 and s.restarts >= s.fallbacks
    strict = make_solver("native", *data, max_iter=1, fallback=None)
    with pytest.raises(LpError) as err:
        strict.maximize(C)
    assert err.value.status == LpStatus.ITERATION_LIMIT
    with pytest.raises(ValueError):
        make_solver("native", *data, fallback="nope")


def test_native_drops_box_redundant_rows():
    """Rows that hold on the whole box never bind: the C solver keeps only the others."""
    rng = np.random.default_rng(26)
    n = 7
    lo, up, G, h = random_set(rng, m=20)
    far = _unit_rows(rng, 30, n)
    G2 = np.vstack([G, far])
    h2 = np.concatenate([h, np.abs(far).sum(axis=1)])      # >= max over the box [-1, 1]^n
    s = make_solver("native", lo, up, G2, h2)
    assert s._s.m == 50 and s._s.rows <= 20
    C = directions(rng, 20, n)
    check_backend_solver(s, (lo, up, G2, h2), C, reference((lo, up, G2, h2), C))


def test_c_module_rejects_bad_buffers():
    n = 3
    lo, up = -np.ones(n), np.ones(n)
    G, h = np.ones((1, n)), np.ones(1)
    with pytest.raises(TypeError):
        _simplex.Solver(lo.astype(np.float32), up, G, h)
    with pytest.raises(ValueError):
        _simplex.Solver(lo, up, np.ones((1, n + 1)), h)
    with pytest.raises(ValueError):
        _simplex.Solver(lo, up, G, np.array([np.nan]))
    s = _simplex.Solver(lo, up, G, h)
    C = np.ones((2, n))
    with pytest.raises(TypeError):
        s.maximize_into(C, np.empty((2, n)), np.empty(2), np.empty(2))  # status must be int32
    with pytest.raises(ValueError):
        s.maximize_into(C, np.empty((3, n)), np.empty(2), np.empty(2, dtype=np.int32))
    with pytest.raises((TypeError, ValueError)):  # numpy refuses the C-contiguous export
        s.maximize_into(C, np.empty((2, n))[:, ::-1], np.empty(2), np.empty(2, dtype=np.int32))


@pytest.mark.parametrize("name", EXACT)
def test_input_validation(name):
    n = 4
    lo, up = -np.ones(n), np.ones(n)
    with pytest.raises(ValueError):
        make_solver(name, lo, up, np.ones((2, n + 1)), np.ones(2))
    with pytest.raises(ValueError):
        make_solver(name, lo, up, np.ones((2, n)), np.ones(3))
    with pytest.raises(ValueError):
        make_solver(name, [np.nan] * n, up, np.ones((1, n)), np.ones(1))
    with pytest.raises(ValueError):
        make_solver(name, lo, up, np.full((1, n), np.inf), np.ones(1))
    s = make_solver(name, lo, up, np.ones((1, n)), np.ones(1))
    with pytest.raises(ValueError):
        s.maximize(np.ones((2, n + 1)))
    with pytest.raises(ValueError):
        s.maximize(np.full(n, np.nan))
    y, v = s.maximize(np.zeros(n))      # zero objective: any feasible point, value 0
    assert v == 0.0
    assert_feasible(lo, up, np.ones((1, n)), np.ones(1), y[None])
    Y, vals = s.maximize(np.zeros((0, n)))
    assert Y.shape == (0, n) and vals.shape == (0,)
    with pytest.raises(ValueError):
        make_solver("nope", lo, up, np.ones((1, n)), np.ones(1))


def test_lp_error_is_runtime_error():
    assert issubclass(LpError, RuntimeError)
    e = LpError("x", LpStatus.NUMERICAL, "native", 3)
    assert e.status is LpStatus.NUMERICAL and e.index == 3 and e.backend == "native"
