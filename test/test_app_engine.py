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
