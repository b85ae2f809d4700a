"""ReachableSpaceEngine's counters: one field (or one counter by kind) per outcome."""
from __future__ import annotations

import math
import time

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import ReachableSpaceEngine
from reachable_space_ros.app.joint_input import NO_VELOCITY, NON_FINITE, STAMP_BACKWARDS


def test_engine_counts_each_outcome_in_its_field() -> None:
    engine = ReachableSpaceEngine(NodeConfig(), warm_up=False)
    names, n = list(engine.robot.joint_names), engine.robot.n
    q = [float(v) for v in engine.robot.neutral()]
    assert engine.read(names, q, [0.0] * n, 2_000_000_000).ok
    assert not engine.read(names, [math.nan] + q[1:], [0.0] * n, 3_000_000_000).ok
    assert engine.read(names, q, [], 3_000_000_000).ok                        # no velocity
    assert not engine.read(names, q, [0.0] * n, 2_900_000_000).ok             # stamp backwards
    result = engine.compute(engine.robot.neutral(), [0.0] * n, 3_000_000_000)
    c = engine.counters
    assert (c.read, c.computed) == (4, 1)
    assert c.rejected == {NON_FINITE: 1, STAMP_BACKWARDS: 1}
    assert c.corrected == {NO_VELOCITY: 1}
    assert c.statuses == {result.ee.status.name: 1}
    assert c.totals() == {"read": 4, "computed": 1, f"rejected {NON_FINITE}": 1,
                          f"rejected {STAMP_BACKWARDS}": 1, f"corrected {NO_VELOCITY}": 1,
                          f"status {result.ee.status.name}": 1}


def test_engine_active_plane_count_is_the_planes_it_computes_with() -> None:
    """active_plane_count (the node's diagnostics, each period) counts the static and the
    environment planes without building their set: the length of planes()."""
    import numpy as np

    from reachable_space_ros.core.planes import Planes

    engine = ReachableSpaceEngine(NodeConfig.from_params(
        {"rate": 0.0, "planes": [0.0, 0.0, 1.0, -2.0, 1.0, 0.0, 0.0, -3.0]}))
    assert engine.active_plane_count == len(engine.planes()) == 2
    rng = np.random.default_rng(0)
    engine.set_environment_planes(Planes(rng.normal(size=(7, 3)), np.ones(7)))
    assert engine.active_plane_count == len(engine.planes()) == 9
    engine.set_environment_planes(None)
    assert engine.active_plane_count == len(engine.planes()) == 2
    empty = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}))
    assert empty.active_plane_count == 0 and empty.planes() is None


def test_engine_planes_built_once_per_change() -> None:
    """planes() is built when a set changes (the message's callback) and is then the same
    object tick after tick (the computer keeps a plane set's dual hull by identity); a new
    message or a change of the static planes builds a new one, with the same rows as
    building it afresh."""
    import numpy as np

    from reachable_space_ros.core.planes import Planes

    engine = ReachableSpaceEngine(NodeConfig.from_params(
        {"rate": 0.0, "planes": [0.0, 0.0, 1.0, 2.0]}))
    rng = np.random.default_rng(1)
    msg = Planes(rng.normal(size=(50, 3)), np.ones(50))
    engine.set_environment_planes(msg)
    first = engine.planes()
    assert first is engine.planes() and len(first) == 51
    engine.compute(engine.robot.neutral(), np.zeros(engine.robot.n), 1)
    assert engine._tick_options.planes is first
    fresh = Planes(np.vstack([engine._static_planes.A, msg.A]),
                   np.concatenate([engine._static_planes.b, msg.b]))
    np.testing.assert_array_equal(first.A, fresh.A)
    np.testing.assert_array_equal(first.b, fresh.b)
    engine.set_environment_planes(Planes(rng.normal(size=(5, 3)), np.ones(5)))
    second = engine.planes()
    assert second is not first and len(second) == 6
    engine.update(engine.config.with_params({"planes": [0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0]}))
    third = engine.planes()
    assert third is not second and len(third) == 7


def test_engine_new_planes_start_their_kept_hull_in_the_callback() -> None:
    """background_hulls (the node): a new environment_planes set alone is used as it is (no
    second validation) and its kept dual hull starts building when it is set (the message's
    callback), for the computer's warm-started frame; not with plane_method lp nor with
    obstacles (their separating planes make a new set every tick)."""
    import numpy as np

    from reachable_space_ros.core.obstacles import Obstacle
    from reachable_space_ros.core.planes import Planes

    rng = np.random.default_rng(3)

    def planes_around(engine):
        result = engine.compute(engine.robot.neutral(), np.zeros(engine.robot.n), 1)
        A = rng.normal(size=(1000, 3))
        return Planes(A, A @ result.ee.vertices.mean(axis=0)
                      + 0.05 * np.linalg.norm(A, axis=1))

    engine = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}), background_hulls=True)
    msg = planes_around(engine)
    engine.set_environment_planes(msg)
    assert engine.planes() is msg
    building = engine._computer._building
    assert [p for p, _ in building.values()] == [msg]
    for params in ({"rate": 0.0, "plane_method": "lp"}, {"rate": 0.0}):
        other = ReachableSpaceEngine(NodeConfig.from_params(params), background_hulls=True)
        msg = planes_around(other)
        if "plane_method" not in params:
            other.set_environment_obstacles([Obstacle.sphere("far", 0.1, [5.0, 5.0, 5.0])])
        other.set_environment_planes(msg)
        assert not other._computer._building


def test_engine_new_planes_replace_the_set_in_use_once_their_kept_hull_is_built(
        monkeypatch) -> None:
    """background_hulls (the node): while a thread builds the kept dual hull of a set that
    replaces planes in use, the ticks go on with the set in use (the same polytopes as an
    engine that never got the new set); the first tick after the build uses the new set
    through its kept hull (no cold clip on the tick); a build outlasting PLANE_SWAP_WAIT does
    not hold the new set back; without background_hulls a new set is used at once."""
    import threading

    import numpy as np

    from reachable_space_ros.app import engine as engine_module
    from reachable_space_ros.core import reachable_space as rs
    from reachable_space_ros.core.planes import Planes

    gate, real = threading.Event(), rs.dual_hull

    def gated(A, b, c):   # the builder thread's builds wait for the test (the plain engine's not)
        if threading.current_thread().name.startswith("kept-dual-hull"):
            assert gate.wait(60)
        return real(A, b, c)

    rng = np.random.default_rng(4)
    config = NodeConfig.from_params({"rate": 0.0})
    engine = ReachableSpaceEngine(config, background_hulls=True)
    plain = ReachableSpaceEngine(config)   # the reference: sets applied at once
    n = engine.robot.n
    q0 = engine.robot.neutral()
    centre = engine.compute(q0, np.zeros(n), 1).ee.vertices.mean(axis=0)
    plain.compute(q0, np.zeros(n), 1)

    def planes():
        A = rng.normal(size=(1000, 3))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        return Planes(A, A @ centre + 0.12)

    def tick(i, eng):
        return eng.compute(q0 + 0.005 * i, np.zeros(n), i + 2).ee

    first, second, third = planes(), planes(), planes()
    for eng in (engine, plain):
        eng.set_environment_planes(first)
    for i in range(3):   # the first set (none in use before): used at once, its hull built
        a, p = tick(i, engine), tick(i, plain)
        np.testing.assert_allclose(a.volume, p.volume, rtol=1e-9)
    engine._computer._builder.submit(lambda: None).result(60)
    monkeypatch.setattr(rs, "dual_hull", gated)
    engine.set_environment_planes(second)
    assert engine.planes() is first and engine._computer.building(second)
    for i in range(3, 6):   # its build is held: the ticks keep the first set
        np.testing.assert_allclose(tick(i, engine).volume, tick(i, plain).volume, rtol=1e-9)
        assert engine.planes() is first and engine.active_plane_count == 1000
    gate.set()
    engine._computer._builder.submit(lambda: None).result(60)
    plain.set_environment_planes(second)
    cold, real_clip = [], rs.clip_hull
    monkeypatch.setattr(rs, "clip_hull", lambda *a, **kw: cold.append(1) or real_clip(*a, **kw))
    a = tick(6, engine)
    assert engine.planes() is second and not cold   # through the new set's kept hull
    np.testing.assert_allclose(a.volume, tick(6, plain).volume, rtol=1e-9)
    # a build that takes longer than PLANE_SWAP_WAIT: the new set is used without its hull
    gate.clear()
    assert engine.plane_swap_wait == engine_module.PLANE_SWAP_WAIT > 0
    engine.plane_swap_wait = 0.0
    engine.set_environment_planes(third)
    plain.set_environment_planes(third)
    a = tick(7, engine)
    assert engine.planes() is third and cold
    np.testing.assert_allclose(a.volume, tick(7, plain).volume, rtol=1e-9)
    gate.set()
    assert plain.planes() is third and not plain._computer.building(third)


def test_engine_a_stream_of_plane_sets_keeps_the_first_deadline(monkeypatch) -> None:
    """background_hulls: a set that replaces a waiting one keeps the waiting one's deadline (a
    stream of sets faster than their builds still brings the newest into use PLANE_SWAP_WAIT
    after the first), the diagnostics' pending count names the waiting set, and a small set
    (no build) is used at once, dropping the waiting one and its queued builds."""
    import threading

    import numpy as np

    from reachable_space_ros.core import reachable_space as rs
    from reachable_space_ros.core.planes import Planes

    gate, real = threading.Event(), rs.dual_hull

    def gated(A, b, c):
        if threading.current_thread().name.startswith("kept-dual-hull"):
            assert gate.wait(60)
        return real(A, b, c)

    rng = np.random.default_rng(5)
    engine = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}), background_hulls=True)
    n = engine.robot.n
    q0 = engine.robot.neutral()
    centre = engine.compute(q0, np.zeros(n), 1).ee.vertices.mean(axis=0)

    def planes(count=1000):
        A = rng.normal(size=(count, 3))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        return Planes(A, A @ centre + 0.12)

    first, second, third, small = planes(), planes(), planes(), planes(10)
    engine.set_environment_planes(first)
    engine.compute(q0, np.zeros(n), 2)
    engine._computer._builder.submit(lambda: None).result(60)
    monkeypatch.setattr(rs, "dual_hull", gated)
    try:
        engine.plane_swap_wait = 0.5
        engine.set_environment_planes(second)
        deadline = engine._incoming[3]
        assert engine.planes() is first and engine.pending_plane_count == 1000
        engine.set_environment_planes(third)   # replaces the waiting set, not its deadline
        assert engine._incoming[3] == deadline and engine._incoming[1] is third
        assert engine.planes() is first and engine.pending_plane_count == 1000
        engine.compute(q0, np.zeros(n), 3)
        assert engine.planes() is first   # builds held, deadline not reached
        while time.monotonic() < deadline:
            time.sleep(0.02)
        engine.compute(q0, np.zeros(n), 4)
        assert engine.planes() is third and engine.pending_plane_count == 0
        # a small set while a large one waits: used at once, the waiting set and builds dropped
        fourth = planes()
        engine.set_environment_planes(fourth)
        assert engine.pending_plane_count == 1000
        engine.set_environment_planes(small)
        assert engine.planes() is small and engine.pending_plane_count == 0
        assert not engine._computer._building
    finally:
        gate.set()
