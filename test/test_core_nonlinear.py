"""model: nonlinear (core/nonlinear.py): every vertex is reproduced by simulating its torque,
which is admissible; empty, failing and odd inputs give a status, never NaN."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions, RobotModel
from reachable_space_ros.core.nonlinear import (
    EMPTY_ADMISSIBLE,
    NONLINEAR_PRESETS,
    NonlinearModel,
    NonlinearSettings,
    fibonacci_directions,
)
from reachable_space_ros.core.polytope import Status
from reachable_space_ros.core.reachable_space import OptionsError
from reachable_space_ros.core.rollout import Rollout
from reachable_space_ros.core.state_terms import StateEvaluator

Q0 = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, 3 * np.pi / 5, 0.0])
FAST = NonlinearSettings(directions=10, iterations=3, extra_directions=10, facet_rounds=0)


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.panda()


def compute(robot, q, dq, horizon, settings=FAST, **opts):
    tau_d = StateEvaluator(robot).evaluate(q, dq).tau_d
    return NonlinearModel(robot, settings).compute(
        q, dq, tau_d, robot.tip_frame, ReachableSpaceOptions(horizon=horizon, **opts))


def assert_finite(poly) -> None:
    assert poly.is_finite()
    assert np.isfinite(np.asarray(poly.torques, float)).all()


FACET = NonlinearSettings(directions=10, iterations=3, extra_directions=10, facet_rounds=2,
                          facet_iterations=3, corner_starts=True)
SECOND = dataclasses.replace(FAST, second_starts=20, extra_iterations=3)


@pytest.mark.parametrize("dq, settings", [
    (np.zeros(7), FAST), (np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2]), FAST),
    (np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2]), FACET),
    (np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2]), SECOND)],
    ids=["rest", "moving", "facet", "second-starts"])
def test_every_vertex_is_reached_by_its_admissible_torque(panda, dq, settings):
    horizon = 0.2
    poly = compute(panda, Q0, dq, horizon, settings)
    assert poly.status == Status.OK, poly.status_message
    assert_finite(poly)
    assert poly.torques.shape == (poly.vertices.shape[0], 7)
    assert poly.volume > 1e-6
    traj = Rollout(panda, FAST.dt).simulate(Q0, dq, poly.torques, horizon, "admissible")
    assert traj.admissible().all()            # every published torque is admissible
    lim = panda.limits
    assert np.all(poly.torques >= lim.tau_min) and np.all(poly.torques <= lim.tau_max)
    # each vertex is a position of its own torque's trajectory (within delta; here exactly)
    gaps = np.linalg.norm(traj.x - poly.vertices[:, None, :], axis=2).min(axis=1)
    assert gaps.max() <= 1e-9
    # and no position of those trajectories leaves the polytope by more than delta
    assert poly.distance_outside(traj.x.reshape(-1, 3)).max() <= poly.tolerance
    np.testing.assert_allclose(poly.current_position, traj.x[0, 0])


def test_refinement_grows_the_polytope_beyond_the_free_motion(panda):
    """More SQP steps reach farther (the start torque alone gives a curve, not a volume)."""
    one, four = (NonlinearSettings(directions=10, iterations=k, extra_directions=0,
                                   facet_rounds=0) for k in (1, 4))
    small = compute(panda, Q0, np.zeros(7), 0.2, one)
    large = compute(panda, Q0, np.zeros(7), 0.2, four)
    assert large.volume > small.volume > 0.0


def test_corner_starts_are_admissible_and_spread(panda):
    """The corner starts (the acceleration box's corners through M(q), scaled toward tau0) are
    admissible constant torques in the torque box, reaching farther than tau0 in many ways."""
    dq = np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2])
    model = NonlinearModel(panda, FACET)
    ro = Rollout(panda, FACET.dt, panda.tip_frame)
    tau0 = np.clip(StateEvaluator(panda).evaluate(Q0, dq).tau_d, panda.limits.tau_min,
                   panda.limits.tau_max)
    C = model._corner_starts(ro, Q0, dq, tau0, 0.2, None)
    assert C.shape[0] >= 64 and C.shape[1] == 7
    assert np.all(C >= panda.limits.tau_min) and np.all(C <= panda.limits.tau_max)
    tr = ro.simulate(Q0, dq, np.vstack([tau0, C]), 0.2)
    assert tr.admissible().all()
    spread = np.ptp(tr.x[:, -1], axis=0)
    assert spread.min() > 0.02          # end points spread over centimetres in x, y and z


def test_second_starts_are_admissible_and_never_lose_a_direction(panda):
    """The second starts of step 2b (tau0 and random box torques scaled toward tau0) are
    admissible; each direction keeps the better of its two SQP results, so before the
    neighbour exchange no direction's support is below the one-start run's."""
    dq = np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2])
    ro = Rollout(panda, FAST.dt, panda.tip_frame)
    tau0 = np.clip(StateEvaluator(panda).evaluate(Q0, dq).tau_d, panda.limits.tau_min,
                   panda.limits.tau_max)
    model = NonlinearModel(panda, dataclasses.replace(SECOND, exchange_rounds=0))
    pool = model._random_starts(ro, Q0, dq, tau0, 0.2, None)
    np.testing.assert_array_equal(pool[0], tau0)
    assert pool.shape[0] > 1
    assert np.all(pool >= panda.limits.tau_min) and np.all(pool <= panda.limits.tau_max)
    assert ro.simulate(Q0, dq, pool, 0.2).admissible().all()
    one = NonlinearModel(panda, dataclasses.replace(SECOND, exchange_rounds=0, second_starts=0))
    anchors = model._corner_starts(ro, Q0, dq, tau0, 0.2, None)[::16]    # a few corners
    E = model._extra_dirs
    vals = []
    for m in (one, model):
        best, _, _, _ = m._refine_extra(ro, ro, Q0, dq, tau0, anchors, 0.2, None, "native", None,
                                        np.inf)
        tr = ro.simulate(Q0, dq, best, 0.2)
        assert tr.admissible().all()
        vals.append(np.einsum("md,md->m", E, tr.x[:, -1]))
    assert np.all(vals[1] >= vals[0] - 1e-12)
    assert np.any(vals[1] > vals[0] + 1e-6)


def test_facet_pass_grows_the_polytope(panda):
    """The facet pass (step 2d) adds support points along the hull's facet normals: the same
    torques as without it plus more, so a strictly larger hull."""
    dq = np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.2])
    plain = compute(panda, Q0, dq, 0.2, dataclasses.replace(FACET, facet_rounds=0),
                    time_limit=None)
    more = compute(panda, Q0, dq, 0.2, FACET, time_limit=None)
    assert more.volume > plain.volume > 0.0
    assert more.lp_count > plain.lp_count


def test_horizon_not_a_whole_number_of_steps_is_a_status(panda):
    comp = ReachableSpaceComputer(panda)
    poly = comp.compute(Q0, np.zeros(7), options=ReachableSpaceOptions(
        horizon=0.0123, model="nonlinear"))
    assert poly.status == Status.FAILED
    assert "whole number" in poly.status_message
    assert_finite(poly)


def test_joint_at_its_limit_moving_out_is_empty(panda):
    q = Q0.copy()
    q[3] = panda.limits.q_max[3]
    dq = np.zeros(7)
    dq[3] = panda.limits.dq_max[3]          # at the limit, at full speed outwards
    poly = compute(panda, q, dq, 0.1)
    assert poly.status == Status.EMPTY
    assert poly.status_message.startswith(EMPTY_ADMISSIBLE)
    assert_finite(poly)
    outside = Q0.copy()
    outside[0] = panda.limits.q_max[0] + 0.1
    poly = compute(panda, outside, np.zeros(7), 0.1)
    assert poly.status == Status.EMPTY and "starts outside" in poly.status_message


def test_braking_start_when_the_free_motion_leaves_the_limits(panda):
    """Moving towards a position limit faster than the free motion allows: the start torque is
    restored (it must brake) and the polytope stays admissible."""
    q, dq = Q0.copy(), np.zeros(7)
    q[0] = panda.limits.q_max[0] - 0.05
    dq[0] = 0.5                               # the free motion would pass the limit by 0.05 rad
    poly = compute(panda, q, dq, 0.2)
    assert poly.status == Status.OK, poly.status_message
    traj = Rollout(panda, FAST.dt).simulate(q, dq, poly.torques, 0.2)
    assert traj.admissible().all()
    assert np.all(traj.q[:, :, 0] <= panda.limits.q_max[0])


def test_diverging_candidates_never_leak_nan(panda):
    """Torque limits so large that most SQP trials diverge: flagged and rejected, no NaN."""
    huge = panda.with_limits(tau_min=-1e12, tau_max=1e12)
    poly = compute(huge, Q0, np.zeros(7), 0.1)
    assert_finite(poly)
    assert poly.status in (Status.OK, Status.DEGENERATE, Status.EMPTY)
    if poly.ok:
        traj = Rollout(huge, FAST.dt).simulate(Q0, np.zeros(7), poly.torques, 0.1)
        assert traj.admissible().all()


def test_model_option_dispatch_and_linear_unchanged(panda):
    comp = ReachableSpaceComputer(panda)
    opts = ReachableSpaceOptions(horizon=0.1)
    before = comp.compute(Q0, np.zeros(7), options=opts.replace(warm_start=False))
    nonlin = comp.compute(Q0, np.zeros(7), options=opts.replace(model="nonlinear"))
    after = comp.compute(Q0, np.zeros(7), options=opts.replace(warm_start=False))
    assert nonlin.status == Status.OK and nonlin.vertices.shape[0] >= 4
    for a, b in ((before.vertices, after.vertices), (before.torques, after.torques)):
        np.testing.assert_array_equal(a, b)
    again = comp.compute(Q0 + 1e-3, np.zeros(7), options=opts.replace(model="nonlinear"))
    assert again.status == Status.OK                 # warm-started from the previous call
    arm = comp.compute_arm(Q0, np.zeros(7), options=opts.replace(model="nonlinear"))
    assert arm.status == Status.FAILED and "frame" in arm.status_message


def test_fibonacci_directions_are_unit_and_spread():
    D = fibonacci_directions(50)
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0)
    assert np.abs(D.mean(axis=0)).max() < 0.05


def test_model_step_divides_the_horizon(panda):
    model = NonlinearModel(panda, NonlinearSettings(model_dt=0.025))
    assert model.model_step(30) == pytest.approx(0.025)   # 0.15 s: 6 steps of 25 ms
    assert model.model_step(14) == pytest.approx(0.010)   # 0.07 s: 25 ms does not divide it
    assert model.model_step(7) == pytest.approx(0.005)    # prime: the reference step
    assert NonlinearModel(panda).model_step(30) == pytest.approx(FAST.dt)  # default: off


def test_coarse_model_step_still_publishes_reproducible_admissible_vertices(panda):
    """With a coarser internal model step the vertices are still simulated at dt."""
    settings = NonlinearSettings(directions=10, iterations=3, extra_directions=10,
                                 model_dt=0.02)
    poly = compute(panda, Q0, np.zeros(7), 0.2, settings)
    assert poly.status == Status.OK, poly.status_message
    traj = Rollout(panda, FAST.dt).simulate(Q0, np.zeros(7), poly.torques, 0.2, "admissible")
    assert traj.admissible().all()
    gaps = np.linalg.norm(traj.x - poly.vertices[:, None, :], axis=2).min(axis=1)
    assert gaps.max() <= 1e-9


@pytest.mark.parametrize("window", [0, 7])
def test_warm_start_from_the_previous_tick_stays_admissible(panda, window):
    """The node's stream of nearby states: the previous call's torques (restored where they
    break a limit now), a rotating window of them refined (window 0: all), and every
    published torque of every tick is still admissible and reproduces its vertex."""
    settings = NonlinearSettings(directions=10, iterations=6, extra_directions=20,
                                 extra_iterations=3, warm_directions=window)
    model = NonlinearModel(panda, settings)
    ev = StateEvaluator(panda)
    opts = ReachableSpaceOptions(horizon=0.1)
    dq = np.zeros(7)
    cold = model.compute(Q0, dq, ev.evaluate(Q0, dq).tau_d, panda.tip_frame, opts,
                         warm_start=True)
    assert cold.status == Status.OK
    for k in range(1, 4):
        q1, dq1 = Q0 + 1e-2 * k, np.full(7, 0.05 * k)
        warm = model.compute(q1, dq1, ev.evaluate(q1, dq1).tau_d, panda.tip_frame, opts,
                             warm_start=True)
        assert warm.status == Status.OK
        traj = Rollout(panda, FAST.dt).simulate(q1, dq1, warm.torques, 0.1, "admissible")
        assert traj.admissible().all()
        gaps = np.linalg.norm(traj.x - warm.vertices[:, None, :], axis=2).min(axis=1)
        assert gaps.max() <= 1e-9


def test_warm_tick_simulates_owners_and_window_and_keeps_a_torque_per_direction(panda):
    """A warm call simulates only the previous (warm) polytope's vertex torques and its
    window's (after a cold call: all), and
    leaves every direction an admissible torque at its state (a torque breaking a limit is
    restored or replaced by the call's best admissible one in its direction), so the next call
    starts from admissible torques; a torque restored there is not tau0 (kept, not dropped)."""
    settings = NonlinearSettings(directions=10, iterations=6, extra_directions=40,
                                 extra_iterations=3, warm_directions=6)
    model = NonlinearModel(panda, settings)
    ev = StateEvaluator(panda)
    opts = ReachableSpaceOptions(horizon=0.15, time_limit=None)
    key = (panda.tip_frame, 0.15)
    first: list[int] = []
    once = model._simulate_once

    def spy(roll, q, dq, taus, opts, positions, memo):
        if not memo:                                  # the warm tick's first rollout
            first.append(taus.shape[0])
        return once(roll, q, dq, taus, opts, positions, memo)
    model._simulate_once = spy
    q, dq = Q0.copy(), np.zeros(7)
    model.compute(q, dq, ev.evaluate(q, dq).tau_d, panda.tip_frame, opts, warm_start=True)
    restored = 0
    for k in range(1, 4):
        owners = model._owners.get(key)     # None after the cold call: every torque
        W = np.vstack(model._warm[key])
        owned = np.array([owners is None or t.tobytes() in owners for t in W])
        live = int(owned.sum())
        q, dq = Q0 + 1e-2 * k, np.full(7, 0.05 * k)
        tau0 = ev.evaluate(q, dq).tau_d
        before = Rollout(panda, FAST.dt).simulate(q, dq, W, 0.15, "admissible").admissible()
        poly = model.compute(q, dq, tau0, panda.tip_frame, opts, warm_start=True)
        assert poly.status == Status.OK, poly.status_message
        assert first[-1] <= live + 6                  # owners and the window only
        after = np.vstack(model._warm[key])
        assert Rollout(panda, FAST.dt).simulate(q, dq, after, 0.15,
                                                "admissible").admissible().all()
        moved = ~before & owned
        restored += int((moved & ~np.all(after == np.clip(tau0, panda.limits.tau_min,
                                                          panda.limits.tau_max), axis=1)).sum())
    assert restored > 0
    assert min(first) < 50, first                  # dominated torques not simulated


def test_warm_call_starts_from_a_previous_torque_when_step_1_finds_none(panda):
    """Where step 1 finds no start (the free motion's torque and its restoration fail: a state
    moving towards a limit), a warm call starts from the previous call's admissible torque
    nearest tau_bar, and publishes admissible vertex torques; a cold call stays EMPTY."""
    settings = NonlinearSettings(directions=10, iterations=4, extra_directions=20,
                                 extra_iterations=3, facet_rounds=0)
    ev = StateEvaluator(panda)
    opts = ReachableSpaceOptions(horizon=0.1, time_limit=None)
    q1, dq1 = Q0 + 1e-4, np.full(7, 1e-3)
    for warm_start in (True, False):
        model = NonlinearModel(panda, settings)
        model.compute(Q0, np.zeros(7), ev.evaluate(Q0, np.zeros(7)).tau_d, panda.tip_frame,
                      opts, warm_start=warm_start)
        model._start = lambda *args: (None, 0)          # step 1 fails at the next state
        poly = model.compute(q1, dq1, ev.evaluate(q1, dq1).tau_d, panda.tip_frame, opts,
                             warm_start=warm_start)
        if not warm_start:
            assert poly.status == Status.EMPTY and poly.vertices.shape[0] == 0
            continue
        assert poly.status == Status.OK, poly.status_message
        traj = Rollout(panda, FAST.dt).simulate(q1, dq1, poly.torques, 0.1, "admissible")
        assert traj.admissible().all()


@pytest.mark.parametrize("with_planes", [False, True], ids=["free", "planes"])
def test_warm_call_reuses_its_reference_rollouts_bit_for_bit(panda, with_planes):
    """A warm call's step 3 takes the trajectories of the previous torques it already simulated
    at the reference step (``_simulate_once``'s memo) instead of simulating them again, and
    each distinct torque is simulated once (duplicates, step 3's fall-backs to iterates that
    did not move): the published vertices and torques are the same numbers as with every
    torque simulated again."""
    settings = NonlinearSettings(directions=10, iterations=4, extra_directions=20,
                                 extra_iterations=3, warm_directions=8)
    ev = StateEvaluator(panda)
    x0 = Rollout(panda, FAST.dt).simulate(Q0, np.zeros(7), np.zeros(7), 0.1).x[0, 0]
    planes = (np.array([[0.0, 0.0, 1.0]]), np.array([x0[2] + 0.03])) if with_planes else None
    opts = ReachableSpaceOptions(horizon=0.1, planes=planes, time_limit=None)
    runs = []
    reused = []
    for memo in (True, False):
        model = NonlinearModel(panda, settings)
        if not memo:                                      # every torque simulated again
            def fresh(roll, q, dq, taus, opts, positions, memo, once=model._simulate_once):
                memo.clear()
                return once(roll, q, dq, taus, opts, positions, memo)
            model._simulate_once = fresh
        kept: list[int] = []
        verify = model._verify

        def spy(*args, model=model, verify=verify, kept=kept):
            kept.append(0 if model._simulated is None else len(model._simulated))
            return verify(*args)
        model._verify = spy
        polys = []
        for k in range(4):
            q1, dq1 = Q0 + 1e-2 * k, np.full(7, 0.05 * k)
            polys.append(model.compute(q1, dq1, ev.evaluate(q1, dq1).tau_d, panda.tip_frame,
                                       opts, warm_start=True))
            assert polys[-1].status == Status.OK, polys[-1].status_message
        runs.append(polys)
        reused.append(model._simulated)
        if memo:    # the cold call keeps nothing; each warm call its simulated torques (the
            assert kept[0] == 0 and min(kept[1:]) >= 8    # window's 8 at least)
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.torques, b.torques)
    assert reused == [None, None]                         # consumed by the call's step 3


def test_warm_start_after_a_call_stopped_by_its_time_limit(panda):
    """A previous call cut short by its time limit before step 2b keeps that step's starts (an
    admissible torque per direction), so the next call is warm and refines them (the node,
    whose cold calls never finish within its time limit) instead of starting cold again."""
    model = NonlinearModel(panda, NonlinearSettings(directions=10, iterations=6,
                                                    extra_directions=20, extra_iterations=3))
    ev = StateEvaluator(panda)
    dq = np.zeros(7)
    tau_d = ev.evaluate(Q0, dq).tau_d
    cut = model.compute(Q0, dq, tau_d, panda.tip_frame,
                        ReachableSpaceOptions(horizon=0.1, time_limit=1e-9), warm_start=True)
    assert cut.status in (Status.OK, Status.DEGENERATE)    # little or nothing refined
    steps2 = model._warm[(panda.tip_frame, 0.1)][1]
    assert steps2.shape == (20, 7)
    assert Rollout(panda, FAST.dt).simulate(Q0, dq, steps2, 0.1).admissible().all()
    warm = model._warm_tick
    ticks: list[int] = []
    model._warm_tick = lambda *args: ticks.append(1) or warm(*args)
    full = model.compute(Q0, dq, tau_d, panda.tip_frame, ReachableSpaceOptions(horizon=0.1),
                         warm_start=True)
    assert full.status == Status.OK and full.volume > cut.volume
    assert ticks == [1]                                    # the second call was warm


def test_presets_by_name():
    """The named presets (docs/CORE.md): the default takes one short facet-pass round, the
    accurate one more and longer rounds, the fast one none; unknown names are a clear error."""
    default, accurate = NonlinearSettings.preset("default"), NonlinearSettings.preset("accurate")
    assert default == NonlinearSettings()
    assert default.facet_rounds == 1
    assert accurate.facet_rounds > default.facet_rounds
    assert accurate.facet_iterations > default.facet_iterations
    assert NonlinearSettings.preset("fast").facet_rounds == 0
    with pytest.raises(ValueError, match="unknown nonlinear preset"):
        NonlinearSettings.preset("fastest")


def test_preset_option_selects_the_settings(panda):
    """ReachableSpaceOptions.nonlinear_preset (CLI --nonlinear-preset, node parameter
    nonlinear_preset) computes with that preset's settings; switching back is a cold call with
    the default's; an unknown name is an OptionsError naming the valid ones."""
    comp = ReachableSpaceComputer(panda)
    opts = ReachableSpaceOptions(horizon=0.05, model="nonlinear", warm_start=False,
                                 time_limit=None)
    for name in ("fast", "default"):
        got = comp.compute(Q0, np.zeros(7), options=opts.replace(nonlinear_preset=name))
        direct = compute(panda, Q0, np.zeros(7), 0.05, NONLINEAR_PRESETS[name], time_limit=None,
                         warm_start=False)
        assert got.status == Status.OK
        np.testing.assert_array_equal(got.vertices, direct.vertices)
        np.testing.assert_array_equal(got.torques, direct.torques)
    with pytest.raises(OptionsError, match="unknown nonlinear preset 'fastest'; valid presets: "
                                           "default, accurate, fast"):
        opts.replace(nonlinear_preset="fastest")
