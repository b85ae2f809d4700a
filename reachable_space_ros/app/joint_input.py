"""JointState fields -> the model's (q, dq), with a reason when the state cannot be used.

API (pure Python, no rclpy; the node and the offline replay call the same functions):

- ``read_joint_state(names, position, velocity, joint_names, limits, margin) -> JointReading``:
  pure; never raises on bad data. ``reading.ok`` tells whether (q, dq) are usable; otherwise
  ``reading.problem`` (a short key, counted in diagnostics) and ``reading.reason`` say why.
  Accepted-but-corrected states carry ``reading.notes`` (e.g. clamped joints).
- ``StampMonitor().check(stamp_ns) -> str | None``: rejects stamps going backwards.

Decisions (documented in docs/NODE.md):

- joints of the message that the model does not control are ignored (e.g. gripper fingers);
- a controlled joint missing from the message, a duplicate name, a position/velocity array whose
  length differs from ``name``, or a NaN/inf in a controlled joint's value rejects the state;
- an empty ``velocity`` array means "not measured": dq = 0, accepted with a note (many
position-only
  publishers, e.g. joint_state_publisher, do this; the polytope is then the one at rest);
- a position (velocity) beyond its limit by at most ``margin`` rad (rad/s) is clamped onto the
  limit with a note (encoders read slightly past the URDF limits near the stops); beyond that the
  state is rejected, since the model would not describe the robot.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from reachable_space_ros.core.robot_model import JointLimits

# problem keys (diagnostics counters)
MISSING_JOINTS = "missing_joints"
DUPLICATE_NAMES = "duplicate_names"
LENGTH_MISMATCH = "length_mismatch"
NON_FINITE = "non_finite"
OUT_OF_LIMITS = "out_of_limits"
STAMP_BACKWARDS = "stamp_backwards"
# note keys (accepted with a correction)
NO_VELOCITY = "no_velocity"
CLAMPED = "clamped"

PROBLEMS = (MISSING_JOINTS, DUPLICATE_NAMES, LENGTH_MISMATCH, NON_FINITE, OUT_OF_LIMITS,
            STAMP_BACKWARDS)
NOTES = (NO_VELOCITY, CLAMPED)


@dataclass(frozen=True)
class JointReading:
    """Result of reading one JointState: usable (q, dq) or a problem with its reason."""

    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    problem: str | None = None
    reason: str = ""
    notes: dict[str, str] = field(default_factory=dict)  # note key -> human-readable text

    @property
    def ok(self) -> bool:
        return self.problem is None

    @property
    def note_text(self) -> str:
        return "; ".join(self.notes.values())


def _reject(problem: str, reason: str) -> JointReading:
    return JointReading(problem=problem, reason=reason)


def _clamp(values: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float,
           joint_names: Sequence[str], what: str) -> tuple[np.ndarray, str | None, str | None]:
    """Clamp ``values`` into [lo, hi]; error text if some exceed it by more than ``margin``."""
    excess = np.maximum(lo - values, values - hi)
    far = np.flatnonzero(excess > margin)
    if far.size:
        j = int(far[0])
        return values, (f"{what} of {joint_names[j]} = {values[j]:.4g} outside "
                        f"[{lo[j]:.4g}, {hi[j]:.4g}] by more than {margin:g}"), None
    near = np.flatnonzero(excess > 0.0)
    if not near.size:
        return values, None, None
    note = f"clamped {what} of " + ", ".join(joint_names[int(j)] for j in near)
    return np.clip(values, lo, hi), None, note


@lru_cache(maxsize=32)
def _rows(names: tuple[str, ...], joint_names: tuple[str, ...]) -> tuple[np.ndarray | None, str,
                                                                          str]:
    """(rows of ``joint_names`` in ``names``, "", "") or (None, problem, reason): a publisher's
    names are the same message after message, so this runs once per distinct name list."""
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        return None, DUPLICATE_NAMES, f"duplicate joint names {dup}"
    index = {n: i for i, n in enumerate(names)}
    missing = [j for j in joint_names if j not in index]
    if missing:
        return None, MISSING_JOINTS, f"joint state lacks {missing}"
    rows = np.array([index[j] for j in joint_names], dtype=np.intp)
    rows.flags.writeable = False  # shared by every call with these names
    return rows, "", ""


def read_joint_state(names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                     joint_names: Sequence[str], limits: JointLimits, margin: float
                     ) -> JointReading:
    """Pick the model's joints out of a JointState's ``name``/``position``/``velocity`` fields.

    Returns q, dq ordered like ``joint_names`` (the model's controlled joints), validated as
    described in the module docstring. Never raises on bad message content.
    """
    names = tuple(names)
    rows, problem, reason = _rows(names, tuple(joint_names))
    if rows is None and problem == DUPLICATE_NAMES:
        return _reject(problem, reason)
    if len(position) != len(names):
        return _reject(LENGTH_MISMATCH,
                       f"{len(position)} positions for {len(names)} joint names")
    if len(velocity) not in (0, len(names)):
        return _reject(LENGTH_MISMATCH,
                       f"{len(velocity)} velocities for {len(names)} joint names")
    if rows is None:
        return _reject(problem, reason)
    q = np.asarray(position, dtype=float)[rows]
    notes: dict[str, str] = {}
    if len(velocity):
        dq = np.asarray(velocity, dtype=float)[rows]
    else:
        dq = np.zeros(len(rows))
        notes[NO_VELOCITY] = "no velocities in the joint state: dq = 0"
    # (a sum is finite when every term is, joint values being far from overflow: one check for
    # the common case, the per-joint one only when it is not; Python floats: no numpy warning)
    q_values, dq_values = q.tolist(), dq.tolist()
    if not math.isfinite(sum(q_values) + sum(dq_values)):
        bad = [joint_names[i]
               for i in np.flatnonzero(~(np.isfinite(q) & np.isfinite(dq))).tolist()]
        if bad:
            return _reject(NON_FINITE, f"non-finite position or velocity of {bad}")
    # within the limits (compared as Python floats: a few joints, cheaper than 8 numpy calls):
    # nothing to clamp
    q_min, q_max, dq_min, dq_max = limits.bounds_lists
    if all(lo <= v <= hi for lo, v, hi in zip(q_min, q_values, q_max)) and all(
            lo <= v <= hi for lo, v, hi in zip(dq_min, dq_values, dq_max)):
        return JointReading(q=q, dq=dq, notes=notes)
    q, err, note_q = _clamp(q, limits.q_min, limits.q_max, margin, joint_names, "position")
    if err:
        return _reject(OUT_OF_LIMITS, err)
    dq, err, note_dq = _clamp(dq, limits.dq_min, limits.dq_max, margin, joint_names, "velocity")
    if err:
        return _reject(OUT_OF_LIMITS, err)
    clamped = "; ".join(n for n in (note_q, note_dq) if n)
    if clamped:
        notes[CLAMPED] = clamped
    return JointReading(q=q, dq=dq, notes=notes)


class StampMonitor:
    """Rejects joint states whose stamp is older than the newest accepted one.

    A backward jump larger than ``reset_after`` seconds is taken as a clock reset (a bag played
    again, a simulator restarted): it is accepted and becomes the new reference, as tf2 does when
    time jumps back. A zero stamp (publisher without a clock) is never compared.
    """

    def __init__(self, reset_after: float = 1.0) -> None:
        self.reset_after_ns = int(reset_after * 1e9)
        self.newest_ns: int | None = None
        self.resets = 0

    def check(self, stamp_ns: int) -> str | None:
        """None when the stamp is acceptable (and remembered), else the reason."""
        if stamp_ns == 0:
            return None
        if self.newest_ns is not None and stamp_ns < self.newest_ns:
            back = self.newest_ns - stamp_ns
            if back <= self.reset_after_ns:
                return f"stamp went backwards by {back * 1e-9:.6f} s"
            self.resets += 1
        self.newest_ns = stamp_ns
        return None
