"""A simulated Franka Panda: torque-driven dynamics published as joint_states (+ planes).

Motion: a computed-torque controller (joint-space PD on the tracking error plus the robot's own
dynamics, i.e. PD + gravity/Coriolis compensation scaled by M)

    tau = clip( M(q) (ddq_r + K_d (dq_r - dq) + K_p (q_r - q)) + C(q, dq) dq + g(q),  tau limits )

tracks minimum-jerk (quintic) segments between random waypoints drawn well inside the joint
limits, with segment durations chosen so that the reference speed stays below half the velocity
limit. The dynamics are integrated with `core.simulation.TorqueSimulator.step` (eq. 18) at 1 kHz
and published at 100 Hz: positions, velocities and the applied torques as efforts. The model
carries `payload_mass` at the tool frame (eq. 1, section 2.1), so efforts include the payload.

Everything published is a function of (scenario, seed, payload_mass) only: the stamps are
start + k * period, so a seed gives the same bag content up to the start time.

Scenarios: `free` (motion only), `planes` (a script of EnvironmentPlanes, including an episode
where the planes exclude every reachable point), `payload` (motion carrying a payload, default
2 kg), `malformed` (every other message corrupted, for the robustness tests), `scene` (obstacles
on /environment_obstacles at SCENE_RATE: a table, a box moving back and forth beside the arm
and a point cluster; `scene_obstacles(t)`).
"""
from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.robot_model import Payload, RobotModel
from reachable_space_ros.core.simulation import TorqueSimulator
from reachable_space_ros.ros import topics
from reachable_space_ros.ros.cdr import sec_nanosec

SCENARIOS = ("free", "planes", "payload", "malformed", "scene")
PUBLISH_RATE = 100.0  # [Hz] joint_states
SIM_DT = 0.001  # [s] controller and integration step (1 kHz, like the Panda's FCI)
DEFAULT_PAYLOAD = 2.0  # [kg] of the `payload` scenario when no mass is given
TARGET_RANGE = 0.5  # waypoints in the central 50 % of each joint range
SPEED_FRACTION = 0.5  # reference speed <= this fraction of the velocity limit
KP = 100.0  # [1/s^2] PD gains of the (M-scaled) tracking error: 10 rad/s, critically damped
KD = 20.0  # [1/s]

JOINT_STATES_TOPIC = topics.absolute(topics.JOINT_STATES_TOPIC)
PLANES_TOPIC = topics.absolute(topics.ENVIRONMENT_PLANES_TOPIC)
OBSTACLES_TOPIC = topics.absolute(topics.ENVIRONMENT_OBSTACLES_TOPIC)
SCENE_RATE = 5.0  # [Hz] obstacle messages of the `scene` scenario (the box moves)
INFO_TOPIC = "/simulation/info"


class SimSourceError(ReachableSpaceError, ValueError):
    """Bad simulation options (scenario, mass, duration)."""


# ----------------------------------------------------------------------------- reference motion
@dataclass
class MinimumJerkPath:
    """Quintic segments q(s) = a + (b - a)(10 s^3 - 15 s^4 + 6 s^5), s = t / T, between
    waypoints."""

    robot: RobotModel
    rng: np.random.Generator
    start: np.ndarray
    _segments: list = field(default_factory=list)  # (t0, T, a, b)

    def __post_init__(self) -> None:
        lim = self.robot.limits
        self._mid = 0.5 * (lim.q_min + lim.q_max)
        self._half = 0.5 * TARGET_RANGE * (lim.q_max - lim.q_min)
        self._vmax = SPEED_FRACTION * np.minimum(-lim.dq_min, lim.dq_max)
        self._extend(0.0, self.start)

    def _extend(self, t0: float, a: np.ndarray) -> None:
        b = self._mid + self._half * self.rng.uniform(-1.0, 1.0, a.size)
        # The quintic's peak speed is 1.875 |b - a| / T.
        duration = max(
            float(self.rng.uniform(1.5, 3.5)), float(np.max(1.875 * np.abs(b - a) / self._vmax))
        )
        self._segments.append((t0, duration, a, b))

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference (q, dq, ddq) at time t [s]."""
        t0, dur, a, b = self._segments[-1]
        while t > t0 + dur:
            self._extend(t0 + dur, b)
            t0, dur, a, b = self._segments[-1]
        s = (t - t0) / dur
        d = b - a
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / dur
        acc = (60 * s - 180 * s**2 + 120 * s**3) / dur**2
        return a + d * pos, d * vel, d * acc


# ----------------------------------------------------------------------------- plane scripts
# (time [s], planes, label): each plane is an EnvironmentPlanes coef (a, b, c, d) meaning
# a x + b y + c z + d <= 0 in the base frame. An empty list clears the planes.
PlaneSet = list[tuple[float, float, float, float]]


def _ge(axis: int, value: float) -> tuple[float, float, float, float]:
    """The plane `x_axis >= value` as coef: -x_axis + value <= 0 (normal towards the obstacle)."""
    n = [0.0, 0.0, 0.0]
    n[axis] = -1.0
    return (n[0], n[1], n[2], float(value))


PLANE_SCRIPT: list[tuple[float, PlaneSet, str]] = [
    (0.0, [], "no planes"),
    (4.0, [_ge(2, 0.2)], "table z >= 0.2 m"),
    (10.0, [_ge(2, 0.5), _ge(1, -0.2)], "z >= 0.5 m and y >= -0.2 m (paper Fig. 3)"),
    (17.0, [_ge(2, 2.0)], "z >= 2.0 m: excludes every reachable point"),
    (22.0, [(0.0, 0.0, -1.0, 0.3), (1.0, 0.0, 0.0, -0.7)], "z >= 0.3 m and x <= 0.7 m"),
    (27.0, [], "planes cleared"),
]


# ----------------------------------------------------------------------------- malformed cases
def _malformed_cases(names: list[str]) -> list[tuple[str, Callable[[dict], dict]]]:
    """(label, transform of a good joint-state dict) for the robustness bag."""
    n = len(names)

    def nan_pos(m):
        m["position"][2] = math.nan
        return m
    def inf_pos(m):
        m["position"][0] = math.inf
        return m
    def nan_vel(m):
        m["velocity"][4] = math.nan
        return m
    def inf_vel(m):
        m["velocity"][1] = -math.inf
        return m
    def missing(m): return {k: (v[:-1] if isinstance(v, list) else v) for k, v in m.items()}
    def extra(m):
        m["name"] = m["name"] + ["panda_finger_joint1"]
        for k in ("position", "velocity", "effort"):
            m[k] = m[k] + [0.02]
        return m
    def duplicate(m):
        m["name"][3] = m["name"][2]
        return m
    def short_pos(m):
        m["position"] = m["position"][: n - 2]
        return m
    def long_vel(m):
        m["velocity"] = m["velocity"] + [0.0]
        return m
    def outside(m):
        m["position"][3] = 0.5
        return m  # panda_joint4 range is [-3.07, -0.07]
    def far_outside(m):
        m["position"][0] = 10.0
        return m
    def backwards(m):
        m["stamp_offset"] = -1.0
        return m
    def empty(m): return {"name": [], "position": [], "velocity": [], "effort": []}
    def no_velocity(m):
        m["velocity"] = []
        return m
    def unknown_names(m):
        m["name"] = [f"joint_{i}" for i in range(n)]
        return m
    def shuffled(m):  # valid: a permutation of the names with their values
        order = list(reversed(range(n)))
        return {k: ([v[i] for i in order] if isinstance(v, list) else v) for k, v in m.items()}

    return [("nan_position", nan_pos), ("inf_position", inf_pos), ("nan_velocity", nan_vel),
            ("inf_velocity", inf_vel), ("missing_joint", missing), ("extra_joint", extra),
            ("duplicate_names", duplicate), ("short_positions", short_pos),
            ("long_velocities", long_vel), ("position_outside_limits", outside),
            ("position_far_outside", far_outside), ("stamp_backwards", backwards),
            ("empty_message", empty), ("no_velocities", no_velocity),
            ("unknown_names", unknown_names), ("shuffled_order_valid", shuffled)]


MALFORMED_PLANES: list[tuple[str, PlaneSet, str]] = [
    ("zero_normal", [(0.0, 0.0, 0.0, 0.3)], "panda_link0"),
    ("nan_normal", [(math.nan, 0.0, -1.0, 0.3)], "panda_link0"),
    ("inf_offset", [(0.0, 0.0, -1.0, math.inf)], "panda_link0"),
    ("wrong_frame", [_ge(2, 0.2)], "world_that_does_not_exist"),
    ("valid_table", [_ge(2, 0.2)], "panda_link0"),
    ("empty_list_clears", [], "panda_link0"),
    ("mixed_valid_and_zero", [_ge(2, 0.2), (0.0, 0.0, 0.0, 1.0)], ""),
]


# ----------------------------------------------------------------------------- the source
def scene_obstacles(t: float) -> list:
    """The obstacles of the `scene` scenario at time t [s] (base frame, metres): a table top
    (z = -0.06 m) under the arm, a box sliding along y in front of it (period 8 s) and a
    cluster of 60 points (a seeded cloud) beside it."""
    from reachable_space_ros.core.obstacles import Obstacle

    cloud = np.random.default_rng(14).normal(size=(60, 3)) * 0.03 + [0.42, -0.42, 0.38]
    y = 0.3 * math.sin(2.0 * math.pi * t / 8.0)
    return [Obstacle.box("table", (1.2, 1.2, 0.04), (0.45, 0.0, -0.08)),
            Obstacle.box("box", (0.14, 0.14, 0.25), (0.72, y, 0.45)),
            Obstacle.convex("cluster", cloud)]


@dataclass
class SimSample:
    """One published tick: time since start [s] and what to publish (dicts, transport-free)."""

    t: float
    joint_state: dict | None = None
    planes: tuple[PlaneSet, str, str] | None = None  # (planes, frame_id, label)
    obstacles: list | None = None  # core Obstacles in the base frame (the whole set)


class SimulatedPanda:
    """Deterministic (for a seed) Panda motion and scenario events, independent of any
    transport."""

    def __init__(self, scenario: str = "free", seed: int = 0, payload_mass: float | None = None,
                 robot: RobotModel | None = None) -> None:
        if scenario not in SCENARIOS:
            raise SimSourceError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
        if payload_mass is None:
            payload_mass = DEFAULT_PAYLOAD if scenario == "payload" else 0.0
        if not (math.isfinite(payload_mass) and payload_mass >= 0.0):
            raise SimSourceError(f"payload mass must be finite and >= 0, got {payload_mass}")
        self.scenario = scenario
        self.seed = int(seed)
        self.payload_mass = float(payload_mass)
        base = robot or RobotModel.panda()
        self.robot = base.with_payload(
            Payload(self.payload_mass) if self.payload_mass > 0 else None
        )
        self.sim = TorqueSimulator(self.robot, dt=SIM_DT, limits="clamp")
        self.rng = np.random.default_rng(self.seed)
        self.names = list(self.robot.joint_names)
        start = self.robot.neutral()
        self.path = MinimumJerkPath(self.robot, self.rng, start)
        self.q = start.copy()
        self.dq = np.zeros_like(start)
        self.tau = np.zeros_like(start)
        self._cases = _malformed_cases(self.names)
        self._data = self.robot.model.createData()

    def info(self) -> dict:
        """What the source is (published once, latched, on /simulation/info)."""
        return {"scenario": self.scenario, "seed": self.seed, "payload_mass": self.payload_mass,
                "publish_rate": PUBLISH_RATE, "sim_dt": SIM_DT, "joint_names": self.names,
                "base_frame": self.robot.base_frame, "tip_frame": self.robot.tip_frame}

    def _control(self, t: float) -> np.ndarray:
        """Computed-torque PD tracking the reference (see the module docstring)."""
        import pinocchio as pin

        q_r, dq_r, ddq_r = self.path.sample(t)
        model, data = self.robot.model, self._data
        mass = pin.crba(model, data, self.q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        nle = pin.nonLinearEffects(model, data, self.q, self.dq)
        acc = ddq_r + KD * (dq_r - self.dq) + KP * (q_r - self.q)
        lim = self.robot.limits
        return np.clip(mass @ acc + nle, lim.tau_min, lim.tau_max)

    def _advance(self, t0: float, period: float) -> None:
        steps = int(round(period / SIM_DT))
        for k in range(steps):
            self.tau = self._control(t0 + k * SIM_DT)
            self.q, self.dq = self.sim.step(self.q, self.dq, self.tau)

    def _joint_state(self) -> dict:
        return {"name": list(self.names), "position": self.q.tolist(),
                "velocity": self.dq.tolist(), "effort": self.tau.tolist()}

    def samples(self, duration: float) -> Iterator[SimSample]:
        """The ticks of a run of `duration` seconds (k / PUBLISH_RATE, k = 0, 1, ...)."""
        if not (math.isfinite(duration) and duration > 0):
            raise SimSourceError(f"duration must be > 0, got {duration}")
        period = 1.0 / PUBLISH_RATE
        script = list(PLANE_SCRIPT) if self.scenario == "planes" else []
        ticks = int(round(duration * PUBLISH_RATE))
        for k in range(ticks):
            t = k * period
            sample = SimSample(t, self._joint_state())
            while script and script[0][0] <= t + 1e-9:
                when, planes, label = script.pop(0)
                sample.planes = (planes, self.robot.base_frame, label)
            if self.scenario == "malformed":
                self._corrupt(k, sample)
            if self.scenario == "scene" and k % int(round(PUBLISH_RATE / SCENE_RATE)) == 0:
                sample.obstacles = scene_obstacles(t)
            yield sample
            self._advance(t, period)

    def _corrupt(self, k: int, sample: SimSample) -> None:
        """Odd ticks carry a corrupted joint state; every 25th tick a (mostly bad) planes
        message."""
        if k % 2 == 1:
            label, transform = self._cases[(k // 2) % len(self._cases)]
            sample.joint_state = transform(sample.joint_state)
            sample.joint_state["label"] = label
        if k % 25 == 10:
            label, planes, frame = MALFORMED_PLANES[(k // 25) % len(MALFORMED_PLANES)]
            sample.planes = (planes, frame, label)


# ----------------------------------------------------------------------------- over DDS
@dataclass
class SimulationResult:
    joint_states: int = 0
    planes: int = 0
    obstacles: int = 0
    interrupted: bool = False


def _joint_state_msg(js: dict, stamp_ns: int):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_nanosec(stamp_ns)
    msg.header.frame_id = f"malformed:{js['label']}" if "label" in js else ""
    msg.name = list(js["name"])
    msg.position = [float(v) for v in js["position"]]
    msg.velocity = [float(v) for v in js["velocity"]]
    msg.effort = [float(v) for v in js["effort"]]
    return msg


def _planes_msg(planes: PlaneSet, frame_id: str, stamp_ns: int):
    from shape_msgs.msg import Plane

    from reachable_space_msgs.msg import EnvironmentPlanes

    msg = EnvironmentPlanes()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_nanosec(stamp_ns)
    msg.header.frame_id = frame_id
    msg.planes = [Plane(coef=[float(c) for c in coef]) for coef in planes]
    return msg


def run_over_dds(source: SimulatedPanda, duration: float, wait_for_subscribers: float = 0.0,
                 log: Callable[[str], None] = lambda s: None) -> SimulationResult:
    """Publish the source's run in real time: joint_states, planes (latched) and info (latched).

    `wait_for_subscribers` [s]: wait up to that long for a joint_states subscriber first, so a
    recorder started before the simulator gets the run from its first message.
    """
    import time

    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    from reachable_space_msgs.msg import EnvironmentPlanes
    from reachable_space_ros.ros.obstacle_markers import obstacle_markers
    from reachable_space_ros.ros.session import ros_session

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    result = SimulationResult()
    with ros_session("simulated_panda") as session:
        node, flag = session.node, session.flag
        js_pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        planes_pub = node.create_publisher(EnvironmentPlanes, PLANES_TOPIC, latched)
        obstacles_pub = node.create_publisher(MarkerArray, OBSTACLES_TOPIC, latched)
        info_pub = node.create_publisher(String, INFO_TOPIC, latched)
        end_wait = time.monotonic() + wait_for_subscribers
        while (
            time.monotonic() < end_wait and js_pub.get_subscription_count() == 0 and not flag.stop
        ):
            time.sleep(0.02)
        info_pub.publish(String(data=json.dumps(source.info(), sort_keys=True)))
        start_ns = node.get_clock().now().nanoseconds
        start = time.monotonic()
        for sample in source.samples(duration):
            while not flag.stop and (left := start + sample.t - time.monotonic()) > 0:
                time.sleep(min(left, 0.05))
            if flag.stop:
                result.interrupted = True
                break
            stamp = start_ns + int(round(sample.t * 1e9))
            if sample.planes is not None:
                planes, frame, label = sample.planes
                planes_pub.publish(_planes_msg(planes, frame, stamp))
                result.planes += 1
                log(f"t={sample.t:5.2f} s planes: {label}")
            if sample.obstacles is not None:
                obstacles_pub.publish(obstacle_markers(sample.obstacles,
                                                       source.robot.base_frame, stamp))
                result.obstacles += 1
            js = sample.joint_state
            offset = int(js.get("stamp_offset", 0.0) * 1e9)
            js_pub.publish(_joint_state_msg(js, stamp + offset))
            result.joint_states += 1
        for pub in (js_pub, planes_pub, obstacles_pub, info_pub):
            pub.wait_for_all_acked(Duration(seconds=2.0))
    return result
