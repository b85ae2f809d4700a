"""/diagnostics of the node as a diagnostic_msgs/DiagnosticArray (no diagnostic_updater needed).

API (stateless):

- ``DiagnosticsSnapshot``: what the node measured over the last window (rates, latency
  percentiles, counters of the window and in total, last status).
- ``health(snapshot) -> (level, message)``: OK, WARN or ERROR with the first reason:
  ERROR when the robot model is unusable or the last polytope FAILED; WARN while waiting for the
  model or for joint states, when the last polytope was EMPTY or DEGENERATE, or when joint states
  or planes were rejected, or states dropped by more than half, during the window.
- ``diagnostic_array(snapshot, name, hardware_id, stamp_ns) -> DiagnosticArray``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from reachable_space_ros.core.polytope import Status

from .messages import ns_to_stamp

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


@dataclass
class DiagnosticsSnapshot:
    """The node's health over the last ``window`` seconds (``*_total``: since start)."""

    window: float = 1.0
    model_state: str = "ready"          # "ready", "waiting" (robot_description) or "error: ..."
    input_rate: float = 0.0             # joint states received [Hz]
    output_rate: float = 0.0            # polytope results published [Hz]
    latency_p50_ms: float | None = None  # joint state received -> results published
    latency_p99_ms: float | None = None
    compute_p50_ms: float | None = None  # engine tick only
    compute_p99_ms: float | None = None
    received: int = 0                   # joint states in the window
    dropped: int = 0                    # superseded before being computed, in the window
    rejected: dict[str, int] = field(default_factory=dict)   # problem -> count in the window
    corrected: dict[str, int] = field(default_factory=dict)  # note -> count in the window
    planes_rejected: int = 0            # planes rejected in the window
    totals: dict[str, int] = field(default_factory=dict)     # counter -> count since start
    active_planes: int = 0
    pending_planes: int = 0             # planes of a newer set waiting for its kept hull
    active_obstacles: int = 0
    last_status: int | None = None
    last_status_message: str = ""
    horizon: float = 0.0
    rate: float = 0.0


def health(s: DiagnosticsSnapshot) -> tuple[int, str]:
    """(level, message) of a snapshot; the message names the most severe reason."""
    if s.model_state.startswith("error"):
        return ERROR, f"robot model unusable: {s.model_state[6:].strip()}"
    if s.last_status == Status.FAILED:
        return ERROR, f"last polytope FAILED: {s.last_status_message}"
    if s.model_state == "waiting":
        return WARN, "waiting for robot_description"
    if s.received == 0:
        return WARN, f"no joint states in the last {s.window:g} s"
    rejected = sum(s.rejected.values())
    if rejected:
        worst = max(s.rejected, key=s.rejected.get)
        return WARN, f"{rejected} joint states rejected ({worst})"
    if s.planes_rejected:
        return WARN, f"{s.planes_rejected} environment planes rejected"
    if s.last_status == Status.EMPTY:
        return WARN, f"last polytope EMPTY: {s.last_status_message}"
    if s.last_status == Status.DEGENERATE:
        return WARN, f"last polytope DEGENERATE: {s.last_status_message}"
    if s.received and s.rate == 0.0 and s.dropped > s.received // 2:
        return WARN, f"dropped {s.dropped} of {s.received} joint states (computing too slowly)"
    return OK, "ok"


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def diagnostic_array(s: DiagnosticsSnapshot, name: str, hardware_id: str, stamp_ns: int
                     ) -> DiagnosticArray:
    level, message = health(s)
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    last = Status(s.last_status).name if s.last_status is not None else "none"
    pairs = [
        ("model", s.model_state),
        ("input rate [Hz]", s.input_rate),
        ("output rate [Hz]", s.output_rate),
        ("latency p50 [ms]", s.latency_p50_ms),
        ("latency p99 [ms]", s.latency_p99_ms),
        ("compute p50 [ms]", s.compute_p50_ms),
        ("compute p99 [ms]", s.compute_p99_ms),
        ("joint states in window", s.received),
        ("dropped in window", s.dropped),
        ("active planes", s.active_planes),
        ("pending planes", s.pending_planes),
        ("active obstacles", s.active_obstacles),
        ("horizon [s]", s.horizon),
        ("rate [Hz]", s.rate),
        ("last status", last),
        ("last status message", s.last_status_message),
    ]
    pairs += [(f"rejected {k} in window", v) for k, v in sorted(s.rejected.items())]
    pairs += [(f"corrected {k} in window", v) for k, v in sorted(s.corrected.items())]
    pairs.append(("planes rejected in window", s.planes_rejected))
    pairs += [(f"total {k}", v) for k, v in sorted(s.totals.items())]
    status.values = [KeyValue(key=k, value=_fmt(v)) for k, v in pairs]
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(stamp_ns)
    arr.status = [status]
    return arr
