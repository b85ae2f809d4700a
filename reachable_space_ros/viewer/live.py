"""What a live observer of the node sees: output rate, latency by stamp, volume, status.

Latency is receipt of a joint state -> receipt of the end-effector polytope computed from it
(matched by header stamp), both seen by the same process (the demo: when its callback runs; the
view: the DDS receipt times of its raw intake, viewer/intake.py).
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

STATUS_NAMES = {0: "OK", 1: "DEGENERATE", 2: "EMPTY", 3: "FAILED"}
MAX_PENDING = 5000  # joint-state stamps waiting for their polytope


def _stamp_key(header: Any) -> tuple[int, int]:
    return (header.stamp.sec, header.stamp.nanosec)


@dataclass
class LiveStats:
    """Receipt times, latencies, the last volume and status (see the module docstring)."""

    started: float = field(default_factory=time.monotonic)
    arrivals: deque = field(default_factory=lambda: deque(maxlen=200))   # receipt times
    latencies: deque = field(default_factory=lambda: deque(maxlen=500))  # joint state -> polytope
    sent: dict = field(default_factory=dict)                             # stamp -> receipt time
    count: int = 0
    first_input: float | None = None                                     # first joint state
    volume: float = float("nan")
    status: str = "-"

    def on_joint_state(self, msg: Any) -> None:
        """A sensor_msgs/JointState arrived."""
        self.joint_state_seen(_stamp_key(msg.header))

    def on_polytope(self, msg: Any) -> None:
        """A reachable_space_msgs/ReachablePolytope arrived."""
        self.polytope_seen(_stamp_key(msg.header), msg.volume, msg.status)

    def joint_state_seen(self, stamp: tuple[int, int], at: float | None = None) -> None:
        """A joint state stamped (sec, nanosec) arrived at ``at`` (time.monotonic(); now if
        None)."""
        now = time.monotonic() if at is None else at
        if self.first_input is None:
            self.first_input = now
        self.sent[stamp] = now
        if len(self.sent) > MAX_PENDING:
            self.sent.pop(next(iter(self.sent)))

    def polytope_seen(self, stamp: tuple[int, int], volume: float, status: int,
                      at: float | None = None) -> None:
        """A polytope stamped (sec, nanosec), of this volume [m^3] and status, arrived at ``at``
        (time.monotonic(); now if None)."""
        self.polytope_arrived(stamp, at)
        self.state(volume, status)

    def polytope_arrived(self, stamp: tuple[int, int], at: float | None = None) -> None:
        """A polytope stamped (sec, nanosec) arrived at ``at`` (time.monotonic(); now if None);
        its volume and status: ``state``."""
        now = time.monotonic() if at is None else at
        self.count += 1
        self.arrivals.append(now)
        sent = self.sent.get(stamp)
        if sent is not None:
            self.latencies.append(now - sent)

    def state(self, volume: float, status: int) -> None:
        """The latest polytope's volume [m^3] and status."""
        self.volume = volume
        self.status = STATUS_NAMES.get(status, "?")

    def rate(self, now: float) -> int:
        """Polytopes received within the last second."""
        return sum(1 for t in self.arrivals if now - t <= 1.0)

    def percentile_ms(self, fraction: float) -> float:
        lat = sorted(self.latencies)
        if not lat:
            return float("nan")
        return lat[min(len(lat) - 1, int(fraction * len(lat)))] * 1e3

    def record(self) -> dict[str, Any]:
        """The live status as a JSON-ready mapping (the view's status channel)."""
        now = time.monotonic()
        def finite(v: float) -> float | None:  # JSON has no NaN: absent until measured
            return v if math.isfinite(v) else None

        return {"elapsed_s": round(now - self.started, 3), "rate_hz": self.rate(now),
                "latency_p50_ms": finite(self.percentile_ms(0.5)),
                "latency_p99_ms": finite(self.percentile_ms(0.99)),
                "volume_l": finite(self.volume * 1e3),
                "status": self.status, "polytopes": self.count}

    def line(self, prefix: str = "[demo]") -> str:
        now = time.monotonic()
        return (f"{prefix} {now - self.started:6.1f} s | {float(self.rate(now)):5.1f} ticks/s | "
                f"latency p50 {self.percentile_ms(0.5):5.2f} ms p99 "
                f"{self.percentile_ms(0.99):5.2f} ms | volume {self.volume * 1e3:7.3f} L | "
                f"status {self.status} | polytopes {self.count}")
