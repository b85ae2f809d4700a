"""app/joint_input.py: JointState fields -> (q, dq) of the model's joints, every bad case."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reachable_space_ros.app import joint_input as ji
from reachable_space_ros.core.robot_model import JointLimits

NAMES = ("j1", "j2", "j3")
LIMITS = JointLimits(q_min=[-1.0, -2.0, 0.0], q_max=[1.0, 2.0, 3.0],
                     dq_min=[-1.0] * 3, dq_max=[1.0] * 3, tau_min=[-5.0] * 3, tau_max=[5.0] * 3)


def read(names, pos, vel, margin=0.05):
    return ji.read_joint_state(names, pos, vel, NAMES, LIMITS, margin)


def test_reorders_and_ignores_extra_joints() -> None:
    r = read(["finger", "j3", "j1", "j2"], [9.0, 0.3, 0.1, 0.2], [5.0, 0.03, 0.01, 0.02])
    assert r.ok and not r.notes
    assert np.allclose(r.q, [0.1, 0.2, 0.3]) and np.allclose(r.dq, [0.01, 0.02, 0.03])


def test_empty_velocity_means_zero_with_a_note() -> None:
    r = read(list(NAMES), [0.0, 0.0, 1.0], [])
    assert r.ok and np.all(r.dq == 0.0) and ji.NO_VELOCITY in r.notes


@pytest.mark.parametrize("names, pos, vel, problem", [
    (["j1", "j2"], [0.0, 0.0], [], ji.MISSING_JOINTS),
    (["j1", "j2", "j2", "j3"], [0.0] * 4, [], ji.DUPLICATE_NAMES),
    (["j1", "j2", "j3"], [0.0, 0.0], [], ji.LENGTH_MISMATCH),
    (["j1", "j2", "j3"], [0.0, 0.0, 1.0], [0.0], ji.LENGTH_MISMATCH),
    (["j1", "j2", "j3"], [0.0, math.nan, 1.0], [], ji.NON_FINITE),
    (["j1", "j2", "j3"], [0.0, 0.0, 1.0], [0.0, math.inf, 0.0], ji.NON_FINITE),
    (["j1", "j2", "j3"], [1.5, 0.0, 1.0], [], ji.OUT_OF_LIMITS),
    (["j1", "j2", "j3"], [0.0, 0.0, 1.0], [0.0, -1.2, 0.0], ji.OUT_OF_LIMITS),
])
def test_bad_states_are_rejected_with_a_reason(names, pos, vel, problem) -> None:
    r = read(names, pos, vel)
    assert not r.ok and r.problem == problem and r.reason and r.q is None


def test_nan_in_an_ignored_joint_is_harmless() -> None:
    assert read(["j1", "j2", "j3", "x"], [0.0, 0.0, 1.0, math.nan], []).ok


def test_slightly_outside_limits_is_clamped_with_a_note() -> None:
    r = read(list(NAMES), [1.03, 0.0, -0.01], [0.0, 1.04, 0.0])
    assert r.ok and ji.CLAMPED in r.notes
    assert np.allclose(r.q, [1.0, 0.0, 0.0]) and np.allclose(r.dq, [0.0, 1.0, 0.0])
    assert "j1" in r.note_text and "j3" in r.note_text and "j2" in r.note_text


def test_stamp_monitor_rejects_backwards_and_resets_on_big_jumps() -> None:
    m = ji.StampMonitor(reset_after=1.0)
    assert m.check(10_000_000_000) is None
    assert m.check(10_000_000_000) is None          # same stamp: accepted
    assert "backwards" in m.check(9_900_000_000)     # 0.1 s back: rejected
    assert m.check(10_100_000_000) is None
    assert m.check(2_000_000_000) is None and m.resets == 1  # 8 s back: clock reset
    assert m.check(0) is None                        # unstamped states are never compared
    assert "backwards" in m.check(1_500_000_000)
