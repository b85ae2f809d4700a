"""`evaluate --truth`: the models of the reachable space against the ground truth of one semantics.

For each random configuration (q, dq) (``evaluation.evaluate.sample_state``) and each horizon t_h:

1. the linear polytope P_x (also the LP starts of the truth) and every other requested model
   (``ReachableSpaceOptions(model=...)``; ``cube`` is ``compute_cube``, eq. 24), timed;
2. the ground truth of the semantics (``evaluation.truth``);
3. per model, the truth metrics (``evaluation.metrics.truth_metrics``: coverage with a 1 mm
   slack, volume_ratio, hausdorff_out_mm, hausdorff_in_mm) and m1-m3 unchanged (eq. 20-22 against
   the clamp simulation of the model's own vertex torques; the cube, which has none, against
   those of P_x as in ``evaluate``).

Determinism: configuration i (``configs`` of them from ``first_config``: a run in chunks
reaches the same samples) uses ``sample_state(seed, i)`` and truth seed [seed, i, j], j the
horizon's index in TRUTH_HORIZONS (``truth_seed``: a subset of those horizons gives the same
truths as the full list); every polytope is computed cold without a time budget, so the
metrics do not depend on the number of workers (the timings do).

Parallelism: the unit of work is one (configuration, horizon) task (``TruthRunSettings.tasks``),
handed to a spawn process pool (or ``evaluate --scheduler``'s Dask cluster) longest horizon
first: the truth's cost grows about as t_h^1.5, so the 1.0 s tasks start first and the short
ones fill the gaps at the end (``task_order``); by default one worker per CPU.

Truth cache (``truth_cache``): a truth is stored under a key of everything that defines it: the
state, the horizon, the semantics, the truth seed, every ``TruthSettings`` field and the
semantics' ``TRUTH_VERSION`` (bumped when the search changes what it finds), so a rerun reuses
identical truths and recomputes only the missing ones; any settings change gives other keys.

Refined truths (``refine_rounds`` R > 0, ``evaluate --truth-rounds R``): each truth (cached or
computed as above, and kept under its own key) continued by up to R more refinement rounds
(``TruthSolver.refine``), stopping after a round that adds less than ``refine_stop_mm`` to every
support value; the models are judged against the refined truth, stored under the truth's key
plus R and the stop (``truth_cache_path``'s ``refine``), so the plain entries keep their meaning
and a rerun reuses both. Each sample also carries the metrics against the plain truth
(``unrefined_coverage``, ``unrefined_volume_ratio``, ``unrefined_hausdorff_out_mm``,
``unrefined_hausdorff_in_mm``; each truth row ``unrefined_volume`` and
``unrefined_last_round_gain_mm``): the same polytopes judged both ways in one run.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reachable_space_ros.core.polytope import Polytope
from reachable_space_ros.core.reachable_space import (
    KNOWN_MODELS,
    MODELS,
    OptionsError,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    check_model,
    check_nonlinear_preset,
)
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import HeldTorques
from reachable_space_ros.core.simulation import SimulationError, TorqueSimulator, steps_for
from reachable_space_ros.evaluation.evaluate import (
    ChunkMapper,
    EvaluationError,
    map_configurations,
    sample_state,
)
from reachable_space_ros.evaluation.metrics import (
    COVERAGE_SLACK,
    inside,
    set_metrics,
    simulated_points,
    truth_metrics,
)
from reachable_space_ros.evaluation.truth import (
    DEFAULT_SEMANTICS,
    SEMANTICS,
    GroundTruth,
    TruthError,
    TruthSettings,
    TruthSolver,
)

#: The horizons of the truth evaluation (s) and the README table.
TRUTH_HORIZONS: tuple[float, ...] = (0.05, 0.15, 0.25, 0.5, 1.0)
#: The baseline besides the models of core.reachable_space.MODELS.
CUBE = "cube"
#: The version of the truth search per semantics, part of the truth cache's key (bump a
#: semantics' version when a change of evaluation/truth.py changes the truths it finds for it).
#: any 2: the refinement rounds also optimise the neighbour's profile segment by segment
#: (before, only its mean torque as the start: session 7, docs/EVALUATION.md).
#: any 3: a profile's limit rows are each segment's smallest margins and its segment-by-segment
#: solves run up to truth.PROFILE_MAXITER iterations (session 9: the v2 search could not leave
#: the constant-torque optimum; 5x the volume at 0.25 s).
TRUTH_VERSION: dict[str, int] = {"admissible": 1, "clamp": 1, "any": 3}


def truth_seed(seed: int, index: int, horizon: float, horizons=TRUTH_HORIZONS) -> int:
    """The truth seed of configuration ``index`` at ``horizon``: from [seed, index, j], j the
    horizon's place in TRUTH_HORIZONS (else in ``horizons``), so a run over a subset of the
    standard horizons (``--horizons 0.5``) computes, and finds cached, the very truths of a
    full run."""
    std = [j for j, h in enumerate(TRUTH_HORIZONS) if math.isclose(h, horizon)]
    j = std[0] if std else [float(h) for h in horizons].index(float(horizon))
    return int(np.random.SeedSequence([int(seed), int(index), j]).generate_state(1)[0])


def truth_cache_path(cache_dir, q, dq, horizon: float, semantics: str, seed: int,
                     settings: TruthSettings, refine: tuple[int, float] | None = None) -> Path:
    """The truth cache's file of one truth: the key hashes everything that defines it (the
    state, the horizon, the semantics, the truth seed, every TruthSettings field and
    the semantics' TRUTH_VERSION). ``refine`` (R, stop_mm) with R > 0: the file of that truth
    refined by up to R more rounds stopping below stop_mm (``TruthRunSettings.refine_rounds``),
    the same key plus both."""
    key = hashlib.sha1(json.dumps(
        [TRUTH_VERSION[semantics], np.asarray(q).tolist(), np.asarray(dq).tolist(), horizon,
         semantics, seed, dataclasses.asdict(settings)]).encode()).hexdigest()[:20]
    if refine is not None and int(refine[0]) > 0:
        key += f"-refined-r{int(refine[0])}-stop{float(refine[1])!r}mm"
    return Path(cache_dir) / f"truth-{semantics}-{key}.npz"


def known_models() -> tuple[str, ...]:
    """Every model this version computes, plus the cube (the default of --models)."""
    return tuple(KNOWN_MODELS) + (CUBE,)


def check_models(models) -> tuple[str, ...]:
    """The model names, each implemented (EvaluationError naming the valid ones otherwise)."""
    out = []
    for m in models:
        if m != CUBE:
            try:
                check_model(m)
            except OptionsError as exc:
                raise EvaluationError(f"{exc} (or {CUBE!r})") from exc
        if m in out:
            raise EvaluationError(f"model {m!r} given twice")
        out.append(m)
    if not out:
        raise EvaluationError("at least one model is needed")
    return tuple(out)


@dataclass(frozen=True)
class TruthRunSettings:
    """Everything that defines a truth evaluation (written into its results)."""

    semantics: str = DEFAULT_SEMANTICS
    models: tuple[str, ...] = field(default_factory=known_models)
    configs: int = 100
    first_config: int = 0    # configurations first_config .. first_config + configs - 1
    horizons: tuple[float, ...] = TRUTH_HORIZONS
    seed: int = 0
    velocity_scale: float = 0.0
    tolerance: float = 1e-3
    slack: float = COVERAGE_SLACK
    workers: int = 0
    truth: TruthSettings = field(default_factory=TruthSettings)
    truth_cache: str | None = None   # directory of computed truths (reused when identical)
    nonlinear_preset: str = "default"   # the settings of model nonlinear (NONLINEAR_PRESETS)
    refine_rounds: int = 0     # more refinement rounds of every truth (TruthSolver.refine)
    refine_stop_mm: float = 1.0   # ... until one adds less than this to every support value

    def __post_init__(self) -> None:
        if self.semantics not in SEMANTICS:
            raise EvaluationError(f"semantics must be one of {SEMANTICS}, got {self.semantics!r}")
        object.__setattr__(self, "models", check_models(self.models))
        if int(self.configs) < 1:
            raise EvaluationError(f"configs must be >= 1, got {self.configs}")
        if int(self.first_config) < 0:
            raise EvaluationError(f"first_config must be >= 0, got {self.first_config}")
        horizons = tuple(float(h) for h in self.horizons)
        if not horizons or len(set(horizons)) != len(horizons):
            raise EvaluationError("horizons must be given and distinct")
        for h in horizons:
            try:
                steps_for(h, self.truth.dt)
            except SimulationError as exc:
                raise EvaluationError(str(exc)) from exc
        object.__setattr__(self, "horizons", horizons)
        if not (math.isfinite(self.velocity_scale) and 0.0 <= self.velocity_scale <= 1.0):
            raise EvaluationError(f"velocity_scale must be in [0, 1], got {self.velocity_scale}")
        if not (math.isfinite(self.slack) and self.slack >= 0):
            raise EvaluationError(f"slack must be >= 0, got {self.slack}")
        if int(self.workers) < 0:
            raise EvaluationError("workers must be >= 0")
        if int(self.refine_rounds) < 0:
            raise EvaluationError(f"refine_rounds must be >= 0, got {self.refine_rounds}")
        if not (math.isfinite(self.refine_stop_mm) and self.refine_stop_mm > 0):
            raise EvaluationError(f"refine_stop_mm must be a positive number of mm, got "
                                  f"{self.refine_stop_mm}")
        try:
            check_nonlinear_preset(self.nonlinear_preset)
        except OptionsError as exc:
            raise EvaluationError(str(exc)) from exc

    @property
    def tasks(self) -> int:
        """The number of (configuration, horizon) tasks; task t is configuration
        first_config + t // len(horizons) at horizon index t % len(horizons)."""
        return int(self.configs) * len(self.horizons)

    @property
    def worker_count(self) -> int:
        wanted = self.workers or (os.cpu_count() or 1)
        return max(1, min(int(wanted), self.tasks))

    def task_order(self) -> list[int]:
        """The tasks, longest first: by horizon descending, then by configuration."""
        H = len(self.horizons)
        return sorted(range(self.tasks), key=lambda t: (-self.horizons[t % H], t))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["models"], d["horizons"] = list(self.models), list(self.horizons)
        d["robot"] = "Franka Emika Panda (example-robot-data), tip panda_hand_tcp"
        return d


def _num(value) -> float | None:
    return None if value is None or not math.isfinite(float(value)) else float(value)


class TruthConfigurationEvaluator:
    """One (configuration, horizon) task: truth and models (one instance per process)."""

    def __init__(self, settings: TruthRunSettings, robot: RobotModel | None = None) -> None:
        t0 = time.perf_counter()
        self.settings = settings
        self.robot = robot or RobotModel.panda()
        self.options = ReachableSpaceOptions(tolerance=settings.tolerance, warm_start=False,
                                             time_limit=None,
                                             nonlinear_preset=settings.nonlinear_preset)
        self.computer = ReachableSpaceComputer(self.robot, self.options)
        self.solver = TruthSolver(self.robot, settings.truth)
        self.held = HeldTorques(TorqueSimulator(self.robot, settings.truth.dt, "clamp"))
        # one-off set-up costs out of the timings, at the shortest horizon: a warm-up at a run's
        # only horizon 0.5 s was a whole nonlinear polytope per worker (~8 CPU-s); every
        # polytope is computed cold (warm_start=False), so the results do not depend on it
        warm = self.options.replace(horizon=min(settings.horizons + TRUTH_HORIZONS[:1]))
        for m in settings.models:
            self._model(m, self.robot.neutral(), np.zeros(self.robot.n), warm)
        self.setup_s = time.perf_counter() - t0
        self.cached = False        # whether the last _truth came from truth_cache
        self.plain: GroundTruth | None = None   # with refine_rounds: the last truth unrefined

    def _model(self, model: str, q, dq, opts: ReachableSpaceOptions) -> Polytope:
        if model == CUBE:
            return self.computer.compute_cube(q, dq, options=opts)
        return self.computer.compute(q, dq, options=opts.replace(model=model))

    def _m123(self, poly: Polytope, q, dq, horizon: float,
              fallback: tuple[np.ndarray, float | None] | None
              ) -> tuple[dict | None, tuple[np.ndarray, float | None] | None]:
        """m1-m3 of ``poly`` against the clamp simulation of its vertex torques (or against
        ``fallback``'s X when it has none): (metrics dict, (X, Vol(CH(X)) or None when not
        computed))."""
        X, vol_r2 = fallback if fallback is not None else (None, None)
        if poly.torques.shape[0] and poly.torques.shape[0] == poly.vertices.shape[0]:
            try:
                X = simulated_points(self.held.positions_batch(q, dq, poly.torques, horizon))
                vol_r2 = None
            except SimulationError:
                X, vol_r2 = fallback if fallback is not None else (None, None)
        if X is None or not poly.ok:
            return None, None if X is None else (X, vol_r2)
        sm = set_metrics(X, inside(poly, X, 1e-6), poly.volume, vol_r2)
        return {"m1": sm.m1, "m2": sm.m2, "m3": sm.m3}, (X, sm.volume_r2)

    def _truth(self, q, dq, horizon: float, linear: Polytope, seed: int) -> GroundTruth:
        """The ground truth, from ``truth_cache`` when it holds the same one (same state,
        horizon, semantics, truth settings and seed), else computed (and stored there); with
        ``refine_rounds`` the refined one, likewise (from the plain one, likewise)."""
        s = self.settings
        self.plain = self._plain_truth(q, dq, horizon, linear, seed)
        if not s.refine_rounds:
            return self.plain
        plain_cached = self.cached
        path = None
        if s.truth_cache:
            path = truth_cache_path(s.truth_cache, q, dq, horizon, s.semantics, seed, s.truth,
                                    (s.refine_rounds, s.refine_stop_mm))
            kept = self._cached(path)
            if kept is not None:
                return kept
        truth = self.solver.refine(self.plain, q, dq, s.refine_rounds, s.refine_stop_mm)
        self.cached = plain_cached and truth is self.plain     # (a converged one: as it was)
        if path is not None:
            truth.save(path)
        return truth

    def _cached(self, path: Path) -> GroundTruth | None:
        """The truth stored at ``path`` (setting ``cached``), None when missing or unreadable."""
        if not path.is_file():
            return None
        try:
            truth = GroundTruth.load(path)
        except TruthError:
            return None
        self.cached = True
        return truth

    def _plain_truth(self, q, dq, horizon: float, linear: Polytope, seed: int) -> GroundTruth:
        s = self.settings
        path = None
        self.cached = False
        if s.truth_cache:
            path = truth_cache_path(s.truth_cache, q, dq, horizon, s.semantics, seed, s.truth)
            kept = self._cached(path)
            if kept is not None:
                return kept
        truth = self.solver.solve(q, dq, horizon, s.semantics, linear=linear, seed=seed)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            truth.save(path)
        return truth

    def evaluate_horizon(self, index: int, q, dq, horizon: float) -> tuple[list[dict], dict]:
        s = self.settings
        opts = self.options.replace(horizon=horizon)
        polys = {m: self._model(m, q, dq, opts) for m in s.models}
        linear = polys.get("linear") or self._model("linear", q, dq, opts)
        truth = self._truth(q, dq, horizon, linear,
                            truth_seed(s.seed, index, horizon, s.horizons))
        truth_row = {"config": index, "horizon": horizon, **truth.summary(),
                     "truth_cached": self.cached}
        plain = self.plain if s.refine_rounds else None
        if plain is not None:
            truth_row.update(unrefined_volume=plain.volume,
                             unrefined_last_round_gain_mm=plain.last_round_gain_mm)
        rows = []
        # P_x's m1-m3 once: its X (and Vol(CH(X))) is also the fallback of a set without torques
        m123_lin, X_lin = self._m123(linear, q, dq, horizon, None)
        for m, poly in polys.items():
            row: dict = {"config": index, "horizon": horizon, "semantics": s.semantics,
                         "model": m, "status": poly.status.name, "reason": poly.status_message,
                         "compute_ms": _num(poly.compute_ms), "volume": _num(poly.volume),
                         "n_vertices": int(poly.vertices.shape[0]),
                         "truth_status": truth.status, "truth_volume": truth.volume}
            m123 = (m123_lin if poly is linear
                    else self._m123(poly, q, dq, horizon, X_lin)[0])
            row.update(m123 or {"m1": None, "m2": None, "m3": None})
            if truth.ok:
                tm = truth_metrics(poly if poly.ok else None, truth.points, truth.hull, s.slack)
                row.update(coverage=tm.coverage, volume_ratio=tm.volume_ratio,
                           hausdorff_out_mm=tm.hausdorff_out_mm,
                           hausdorff_in_mm=tm.hausdorff_in_mm, metrics_reason=tm.reason)
                if plain is not None and plain.ok:   # the same polytope, the plain truth
                    tu = truth_metrics(poly if poly.ok else None, plain.points, plain.hull,
                                       s.slack)
                    row.update(unrefined_coverage=tu.coverage,
                               unrefined_volume_ratio=tu.volume_ratio,
                               unrefined_hausdorff_out_mm=tu.hausdorff_out_mm,
                               unrefined_hausdorff_in_mm=tu.hausdorff_in_mm)
            else:
                row.update(coverage=None, volume_ratio=None, hausdorff_out_mm=None,
                           hausdorff_in_mm=None, metrics_reason=f"truth {truth.status}: "
                                                                f"{truth.reason}")
            rows.append(row)
        return rows, truth_row

    def evaluate(self, task: int) -> tuple[list[dict], dict]:
        """Task ``task`` (``TruthRunSettings.tasks``): (its model rows, its truth row)."""
        s = self.settings
        start, t0, c0 = time.time(), time.perf_counter(), time.process_time()
        index, h_index = divmod(int(task), len(s.horizons))
        index += int(s.first_config)
        q, dq = sample_state(self.robot, s.seed, index, s.velocity_scale)
        rows, truth_row = self.evaluate_horizon(index, q, dq, s.horizons[h_index])
        for row in rows:
            row["q"], row["dq"] = q.tolist(), dq.tolist()
        # where the run's wall time goes (benchmarks/bench_truth.py --eval-dir): the whole
        # task (truth, models, metrics) and its worker, whose set-up time is worker_setup_s
        truth_row.update(task_wall_s=time.perf_counter() - t0,
                         task_cpu_s=time.process_time() - c0, task_start=start,
                         worker=os.getpid(), worker_setup_s=self.setup_s)
        return rows, truth_row


@dataclass
class TruthRunResult:
    settings: TruthRunSettings
    samples: list[dict]      # one per configuration, horizon and model
    truths: list[dict]       # one per configuration and horizon (GroundTruth.summary)
    wall_time_s: float
    workers: int
    started: float = 0.0     # time.time() at the start (the tasks' task_start are on its clock)

    def summary(self) -> dict:
        return truth_summary(self.settings.semantics, self.settings.models,
                             self.settings.horizons, self.samples)

    def to_dict(self) -> dict:
        return {"settings": self.settings.to_dict(), "workers": self.workers,
                "wall_time_s": self.wall_time_s, "started": self.started,
                "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                            "python": platform.python_version()},
                "summary": self.summary(), "truths": self.truths, "samples": self.samples}


def truth_summary(semantics: str, models, horizons, samples: list[dict]) -> dict:
    """truth_summary.json: per model and t_h (key str(float)) the mean coverage, the medians of
    volume_ratio, hausdorff_out_mm, hausdorff_in_mm and compute_ms, and the count n of samples
    whose truth is OK (None where no value is defined)."""
    def med(vals):
        v = [x for x in vals if x is not None and math.isfinite(x)]
        return float(np.median(v)) if v else None

    out: dict = {"semantics": semantics, "models": {}}
    for m in models:
        per: dict = {}
        for h in horizons:
            rows = [r for r in samples if r["model"] == m and math.isclose(r["horizon"], h)
                    and r["truth_status"] == "OK"]
            cov = [r["coverage"] for r in rows if r["coverage"] is not None]
            per[str(float(h))] = {
                "coverage": float(np.mean(cov)) if cov else None,
                "volume_ratio": med(r["volume_ratio"] for r in rows),
                "hausdorff_out_mm": med(r["hausdorff_out_mm"] for r in rows),
                "hausdorff_in_mm": med(r["hausdorff_in_mm"] for r in rows),
                "compute_ms": med(r["compute_ms"] for r in rows),
                "n": len(rows)}
        out["models"][m] = per
    return out


def run_truth_evaluation(settings: TruthRunSettings,
                         progress: Callable[[int, int], None] | None = None,
                         mapper: ChunkMapper | None = None) -> TruthRunResult:
    """Evaluate the ``settings.tasks`` (configuration, horizon) tasks, longest first;
    ``progress(done, total)`` after each; on ``mapper``'s workers when given
    (evaluation/evaluate.py ``map_configurations``). The samples and truths come in
    configuration then horizon order, whatever the worker count."""
    t0, started = time.perf_counter(), time.time()
    workers = mapper.workers if mapper is not None else settings.worker_count
    results = map_configurations(TruthConfigurationEvaluator, settings, settings.tasks,
                                 workers, progress, mapper, order=settings.task_order())
    samples = [r for t in sorted(results) for r in results[t][0]]
    truths = [results[t][1] for t in sorted(results)]
    return TruthRunResult(settings=settings, samples=samples, truths=truths,
                          wall_time_s=time.perf_counter() - t0, workers=workers,
                          started=started)


def models_from_text(text: str) -> tuple[str, ...]:
    """"linear,cube" -> ("linear", "cube") (checked: only implemented models)."""
    return check_models(tuple(m.strip() for m in text.split(",") if m.strip()))


__all__ = ["TRUTH_HORIZONS", "CUBE", "TRUTH_VERSION", "MODELS", "truth_seed", "truth_cache_path",
           "known_models", "check_models",
           "TruthRunSettings",
           "TruthConfigurationEvaluator", "TruthRunResult", "truth_summary",
           "run_truth_evaluation", "models_from_text", "GroundTruth", "TruthError"]
