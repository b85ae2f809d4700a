"""The ground truth (evaluation/truth.py), its metrics (evaluation/metrics.py) and
`reachable-space evaluate --truth` end to end."""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from reachable_space_ros.core.hull import convex_hull
from reachable_space_ros.core.reachable_space import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import Rollout, segment_of_step
from reachable_space_ros.evaluation.evaluate import EvaluationError
from reachable_space_ros.evaluation.metrics import distance_to_set, truth_metrics
from reachable_space_ros.evaluation.truth import (
    SEMANTICS,
    GroundTruth,
    TruthError,
    TruthSettings,
    TruthSolver,
    _Pool,
    _Problem,
    fibonacci_directions,
    linear_start,
)
from reachable_space_ros.evaluation.truth_run import (
    TRUTH_HORIZONS,
    TruthRunSettings,
    check_models,
    run_truth_evaluation,
    truth_cache_path,
    truth_seed,
    truth_summary,
)

Q_STAR = np.array([0.0, 0.0, 0.0, -math.pi / 2, 0.0, 3 * math.pi / 5, 0.0])
CORNERS = np.array(list(itertools.product([-1.0, 1.0], repeat=3)))


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.panda()


# ---------------------------------------------------------------------------- metrics
def test_metrics_cube_in_cube_exact() -> None:
    """S = [-1, 1]^3 around the truth [-0.5, 0.5]^3 and the other way round: exact values."""
    outer, inner_pts = convex_hull(CORNERS), 0.5 * CORNERS
    inner = convex_hull(inner_pts)
    m = truth_metrics(outer, inner_pts, inner)
    assert (m.coverage, m.volume_ratio, m.hausdorff_out_mm) == (1.0, 8.0, 0.0)
    assert m.hausdorff_in_mm == pytest.approx(500.0 * math.sqrt(3), abs=1e-9)
    T = np.vstack([CORNERS, np.zeros((1, 3))])          # 8 corners outside, the centre inside
    m = truth_metrics(inner, T, outer)
    assert m.coverage == pytest.approx(1 / 9)
    assert m.volume_ratio == pytest.approx(1 / 8)
    assert m.hausdorff_out_mm == pytest.approx(500.0 * math.sqrt(3), abs=1e-9)
    assert m.hausdorff_in_mm == 0.0
    # the 1 mm slack: a truth 0.9 mm outside a face is covered, 1.1 mm is not
    m = truth_metrics(outer, np.array([[1.0009, 0, 0], [0, 1.0011, 0]]), inner)
    assert m.coverage == 0.5 and m.hausdorff_out_mm == pytest.approx(1.1, abs=1e-9)


def test_distance_to_set_exact_at_faces_edges_corners() -> None:
    cube = convex_hull(CORNERS)
    pts = np.array([[2, 0, 0], [2, 2, 0], [2, 2, 2], [0.5, 0.2, -0.9], [-1, 0.3, 1.0],
                    [0, -3, 0.5]])
    d = distance_to_set(pts, cube)
    assert d == pytest.approx([1.0, math.sqrt(2), math.sqrt(3), 0.0, 0.0, 2.0], abs=1e-12)


def test_metrics_without_a_set_have_no_nan() -> None:
    inner = convex_hull(0.5 * CORNERS)
    m = truth_metrics(None, 0.5 * CORNERS, inner)
    assert m.coverage == 0.0 and m.volume_ratio == 0.0
    assert m.hausdorff_out_mm is None and m.hausdorff_in_mm is None and m.reason


def test_summary_schema() -> None:
    rows = [{"model": "linear", "horizon": 0.15, "truth_status": "OK", "coverage": c,
             "volume_ratio": v, "hausdorff_out_mm": 1.0, "hausdorff_in_mm": 2.0, "compute_ms": 3.0}
            for c, v in ((1.0, 1.0), (0.5, 3.0))]
    s = truth_summary("clamp", ("linear", "cube"), (0.15,), rows)
    assert s == {"semantics": "clamp", "models": {
        "linear": {"0.15": {"coverage": 0.75, "volume_ratio": 2.0, "hausdorff_out_mm": 1.0,
                            "hausdorff_in_mm": 2.0, "compute_ms": 3.0, "n": 2}},
        "cube": {"0.15": {"coverage": None, "volume_ratio": None, "hausdorff_out_mm": None,
                          "hausdorff_in_mm": None, "compute_ms": None, "n": 0}}}}


# ---------------------------------------------------------------------------- the truth
def _random_admissible_points(panda, semantics: str, horizon: float, seed: int) -> np.ndarray:
    """Positions of random admissible torques (profiles), drawn independently of the truth."""
    ro = Rollout(panda)
    lim = panda.limits
    K = 4 if semantics == "any" else 1
    rng = np.random.default_rng(seed)
    U = rng.uniform(lim.tau_min, lim.tau_max, size=(60, K, panda.n))
    import pinocchio as pin
    g = pin.computeGeneralizedGravity(panda.model, panda.model.createData(), Q_STAR)
    pts = []
    for a in (1.0, 0.3, 0.1, 0.03):
        traj = ro.simulate(Q_STAR, np.zeros(panda.n), g + a * (U - g), horizon, semantics)
        ok = traj.admissible(1e-9)
        pts.append(traj.x[ok, 1:].reshape(-1, 3))
    return np.vstack(pts)


@pytest.mark.parametrize("semantics", SEMANTICS)
def test_truth_support_dominates_random_samples(panda, semantics) -> None:
    horizon = 0.05
    solver = TruthSolver(panda, TruthSettings(directions=12, restarts=0, interior=40))
    truth = solver.solve(Q_STAR, np.zeros(7), horizon, semantics,
                         linear=linear_start(panda, Q_STAR, np.zeros(7), horizon))
    assert truth.status == "OK", truth.reason
    X = _random_admissible_points(panda, semantics, horizon, seed=123)
    assert X.shape[0] > 100
    best_random = (X @ truth.directions.T).max(axis=0)
    assert np.all(truth.support_values >= best_random - 1e-9)
    # and by a margin: the optimiser, not luck (random torques stay well inside)
    assert np.median(truth.support_values - best_random) > 1e-3
    assert np.isfinite(truth.points).all() and truth.volume > 0
    assert truth.summary()["rollouts"] > 0


def test_lockstep_batches_are_deterministic_and_match_one_at_a_time(panda) -> None:
    """Solves run in lockstep threads whose rollouts are batched: the result must not depend
    on the thread timing (two runs bit-identical), and batching (waves of 6 directions) must
    find the same set as solving one direction at a time, within the optimiser's spread."""
    horizon = 0.05
    lin = linear_start(panda, Q_STAR, np.zeros(7), horizon)
    base = TruthSettings(directions=12, restarts=1, restart_every=4, interior=16)
    runs = [TruthSolver(panda, base.replace(batch=b)).solve(Q_STAR, np.zeros(7), horizon,
                                                             "admissible", linear=lin, seed=5)
            for b in (6, 6, 1)]
    assert all(t.status == "OK" for t in runs)
    assert np.array_equal(runs[0].support_values, runs[1].support_values)
    assert np.array_equal(runs[0].points, runs[1].points)
    assert np.abs(runs[0].support_values - runs[2].support_values).max() < 2e-3
    assert runs[0].volume == pytest.approx(runs[2].volume, rel=0.02)


@pytest.mark.parametrize("semantics", SEMANTICS)
@pytest.mark.parametrize("shortcut", ["trials", "memo"])
def test_rollout_shortcuts_change_no_truth(panda, semantics, shortcut, monkeypatch) -> None:
    """Two ways the truth saves rollouts, each switched off in turn: SLSQP's trial points are
    simulated without sensitivities (_Problem.evaluate_batch's ``grads``), the accepted ones
    again with them ("trials"), and results are kept by profile (_Problem.MEMO; with the
    repair's scalings walked 3 at a time: "memo"). The truth must be bit for bit the one that
    simulates every request with sensitivities / again, with fewer rollouts with
    sensitivities."""
    from reachable_space_ros.evaluation import truth as truth_module
    horizon = 0.1
    lin = linear_start(panda, Q_STAR, np.zeros(7), horizon)
    settings = TruthSettings(directions=12, restarts=1, restart_every=4, interior=16, batch=6,
                             polish=2)
    lazy = TruthSolver(panda, settings).solve(Q_STAR, np.zeros(7), horizon, semantics,
                                              linear=lin, seed=5)
    if shortcut == "trials":
        plain = truth_module._Problem.evaluate_batch
        monkeypatch.setattr(truth_module._Problem, "evaluate_batch",
                            lambda self, U, grads=True, admit=True: plain(self, U, True, admit))
    else:
        monkeypatch.setattr(truth_module._Problem, "MEMO", 0)
    every = TruthSolver(panda, settings).solve(Q_STAR, np.zeros(7), horizon, semantics,
                                               linear=lin, seed=5)
    assert lazy.status == every.status == "OK"
    for name in ("support_values", "support_points", "profiles", "points"):
        assert np.array_equal(getattr(lazy, name), getattr(every, name)), name
    assert lazy.solves == every.solves and 0 < lazy.rollouts <= every.rollouts
    if shortcut == "trials" or semantics != "clamp":   # (this small clamp case repeats none)
        assert lazy.rollouts < every.rollouts


def test_in_batch_merge_keeps_the_values_when_the_derivatives_fail(panda, monkeypatch) -> None:
    """One batch asking for a profile with and without the derivatives simulates it once with
    them; where that rollout is None (non-finite derivatives) the row without them must still
    get the values of a plain rollout (as in a batch of its own), and they join the pool once
    (a later request, served from the memo, adds nothing)."""
    solver = TruthSolver(panda, TruthSettings(directions=12))
    prob = _Problem(solver, Q_STAR, np.zeros(7), 0.05, "admissible")
    ref = _Problem(solver, Q_STAR, np.zeros(7), 0.05, "admissible")
    u = prob.u_of(solver._holding_torque(Q_STAR, np.zeros(7)) + 0.01)
    expect = ref.evaluate_batch(u[None], False, False)[0]
    assert expect is not None and expect[4] <= solver.settings.feasibility_tol
    margins = prob._margins
    monkeypatch.setattr(prob, "_margins", lambda traj, grads=True: (
        [None] * traj.x.shape[0] if grads else margins(traj, grads)))
    size = prob.pool.size
    with_d, without = prob.evaluate_batch(np.stack([u, u]), np.array([True, False]))
    assert with_d is None
    assert without is not None and without[1] is None
    for a, b in zip(without, expect):
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
    assert prob.pool.size == size + expect[0].shape[0] - 1       # x_1 .. x_N, once
    again = prob.evaluate_batch(u[None], False)[0]
    assert again is not None and np.array_equal(again[0], expect[0])
    assert prob.pool.size == size + expect[0].shape[0] - 1


def test_clamp_polish_only_gains_and_keeps_its_points_reachable(panda) -> None:
    """The derivative-free polish of the clamp truth: no direction loses, some gain, and every
    polished value is the simulated end point of its own torque."""
    from reachable_space_ros.evaluation.truth import _Problem
    solver = TruthSolver(panda, TruthSettings(directions=8, polish=6))
    prob = _Problem(solver, Q_STAR, np.zeros(7), 0.1, "clamp")
    D = fibonacci_directions(8)
    U = np.zeros((8, 7))
    ends = Rollout(panda).simulate(Q_STAR, np.zeros(7), prob.tau_c + prob.tau_h * U, 0.1,
                                   "clamp").x[:, -1]
    val = np.einsum("ik,ik->i", D, ends)
    before = val.copy()
    solver._polish(prob, D, val, U, ends)
    assert np.all(val >= before) and np.all(val > before + 1e-3)
    again = Rollout(panda).simulate(Q_STAR, np.zeros(7), prob.tau_c + prob.tau_h * U, 0.1,
                                    "clamp").x[:, -1]
    assert np.allclose(again, ends, atol=1e-12)
    assert np.allclose(np.einsum("ik,ik->i", D, again), val, atol=1e-12)


def test_truth_equals_the_exact_linear_model_on_a_cartesian_robot() -> None:
    """Prismatic joints (constant M, no velocity terms): the linear model is exact, so the
    admissible truth's support must match P_x's in every direction (within ICHM's δ)."""
    from test_evaluation_metrics import CARTESIAN_URDF
    robot = RobotModel.from_urdf(urdf_xml=CARTESIAN_URDF, tip_frame="tip")
    q0, dq0, horizon = np.array([0.3, 0.0, 0.1, -0.2]), np.zeros(4), 0.2
    poly = ReachableSpaceComputer(robot).compute(q0, dq0, options=ReachableSpaceOptions(
        horizon=horizon, warm_start=False, time_limit=None, tolerance=1e-4))
    truth = TruthSolver(robot, TruthSettings(directions=20, restarts=1, interior=20)).solve(
        q0, dq0, horizon, "admissible", linear=poly)
    assert truth.status == "OK", truth.reason
    h_poly = (poly.vertices @ truth.directions.T).max(axis=0)
    assert np.abs(truth.support_values - h_poly).max() < 1e-3
    m = truth_metrics(poly, truth.points, truth.hull)
    assert m.coverage == 1.0 and m.hausdorff_out_mm < 1.0


def test_bad_input_gives_a_clear_error_or_status(panda, monkeypatch) -> None:
    solver = TruthSolver(panda, TruthSettings(directions=8, restarts=0, interior=8))
    with pytest.raises(TruthError, match="whole number"):
        solver.solve(Q_STAR, np.zeros(7), 0.123)
    with pytest.raises(TruthError, match="semantics"):
        solver.solve(Q_STAR, np.zeros(7), 0.05, "sometimes")
    with pytest.raises(EvaluationError, match="whole number"):
        TruthRunSettings(horizons=(0.05, 0.0123), models=("linear",))
    with pytest.raises(EvaluationError, match="unknown model"):
        check_models(("linear", "magic"))
    with pytest.raises(EvaluationError, match="unknown nonlinear preset 'fastest'"):
        TruthRunSettings(models=("nonlinear",), nonlinear_preset="fastest")
    # at a joint limit moving out at full speed: no torque can stop joint 1 within a step
    lim = panda.limits
    q, dq = Q_STAR.copy(), np.zeros(7)
    q[0], dq[0] = lim.q_max[0], lim.dq_max[0]
    for semantics in ("admissible", "any"):
        t = solver.solve(q, dq, 0.05, semantics)
        assert t.status == "EMPTY" and "first step" in t.reason and t.points.shape == (0, 3)
    assert solver.solve(q, dq, 0.05, "clamp").status == "OK"   # the hardware stops it
    # a diverging simulation: every rollout flagged diverged -> FAILED with a reason, no NaN
    real = Rollout.simulate

    def diverging(self, *args, **kwargs):
        traj = real(self, *args, **kwargs)
        traj.diverged[:] = True
        return traj
    monkeypatch.setattr(Rollout, "simulate", diverging)
    t = solver.solve(Q_STAR, np.zeros(7), 0.05, "admissible")
    assert t.status == "FAILED" and "no admissible torque" in t.reason
    assert json.dumps(t.summary(), allow_nan=False)


def test_fibonacci_directions_are_unit_and_spread() -> None:
    D = fibonacci_directions(200)
    assert np.allclose(np.linalg.norm(D, axis=1), 1.0)
    assert np.abs(D.mean(axis=0)).max() < 0.01
    cos = D @ D.T - 2 * np.eye(200)
    assert math.degrees(math.acos(cos.max())) > 10.0    # no two directions closer than 10 deg


# ---------------------------------------------------------------------------- end to end
def test_evaluate_truth_cli_end_to_end(tmp_path) -> None:
    out = tmp_path / "truth"
    cmd = [sys.executable, "-m", "reachable_space_ros.cli.main", "evaluate", "--truth",
           "--semantics", "admissible", "--models", "linear,cube", "--configs", "3",
           "--horizons", "0.05,0.1", "--directions", "12", "--seed", "3", "--quiet",
           "--workers", "2", "--truth-cache", str(tmp_path / "cache"), "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    summary = json.loads((out / "truth_summary.json").read_text())
    assert summary["semantics"] == "admissible"
    assert set(summary["models"]) == {"linear", "cube"}
    for per in summary["models"].values():
        assert set(per) == {"0.05", "0.1"}
        for row in per.values():
            assert set(row) == {"coverage", "volume_ratio", "hausdorff_out_mm",
                                "hausdorff_in_mm", "compute_ms", "n"}
            assert row["n"] == 3 and 0.0 <= row["coverage"] <= 1.0 and row["volume_ratio"] > 0
    lines = (out / "truth_samples.csv").read_text().splitlines()
    assert len(lines) == 1 + 3 * 2 * 2 and "nan" not in "".join(lines).lower()
    assert (out / "truth_metrics.png").stat().st_size > 1000
    # a rerun reuses the stored truths: the same truth volumes
    again = tmp_path / "again"
    run = subprocess.run(cmd[:-1] + [str(again)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    col = lines[0].split(",").index("truth_volume")
    assert [r.split(",")[col] for r in lines[1:]] == [
        r.split(",")[col] for r in (again / "truth_samples.csv").read_text().splitlines()[1:]
    ]
    bad = subprocess.run(cmd[:-2] + ["--semantics", "maybe", "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "semantics" in bad.stderr and "Traceback" not in bad.stderr
    bad = subprocess.run(cmd[:-2] + ["--nonlinear-preset", "fastest", "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown nonlinear preset 'fastest'" in bad.stderr
    assert "Traceback" not in bad.stderr


# ---------------------------------------------------------------------------- parallel run, cache
_TIMES = {"compute_ms", "compute_s", "cpu_s", "task_wall_s", "task_cpu_s", "task_start",
          "worker", "worker_setup_s"}


def _untimed(result) -> tuple[list[dict], list[dict]]:
    return ([{k: v for k, v in r.items() if k not in _TIMES} for r in result.samples],
            [{k: v for k, v in t.items() if k not in _TIMES} for t in result.truths])


def test_truth_run_tasks_longest_first_and_parallel_equals_serial(tmp_path) -> None:
    small = dict(models=("linear", "cube"), configs=2, horizons=(0.05, 0.1), seed=5,
                 truth=TruthSettings(directions=12, rounds=1, restarts=1, interior=40))
    settings = TruthRunSettings(workers=1, **small)
    assert settings.tasks == 4 and settings.task_order() == [1, 3, 0, 2]   # 0.1 s first
    one = run_truth_evaluation(settings)
    two = run_truth_evaluation(TruthRunSettings(workers=2, **small))
    assert (one.workers, two.workers) == (1, 2)
    assert _untimed(one) == _untimed(two)
    assert [(r["config"], r["horizon"], r["model"]) for r in one.samples] == [
        (c, h, m) for c in range(2) for h in (0.05, 0.1) for m in ("linear", "cube")]
    assert all(t["status"] == "OK" for t in one.truths)
    # a run in chunks (--first-config): configuration 1 alone gives the same rows and truths
    second = run_truth_evaluation(TruthRunSettings(workers=1, first_config=1,
                                                   **dict(small, configs=1)))
    rows, truths = _untimed(one)
    assert _untimed(second) == ([r for r in rows if r["config"] == 1],
                                [t for t in truths if t["config"] == 1])
    with pytest.raises(EvaluationError, match="first_config"):
        TruthRunSettings(first_config=-1, models=("linear",))
    # each task's timing (bench_truth.py --eval-dir): within the run, on one of its workers
    assert len({t["worker"] for t in two.truths}) <= 2
    for t in two.truths:
        assert 0 < t["task_wall_s"] <= two.wall_time_s and t["worker_setup_s"] > 0
        assert two.started <= t["task_start"] <= two.started + two.wall_time_s
    # the cache: a rerun with other models reuses every truth (no new file, same truths);
    # a changed truth setting computes (and stores) new ones
    cache = tmp_path / "cache"
    first = run_truth_evaluation(TruthRunSettings(workers=1, truth_cache=str(cache), **small))
    files = sorted(cache.iterdir())
    assert len(files) == 4 and _untimed(first)[1] == _untimed(one)[1]
    again = run_truth_evaluation(TruthRunSettings(
        workers=1, truth_cache=str(cache), **dict(small, models=("cube",))))
    assert sorted(cache.iterdir()) == files
    assert [t["volume"] for t in again.truths] == [t["volume"] for t in one.truths]
    assert [t["cpu_s"] for t in again.truths] == [t["cpu_s"] for t in first.truths]  # loaded
    assert [t["truth_cached"] for t in first.truths + again.truths] == [False] * 4 + [True] * 4
    changed = run_truth_evaluation(TruthRunSettings(
        workers=1, truth_cache=str(cache),
        **dict(small, truth=small["truth"].replace(rounds=0))))   # type: ignore[attr-defined]
    assert len(list(cache.iterdir())) == 8 and changed.truths[0]["status"] == "OK"


def test_refined_truths_have_their_own_cache_key_and_judge_the_models(tmp_path) -> None:
    """evaluate --truth-rounds R: the models are judged against each truth continued by up to R
    rounds (TruthSolver.refine, until a round adds < refine_stop_mm), cached under the truth's
    key plus R and the stop; the plain truth keeps its own entry and meaning, and a rerun loads
    both."""
    small = dict(models=("linear",), configs=1, horizons=(0.5,), seed=2, workers=1,
                 truth=TruthSettings(directions=16, rounds=0, restarts=0, interior=16, batch=8),
                 truth_cache=str(tmp_path))     # (rounds 0: the first pass only, to refine)
    plain = run_truth_evaluation(TruthRunSettings(**small))
    assert plain.truths[0]["status"] == "OK"
    plain_file, = tmp_path.iterdir()
    refined = run_truth_evaluation(TruthRunSettings(refine_rounds=2, refine_stop_mm=0.5, **small))
    t0, t1 = plain.truths[0], refined.truths[0]
    assert 1 <= t1["extra_rounds"] <= 2 and t0["extra_rounds"] == 0
    assert t1["volume"] > t0["volume"] and t1["solves"] > t0["solves"]
    q, dq = np.array(plain.samples[0]["q"]), np.array(plain.samples[0]["dq"])
    seed = truth_seed(2, 0, 0.5, (0.5,))
    path = truth_cache_path(tmp_path, q, dq, 0.5, "admissible", seed, small["truth"], (2, 0.5))
    assert sorted(tmp_path.iterdir()) == sorted([plain_file, path])
    assert plain_file == truth_cache_path(tmp_path, q, dq, 0.5, "admissible", seed,
                                          small["truth"])
    ref = GroundTruth.load(path)
    assert np.all(ref.support_values >= GroundTruth.load(plain_file).support_values)
    # the models are judged against the refined truth (here a larger hull: a smaller ratio),
    # and, in the same row, against the plain one: the plain run's values
    assert refined.samples[0]["truth_volume"] == pytest.approx(ref.volume)
    assert refined.samples[0]["volume_ratio"] < plain.samples[0]["volume_ratio"]
    for k in ("coverage", "volume_ratio", "hausdorff_out_mm", "hausdorff_in_mm"):
        assert refined.samples[0][f"unrefined_{k}"] == plain.samples[0][k], k
        assert f"unrefined_{k}" not in plain.samples[0]
    assert t1["unrefined_volume"] == t0["volume"]
    again = run_truth_evaluation(TruthRunSettings(refine_rounds=2, refine_stop_mm=0.5, **small))
    assert again.truths[0]["truth_cached"] and not refined.truths[0]["truth_cached"]
    assert again.truths[0]["volume"] == t1["volume"] and len(list(tmp_path.iterdir())) == 2
    with pytest.raises(EvaluationError, match="refine_rounds"):
        TruthRunSettings(refine_rounds=-1, models=("linear",))
    with pytest.raises(EvaluationError, match="refine_stop_mm"):
        TruthRunSettings(refine_stop_mm=0.0, models=("linear",))


def test_truth_seed_and_cache_file_do_not_depend_on_the_other_horizons(tmp_path) -> None:
    # a run over a subset of the standard horizons (--horizons 0.5) must find the truths of a
    # full run: the seed follows the horizon's place in TRUTH_HORIZONS, not in the run's list
    full = TRUTH_HORIZONS
    for h in full:
        assert truth_seed(0, 4, h, (h,)) == truth_seed(0, 4, h, full)
    assert len({truth_seed(0, 4, h, full) for h in full}) == len(full)
    assert truth_seed(0, 4, 0.5, full) != truth_seed(0, 5, 0.5, full)
    # a horizon outside the standard ones: its place in the run's list
    assert truth_seed(1, 0, 0.1, (0.05, 0.1)) == truth_seed(1, 0, 0.15, full)
    q, dq = np.zeros(7), np.zeros(7)
    s = TruthSettings()
    a = truth_cache_path(tmp_path, q, dq, 0.5, "any", truth_seed(0, 0, 0.5, (0.5,)), s)
    b = truth_cache_path(tmp_path, q, dq, 0.5, "any", truth_seed(0, 0, 0.5, full), s)
    assert a == b and a.parent == tmp_path and a.name.startswith("truth-any-")
    assert truth_cache_path(tmp_path, q, dq, 0.5, "any", 1, s.replace(rounds=1)) != a


def test_pool_support_equals_the_whole_pool_argmax() -> None:
    rng = np.random.default_rng(3)
    D = fibonacci_directions(40)
    pool = _Pool(np.zeros(3))
    chunks = [np.zeros((1, 3))]
    _Pool.BLOCK, block = 7, _Pool.BLOCK       # several blocks per fold
    try:
        for k in range(30):
            c = rng.integers(-3, 4, size=(int(rng.integers(1, 12)), 3)).astype(float)  # ties
            pool.add(c)
            chunks.append(c)
            if k % 4 == 0:
                val, pt = pool.support(D)
                allp = np.vstack(chunks)
                arg = (allp @ D.T).argmax(axis=0)
                assert np.array_equal(val, (allp @ D.T).max(axis=0))
                assert np.array_equal(pt, allp[arg])
    finally:
        _Pool.BLOCK = block
    assert pool.size == sum(c.shape[0] for c in chunks)
    with pytest.raises(ValueError):
        pool.support(D[:-1])


def test_refinement_keeps_a_neighbours_profile(panda) -> None:
    """`any` rounds start from a neighbour's profile: refine=True also optimises it segment by
    segment, so the result is never below that start (nor below the tied path)."""
    solver = TruthSolver(panda, TruthSettings(directions=12))
    prob = _Problem(solver, Q_STAR, np.zeros(7), 0.05, "any")
    tau_d = solver._holding_torque(Q_STAR, np.zeros(7))
    prof = tau_d + (np.array([1.0, -1.0, 1.0, -1.0])[:, None]
                    * (prob.tau_c + prob.tau_h - tau_d))
    prof = solver._scaled_admissible(prob, prof[None], tau_d)[0]   # admissible, not constant
    assert np.abs(prof[0] - prof[1]).max() > 1.0
    u0 = prob.u_of(prof)
    start = prob._direct(u0)
    assert start is not None and start[4] <= solver.settings.feasibility_tol
    for d in fibonacci_directions(6):
        plain = prob.solve(d, u0, prob._direct)
        refined = prob.solve(d, u0, prob._direct, refine=True)
        assert refined[0] >= plain[0]
        assert refined[0] >= float(d @ start[0][-1]) - 1e-12
    # (with TRUTH_VERSION["any"] 2 the profile path also gained > 1 mm over the tied one here;
    # since the per-segment limit rows (version 3) the tied path reaches the same optima)


def test_refine_continues_an_unconverged_truth_and_keeps_a_converged_one(panda) -> None:
    """TruthSolver.refine: more rounds from a truth its round limit stopped grow its support
    (never shrink it) with admissible profiles; a truth whose last round gained < 0.1 mm is
    returned as it is."""
    horizon = 0.5
    settings = TruthSettings(directions=16, rounds=1, restarts=1, restart_every=8,
                             interior=16, batch=8)
    solver = TruthSolver(panda, settings)
    lin = linear_start(panda, Q_STAR, np.zeros(7), horizon)
    t = solver.solve(Q_STAR, np.zeros(7), horizon, "admissible", linear=lin, seed=3)
    assert t.status == "OK" and t.last_round_gain_mm >= 0.1     # stopped by rounds=1
    r = solver.refine(t, Q_STAR, np.zeros(7), 3)
    assert r is not t and r.status == "OK"
    assert np.all(r.support_values >= t.support_values)
    assert (r.support_values - t.support_values).max() > 1e-3 and r.volume > t.volume
    assert np.allclose(np.einsum("ij,ij->i", r.directions, r.support_points), r.support_values)
    assert r.solves > t.solves and r.cpu_s > t.cpu_s
    assert np.array_equal(r.interior_points, t.interior_points)
    prob = _Problem(solver, Q_STAR, np.zeros(7), horizon, "admissible")   # the truth's own
    # admissibility: velocities as a share of their limit
    res = prob.evaluate_batch(np.stack([prob.u_of(p) for p in r.profiles]), False, False)
    assert all(x is not None and x[4] <= settings.feasibility_tol for x in res)
    done = dataclasses.replace(t, last_round_gain_mm=0.05)
    assert solver.refine(done, Q_STAR, np.zeros(7), 3) is done
    assert r.extra_rounds >= 1 and t.extra_rounds == 0
    # a looser stop (stop_mm): a truth whose last round gained less is converged for it
    loose = dataclasses.replace(t, last_round_gain_mm=0.5)
    assert solver.refine(loose, Q_STAR, np.zeros(7), 3, stop_mm=1.0) is loose
    assert solver.refine(loose, Q_STAR, np.zeros(7), 3) is not loose
    assert solver.refine(t, Q_STAR, np.zeros(7), 0) is t
    # a solver without rounds reports a gain of 0 without having run one: its truths continue
    no_rounds = TruthSolver(panda, dataclasses.replace(settings, rounds=0))
    unrefined = dataclasses.replace(t, last_round_gain_mm=0.0)
    assert no_rounds.refine(unrefined, Q_STAR, np.zeros(7), 1) is not unrefined


def test_smallest_distinct_margins_equal_the_partition(panda) -> None:
    """The limit rows' steps by successive argmins equal argpartition + argsort where the
    smallest values are distinct, and are refused (None: the partition decides) on ties or
    non-finite margins."""
    rng = np.random.default_rng(3)
    r = 3
    for _ in range(50):
        m = rng.normal(size=(int(rng.integers(1, 6)), int(rng.integers(r + 1, 60)), 28))
        k = _Problem._smallest_distinct(m, r)
        ref = np.argpartition(m, r - 1, axis=1)[:, :r]
        ref = np.take_along_axis(ref, np.argsort(np.take_along_axis(m, ref, 1), axis=1), 1)
        assert k is not None and np.array_equal(k, ref)
    m = rng.normal(size=(2, 30, 28))
    tied = m.copy()
    tied[1, 7, 5] = tied[1, 8, 5] = -10.0       # a tie at the smallest of one column
    assert _Problem._smallest_distinct(tied, r) is None
    bad = m.copy()
    bad[0, 3, 2] = np.inf
    assert _Problem._smallest_distinct(bad, r) is None


def test_profile_limit_rows_cover_every_segment(panda) -> None:
    """A profile's limit rows are the `rows` smallest margins of each segment's own steps (per
    joint and bound); a constant torque's the `rows` smallest over the whole trajectory."""
    solver = TruthSolver(panda, TruthSettings(directions=12))
    rng = np.random.default_rng(5)
    for semantics, K in (("any", 4), ("admissible", 1)):
        prob = _Problem(solver, Q_STAR, np.zeros(7), 0.15, semantics)
        N, r = prob.steps, prob.rows
        m = rng.normal(size=(2, N, 28))
        k = prob._row_steps(m)
        assert k.shape == (2, K * r, 28) and prob.n_rows == K * r * 28
        seg = segment_of_step(N, K)[k]
        for s in range(K):
            sel = np.sort(np.where(seg == s, np.take_along_axis(m, k, 1), np.inf), axis=1)[:, :r]
            own = np.sort(np.where((segment_of_step(N, K) == s)[None, :, None], m, np.inf),
                          axis=1)[:, :r]
            assert np.array_equal(sel, own)
        u = prob.u_of(solver._holding_torque(Q_STAR, np.zeros(7)))
        res = prob._direct(u)
        assert res[2].shape == (prob.n_rows,) and res[3].shape == (prob.n_rows, prob.P)


def test_any_profile_beats_the_constant_optimum(panda) -> None:
    """From the constant-torque optimum (velocities reaching their limits at the last steps) the
    segment-by-segment solve finds a profile that goes further (reach the limits early, then
    hold them), whose simulated end point is the reported one, within the limits."""
    horizon = 0.15
    solver = TruthSolver(panda, TruthSettings(directions=12))
    prob = _Problem(solver, Q_STAR, np.zeros(7), horizon, "any")
    d = np.array([0.0, 0.6, 0.8])
    hold = prob.u_of(solver._holding_torque(Q_STAR, np.zeros(7)))
    tied = prob._solve(d, hold, True, prob._direct)
    v, u, x = prob.solve(d, hold, prob._direct)
    assert v > tied[0] + 0.02      # 20 mm beyond the best constant torque
    traj = Rollout(panda).simulate(Q_STAR, np.zeros(7), prob.taus(u)[None], horizon, "any")
    assert traj.admissible(solver.settings.feasibility_tol)[0]
    assert np.allclose(traj.x[0, -1], x, atol=1e-12) and math.isclose(v, float(d @ x))
