"""ReachableSpaceEngine's counters: one field (or one counter by kind) per outcome."""
from __future__ import annotations

import math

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
