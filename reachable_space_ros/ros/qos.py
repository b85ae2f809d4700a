"""QoS profiles of every topic of the node (one place, so node, tests and tools agree).

| topic                          | reliability | durability      | depth | why                          |
| ------------------------------ | ----------- | --------------- | ----- | ---------------------------- |
| joint_states (sub)             | best effort | volatile        | 50    | sensor data: matches reliable and best-effort publishers; 50 ms of a 1 kHz stream, so states arriving during a computation are counted (dropped), not lost unseen |
| environment_planes (sub)       | reliable    | transient local | 1     | planes published before the node started still apply |
| environment_obstacles (sub)    | reliable    | transient local | 1     | the same for obstacles (one MarkerArray is the whole set) |
| robot_description (sub)        | reliable    | transient local | 1     | as robot_state_publisher publishes it |
| reachable_space/polytope(s)    | reliable    | volatile        | 5     | every consumer gets every result; no stale replay on join |
| reachable_space/markers        | reliable    | volatile        | 5     | rviz2's default marker subscription QoS |
| /diagnostics                   | reliable    | volatile        | 10    | as diagnostic_updater         |
| the live view's subscriptions  | best effort | volatile        | 50    | viewer/bridge.py: a reliable writer neither waits for nor resends to an observer; 0.5 s of 100 Hz outputs, so a view at idle priority that the machine's load holds back forwards late rather than drops |
"""  # noqa: E501  (a table)
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

JOINT_STATES = QoSProfile(  # sensor-data QoS with a deeper history (table above)
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

ENVIRONMENT_PLANES = LATCHED
ENVIRONMENT_OBSTACLES = LATCHED
ROBOT_DESCRIPTION = LATCHED

OUTPUT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

MARKERS = OUTPUT

DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

VIEW = QoSProfile(  # the live view's subscriptions to the node's outputs (table above)
    history=HistoryPolicy.KEEP_LAST, depth=50,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
