"""The accuracy evaluation of section 3-4 of the paper, run over many random configurations.

For each random configuration (q, dq) and each horizon t_h:

1. P_x = ReachableSpaceComputer.compute(q, dq) (the linear model, ICHM with tolerance δ) and the
   datasheet cube C_x (eq. 24, ``core.cube``), both timed;
2. every vertex torque tau_i of P_x (``Polytope.torques``) is held for t_h in the nonlinear
   simulation of eq. 18-19 (``core.simulation``, Δt = 5 ms) from (q, dq), giving X;
3. m1-m3 (eq. 20-22, ``evaluation.metrics``) of P_x and of C_x against the same X;
4. optionally, the execution time of P_x with 10..1000 random environment planes (Fig. 9).

Determinism: configuration i draws its state from ``numpy.random.default_rng([seed, i])`` and its
planes from ``default_rng([seed, i, horizon index, plane count])``; every computation is cold (no
ICHM warm start) and has no wall-clock budget, so the accuracy results are bit-identical whatever
the number of worker processes or the order in which they finish. Only the timings vary.

Parallelism: configurations are spread over a ``multiprocessing`` pool (spawn context: each
worker builds its own robot model, computer and simulator once, in its initializer), or, with a
``ChunkMapper`` (``evaluate --scheduler``: app/cluster.py on a Dask cluster), in chunks of
consecutive configurations, one task each (``evaluate_chunk``: one evaluator per worker
process, kept for its later chunks).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import multiprocessing
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from reachable_space_ros.core.cube import FRANKA_PANDA_CARTESIAN, CartesianLimits
from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.planes import Planes
from reachable_space_ros.core.polytope import Polytope, Status
from reachable_space_ros.core.reachable_space import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import HeldTorques
from reachable_space_ros.core.simulation import (
    DEFAULT_DT,
    LIMIT_MODES,
    SimulationError,
    TorqueSimulator,
    steps_for,
)
from reachable_space_ros.evaluation.metrics import (
    SetMetrics,
    inside,
    set_metrics,
    simulated_points,
)

PAPER_HORIZONS: tuple[float, ...] = (0.05, 0.15, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
PAPER_PLANE_COUNTS: tuple[int, ...] = (0, 10, 100, 500, 1000)


class EvaluationError(ReachableSpaceError, ValueError):
    """Invalid evaluation settings."""


@dataclass(frozen=True)
class EvaluationSettings:
    """Everything that defines an evaluation run (all of it is written into the results).

    configs: number of random configurations; horizons: t_h values (s), each a whole number of
    dt steps; dt: simulation step (s); tolerance: ICHM δ (m); limits: simulation limit handling
    ("clamp" hardware limits or "none", see core.simulation); velocity_scale: dq is drawn
    uniformly in velocity_scale * [dq_min, dq_max] (0: start at rest); inside_tolerance: a point
    is in a set when it violates no facet by more than this (m); plane_counts: numbers of random
    environment planes for the timing sweep (empty: no sweep); timing_configs: how many of the
    configurations get the plane sweep (None: all); workers: processes (0: one per CPU).
    """

    configs: int = 100
    horizons: tuple[float, ...] = PAPER_HORIZONS
    seed: int = 0
    dt: float = DEFAULT_DT
    tolerance: float = 1e-3
    limits: str = "clamp"
    velocity_scale: float = 0.0
    inside_tolerance: float = 1e-6
    plane_counts: tuple[int, ...] = PAPER_PLANE_COUNTS
    timing_configs: int | None = None
    backend: str = "native"
    workers: int = 0
    cartesian_limits: CartesianLimits = FRANKA_PANDA_CARTESIAN

    def __post_init__(self) -> None:
        if int(self.configs) < 1:
            raise EvaluationError(f"configs must be >= 1, got {self.configs}")
        horizons = tuple(float(h) for h in self.horizons)
        if not horizons:
            raise EvaluationError("at least one horizon is needed")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise EvaluationError(f"dt must be a positive number of seconds, got {self.dt}")
        for h in horizons:
            try:
                steps_for(h, self.dt)
            except ValueError as exc:
                raise EvaluationError(str(exc)) from exc
        if len(set(horizons)) != len(horizons):
            raise EvaluationError("horizons must be distinct")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise EvaluationError(f"tolerance must be > 0, got {self.tolerance}")
        if self.limits not in LIMIT_MODES:
            raise EvaluationError(f"limits must be one of {LIMIT_MODES}, got {self.limits!r}")
        if not (math.isfinite(self.velocity_scale) and 0.0 <= self.velocity_scale <= 1.0):
            raise EvaluationError(f"velocity_scale must be in [0, 1], got {self.velocity_scale}")
        if not (math.isfinite(self.inside_tolerance) and self.inside_tolerance >= 0):
            raise EvaluationError(f"inside_tolerance must be >= 0, got {self.inside_tolerance}")
        counts = tuple(int(c) for c in self.plane_counts)
        if any(c < 0 for c in counts) or len(set(counts)) != len(counts):
            raise EvaluationError(f"plane counts must be distinct and >= 0, got {counts}")
        if self.timing_configs is not None and int(self.timing_configs) < 0:
            raise EvaluationError("timing_configs must be >= 0")
        if int(self.workers) < 0:
            raise EvaluationError("workers must be >= 0")
        object.__setattr__(self, "horizons", horizons)
        object.__setattr__(self, "plane_counts", counts)

    @property
    def worker_count(self) -> int:
        wanted = self.workers or (os.cpu_count() or 1)
        return max(1, min(int(wanted), int(self.configs)))

    @property
    def timed_configs(self) -> int:
        """Number of configurations that get the plane-timing sweep."""
        if not self.plane_counts:
            return 0
        return (
            self.configs if self.timing_configs is None else min(self.configs, self.timing_configs)
        )

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)  # cartesian_limits becomes a nested dict
        d["horizons"], d["plane_counts"] = list(self.horizons), list(self.plane_counts)
        d["robot"] = "Franka Emika Panda (example-robot-data), tip panda_hand_tcp"
        return d


@dataclass
class Sample:
    """One configuration at one horizon: P_x and C_x metrics against the simulated X."""

    config: int
    horizon: float
    status: str                         # P_x status name (or SIMULATION_FAILED); metrics when "OK"
    reason: str
    n_vertices: int
    polytope: SetMetrics | None
    cube: SetMetrics | None
    polytope_ms: float                  # P_x computation (ICHM), from Polytope.compute_ms
    cube_ms: float                      # C_x computation
    simulation_s: float                 # rollouts of all vertex torques (eq. 18-19)
    metrics_s: float = 0.0              # m1-m3 of both sets (point tests, hull volumes)
    q: list = field(default_factory=list)
    dq: list = field(default_factory=list)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["polytope"] = self.polytope.to_dict() if self.polytope else None
        d["cube"] = self.cube.to_dict() if self.cube else None
        return d


@dataclass
class PlaneTiming:
    """Execution time of P_x with ``planes`` random environment planes."""

    config: int
    horizon: float
    planes: int
    compute_ms: float
    status: str
    n_vertices: int

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class EvaluationResult:
    settings: EvaluationSettings
    samples: list[Sample]
    plane_timings: list[PlaneTiming]
    wall_time_s: float
    workers: int

    def to_dict(self) -> dict:
        return {
            "settings": self.settings.to_dict(),
            "workers": self.workers,
            "wall_time_s": self.wall_time_s,
            "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                        "python": platform.python_version()},
            "samples": [s.to_dict() for s in self.samples],
            "plane_timings": [t.to_dict() for t in self.plane_timings],
        }


# ---------------------------------------------------------------------------- one configuration
def sample_state(robot: RobotModel, seed: int, index: int,
                 velocity_scale: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Configuration ``index`` of run ``seed``: q uniform in [q_min, q_max], dq uniform in
    velocity_scale * [dq_min, dq_max] (its own RNG stream, so independent of the run's order)."""
    rng = np.random.default_rng([int(seed), int(index)])
    lim = robot.limits
    q = rng.uniform(lim.q_min, lim.q_max)
    dq = velocity_scale * rng.uniform(lim.dq_min, lim.dq_max)
    return q, dq


def random_planes(rng: np.random.Generator, polytope: Polytope, count: int) -> Planes:
    """``count`` random half-spaces a.x <= b that cut P_x but keep its vertex centroid c inside.

    a is uniform on the sphere; b = a.c + u (h(a) - a.c) with h the support of P_x and
    u ~ U(0.2, 1), so every plane removes a slice of the polytope (planes that miss it would be
    pruned by ``core.planes`` and time nothing).
    """
    if count == 0:
        return Planes(np.zeros((0, 3)), np.zeros(0))
    a = rng.normal(size=(count, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    centre = polytope.vertices.mean(axis=0)
    support = (polytope.vertices @ a.T).max(axis=0)
    base = a @ centre
    b = base + rng.uniform(0.2, 1.0, size=count) * (support - base)
    return Planes(a, b)


class ConfigurationEvaluator:
    """Evaluates configurations with one robot, computer and simulator (one per process)."""

    def __init__(self, settings: EvaluationSettings, robot: RobotModel | None = None) -> None:
        self.settings = settings
        self.robot = robot or RobotModel.panda()
        # Cold starts and no time budget: results must not depend on history or machine load.
        self.options = ReachableSpaceOptions(
            tolerance=settings.tolerance, backend=settings.backend, warm_start=False,
            time_limit=None)
        self.computer = ReachableSpaceComputer(self.robot, self.options)
        self.held = HeldTorques(TorqueSimulator(self.robot, settings.dt, settings.limits))
        # The first computation of a process pays one-off set-up costs; keep them out of timings.
        self.computer.compute(self.robot.neutral(), np.zeros(self.robot.n),
                              options=self.options.replace(horizon=settings.horizons[0]))

    def _cube(self, q: np.ndarray, dq: np.ndarray, horizon: float) -> Polytope:
        """C_x of eq. 24 (its compute_ms includes the kinematics it needs)."""
        return self.computer.compute_cube(q, dq, limits=self.settings.cartesian_limits,
                                          options=self.options.replace(horizon=horizon))

    def evaluate_horizon(self, index: int, q: np.ndarray, dq: np.ndarray,
                         horizon: float) -> tuple[Sample, Polytope]:
        s = self.settings
        poly = self.computer.compute(q, dq, options=self.options.replace(horizon=horizon))
        cube = self._cube(q, dq, horizon)
        sample = Sample(config=index, horizon=horizon, status=poly.status.name,
                        reason=poly.status_message, n_vertices=int(poly.vertices.shape[0]),
                        polytope=None, cube=None, polytope_ms=float(poly.compute_ms),
                        cube_ms=float(cube.compute_ms), simulation_s=0.0,
                        q=q.tolist(), dq=dq.tolist())
        if poly.status != Status.OK:
            return sample, poly
        t0 = time.perf_counter()
        try:
            positions = self.held.positions_batch(q, dq, poly.torques, horizon)
        except SimulationError as exc:
            sample.status, sample.reason = "SIMULATION_FAILED", str(exc)
            return sample, poly
        t1 = time.perf_counter()
        sample.simulation_s = t1 - t0
        X = simulated_points(positions)
        sample.polytope = set_metrics(X, inside(poly, X, s.inside_tolerance), poly.volume)
        if cube.ok:  # same X, so the same R2 = CH(X)
            sample.cube = set_metrics(X, inside(cube, X, s.inside_tolerance), cube.volume,
                                      volume_r2=sample.polytope.volume_r2)
        sample.metrics_s = time.perf_counter() - t1
        return sample, poly

    def plane_timings(self, index: int, q, dq, h_index: int, horizon: float,
                      poly: Polytope) -> list[PlaneTiming]:
        out = []
        for count in self.settings.plane_counts:
            if count == 0:
                timed = poly  # the very same call as the accuracy run
            else:
                rng = np.random.default_rng([self.settings.seed, index, h_index, count])
                planes = random_planes(rng, poly, count)
                timed = self.computer.compute(
                    q, dq, options=self.options.replace(horizon=horizon, planes=planes))
            out.append(PlaneTiming(config=index, horizon=horizon, planes=count,
                                   compute_ms=float(timed.compute_ms), status=timed.status.name,
                                   n_vertices=int(timed.vertices.shape[0])))
        return out

    def evaluate(self, index: int) -> tuple[list[Sample], list[PlaneTiming]]:
        """Every horizon of configuration ``index`` (and its plane sweep when selected)."""
        s = self.settings
        q, dq = sample_state(self.robot, s.seed, index, s.velocity_scale)
        samples, timings = [], []
        for h_index, horizon in enumerate(s.horizons):
            sample, poly = self.evaluate_horizon(index, q, dq, horizon)
            samples.append(sample)
            if index < s.timed_configs and poly.status == Status.OK:
                timings.extend(self.plane_timings(index, q, dq, h_index, horizon, poly))
        return samples, timings


# ---------------------------------------------------------------------------- the pool
_WORKER = None


def _init_worker(factory: Callable, settings) -> None:
    global _WORKER
    _WORKER = factory(settings)


def _run_index(index: int) -> tuple[int, object]:
    assert _WORKER is not None, "worker not initialised"
    return index, _WORKER.evaluate(index)


class ChunkMapper(Protocol):
    """Runs ``task(chunk)`` (-> ``[(index, result), ...]``) for every chunk elsewhere, calling
    ``on_chunk(pairs)`` as each chunk finishes; ``workers``: how many run at once."""

    workers: int

    def __call__(self, task: Callable[[list[int]], list], chunks: list[list[int]],
                 on_chunk: Callable[[list], None]) -> None: ...


_EVALUATORS: dict[tuple[str, str], object] = {}  # (factory, settings) -> evaluator, per process


def evaluate_chunk(factory: Callable, settings,
                   indices: Sequence[int]) -> list[tuple[int, object]]:
    """``[(i, evaluator.evaluate(i)) for i in indices]`` with this process's evaluator of
    ``(factory, settings)`` (built on its first chunk)."""
    key = (f"{factory.__module__}.{factory.__qualname__}", repr(settings))
    if key not in _EVALUATORS:
        _EVALUATORS.clear()
        _EVALUATORS[key] = factory(settings)
    evaluator = _EVALUATORS[key]
    return [(int(i), evaluator.evaluate(int(i))) for i in indices]  # type: ignore[attr-defined]


def configuration_chunks(total: int, parts: int,
                         order: Sequence[int] | None = None) -> list[list[int]]:
    """``order`` (default ``range(total)``) cut into at most ``parts`` runs of consecutive
    entries of near-equal size."""
    seq = list(range(total)) if order is None else [int(i) for i in order]
    parts = max(1, min(int(parts), len(seq)))
    bounds = np.linspace(0, len(seq), parts + 1).round().astype(int)
    return [seq[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def map_configurations(factory: Callable, settings, total: int, workers: int,
                       progress: Callable[[int, int], None] | None = None,
                       mapper: ChunkMapper | None = None,
                       order: Sequence[int] | None = None) -> dict[int, object]:
    """{i: factory(settings).evaluate(i)} for i < total: in this process when ``workers`` is 1,
    else over a spawn pool (each worker builds its evaluator once, in its initializer), or as
    chunk tasks of ``mapper`` (4 chunks per worker); ``progress(done, total)`` after each
    index. ``order``: the order the indices are handed out in (default ascending; e.g. the
    longest first, so that no long one starts last while the other workers idle). The result
    does not depend on it, nor on the worker count: each index is evaluated on its own."""
    seq = list(range(total)) if order is None else [int(i) for i in order]
    if sorted(seq) != list(range(total)):
        raise ValueError(f"order must be a permutation of range({total})")
    results: dict[int, object] = {}
    if mapper is not None:
        def on_chunk(pairs: list) -> None:
            for index, result in pairs:
                results[index] = result
                if progress:
                    progress(len(results), total)

        mapper(functools.partial(evaluate_chunk, factory, settings),
               configuration_chunks(total, 4 * mapper.workers, seq), on_chunk)
        return results
    if workers == 1:
        evaluator = factory(settings)
        for index in seq:
            results[index] = evaluator.evaluate(index)
            if progress:
                progress(len(results), total)
        return results
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(workers, initializer=_init_worker, initargs=(factory, settings)) as pool:
        for index, result in pool.imap_unordered(_run_index, seq):
            results[index] = result
            if progress:
                progress(len(results), total)
    return results


def run_evaluation(settings: EvaluationSettings,
                   progress: Callable[[int, int], None] | None = None,
                   mapper: ChunkMapper | None = None) -> EvaluationResult:
    """Evaluate ``settings.configs`` configurations; ``progress(done, total)`` after each one;
    on ``mapper``'s workers when given (``map_configurations``)."""
    t0 = time.perf_counter()
    workers = mapper.workers if mapper is not None else settings.worker_count
    results = map_configurations(ConfigurationEvaluator, settings, settings.configs, workers,
                                 progress, mapper)
    samples = [s for i in sorted(results) for s in results[i][0]]
    timings = [t for i in sorted(results) for t in results[i][1]]
    return EvaluationResult(settings=settings, samples=samples, plane_timings=timings,
                            wall_time_s=time.perf_counter() - t0, workers=workers)


def accuracy_records(result: EvaluationResult) -> list[dict]:
    """The samples without their timings: identical for a seed whatever the worker count."""
    drop = {"polytope_ms", "cube_ms", "simulation_s", "metrics_s"}
    return [{k: v for k, v in s.to_dict().items() if k not in drop} for s in result.samples]


def horizons_from_text(text: str) -> tuple[float, ...]:
    """"0.05,0.15" -> (0.05, 0.15); EvaluationError on anything else."""
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise EvaluationError(f"horizons must be comma-separated numbers, got {text!r}") from exc
    if not values:
        raise EvaluationError("at least one horizon is needed")
    return values


def counts_from_text(text: str) -> tuple[int, ...]:
    """"0,10,100" -> (0, 10, 100); "" or "none" -> ()."""
    if text.strip().lower() in ("", "none"):
        return ()
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise EvaluationError(
            f"plane counts must be comma-separated integers, got {text!r}"
        ) from exc


def settings_summary(settings: EvaluationSettings) -> Sequence[str]:
    """Human-readable lines describing a run (for the CLI)."""
    return (
        f"{settings.configs} configurations x {len(settings.horizons)} horizons "
        f"{list(settings.horizons)} s, seed {settings.seed}, dt {settings.dt} s, "
        f"limits {settings.limits}, tolerance {settings.tolerance} m",
        f"plane sweep {list(settings.plane_counts)} on {settings.timed_configs} configurations, "
        f"{settings.worker_count} worker(s)",
    )
