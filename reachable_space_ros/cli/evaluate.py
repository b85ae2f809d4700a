"""`reachable-space evaluate`: how far the polytope can be trusted (paper §3-4, Fig. 8-10).

Random Panda configurations; for each horizon the polytope P_x and the datasheet cube C_x are
compared with the nonlinear simulation of the vertex torques (metrics m1-m3), and the
computation times are measured, also with 10..1000 random environment planes. Writes
results.json, samples.csv, summary.csv, planes.csv and metrics.png, time_horizon.png,
time_planes.png into --out, and prints the summary table.

With --truth the models (--models) are judged against the ground truth of one semantics
(--semantics, docs/EVALUATION.md): truth_summary.json, truth_samples.csv, truth_results.json,
truth_table.md and truth_metrics.png.
"""
from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from reachable_space_ros.cli.errors import CliError
from reachable_space_ros.cli.polytope import add_nonlinear_preset_argument

HELP = "accuracy evaluation of the polytope against the nonlinear simulation (m1-m3, timings)"

_DEFAULT_HORIZONS = "0.05,0.15,0.25,0.5,0.75,1.0,1.5,2.0"
_TRUTH_HORIZONS = "0.05,0.15,0.25,0.5,1.0"
_DEFAULT_PLANES = "0,10,100,500,1000"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", type=int, default=100, help="random configurations (100)")
    parser.add_argument("--horizons", default=None,
                        help=f"comma-separated horizons t_h in s ({_DEFAULT_HORIZONS}; with "
                             f"--truth {_TRUTH_HORIZONS})")
    parser.add_argument("--seed", type=int, default=0, help="random seed (0)")
    parser.add_argument("--out", default="evaluation", help="output directory (./evaluation)")
    parser.add_argument("--workers", "--jobs", dest="workers", type=int, default=0,
                        help="worker processes (0, the default: one per CPU; 1: in this "
                             "process)")
    parser.add_argument("--scheduler", default=None,
                        help="run chunks of configurations as tasks on a Dask cluster instead "
                             "of the process pool: local, local:N (worker processes on "
                             "loopback), or tcp://HOST:PORT / tls://HOST:PORT of a scheduler")
    parser.add_argument("--dt", type=float, default=0.005, help="simulation step in s (0.005)")
    parser.add_argument(
        "--tolerance", type=float, default=1e-3, help="ICHM tolerance in m (0.001)"
    )
    parser.add_argument("--limits", choices=("clamp", "none"), default="clamp",
                        help="simulation joint limits: clamp = hardware limits (default), none")
    parser.add_argument("--velocity-scale", type=float, default=0.0,
                        help="initial dq uniform in scale*[dq_min, dq_max] (0: at rest)")
    parser.add_argument("--inside-tol", type=float, default=1e-6,
                        help="point-in-set tolerance in m (1e-6)")
    parser.add_argument("--planes", default=_DEFAULT_PLANES,
                        help=f"plane counts of the timing sweep ({_DEFAULT_PLANES}; 'none': skip)")
    parser.add_argument("--timing-configs", type=int, default=None,
                        help="configurations that get the plane sweep (default: all)")
    parser.add_argument("--backend", default="native", help="LP backend (native)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    truth = parser.add_argument_group("ground truth (--truth)")
    truth.add_argument("--truth", action="store_true",
                       help="judge the models against the ground truth of --semantics")
    truth.add_argument("--semantics", default="admissible",
                       help="admissible (default), clamp or any (docs/EVALUATION.md)")
    truth.add_argument("--models", default=None,
                       help="comma-separated models (default: every implemented one and cube)")
    truth.add_argument("--first-config", type=int, default=0,
                       help="with --truth: configurations FIRST .. FIRST + --configs - 1 of the "
                            "seed (0; a run in chunks: the same samples and truths)")
    add_nonlinear_preset_argument(truth)
    truth.add_argument("--directions", type=int, default=200,
                       help="support directions of the truth (200)")
    truth.add_argument("--segments", type=int, default=4,
                       help="torque segments K of the 'any' semantics (4)")
    truth.add_argument("--rounds", type=int, default=4,
                       help="at most this many refinement rounds of the truth (4; they stop "
                            "once a round adds < 0.1 mm)")
    truth.add_argument("--truth-rounds", type=int, default=0,
                       help="judge against refined truths: each truth (as without it, cached "
                            "under its own key) continued by up to this many more refinement "
                            "rounds, until one adds < --truth-stop mm (0: the plain truths; "
                            "refined truths are cached under their own keys)")
    truth.add_argument("--truth-stop", type=float, default=1.0,
                       help="with --truth-rounds: stop once a round adds less than this to "
                            "every support value (mm; 1.0)")
    truth.add_argument("--truth-cache", default=None,
                       help="directory keeping computed truths: a rerun (e.g. with other "
                            "--models) reuses the identical ones")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _settings(args: argparse.Namespace):
    from reachable_space_ros.evaluation.evaluate import (
        EvaluationError,
        EvaluationSettings,
        counts_from_text,
        horizons_from_text,
    )

    try:
        return EvaluationSettings(
            configs=args.configs, horizons=horizons_from_text(args.horizons or _DEFAULT_HORIZONS),
            seed=args.seed,
            dt=args.dt, tolerance=args.tolerance, limits=args.limits,
            velocity_scale=args.velocity_scale, inside_tolerance=args.inside_tol,
            plane_counts=counts_from_text(args.planes), timing_configs=args.timing_configs,
            backend=args.backend, workers=args.workers)
    except EvaluationError as exc:
        raise CliError(str(exc)) from exc


def _truth_settings(args: argparse.Namespace):
    from reachable_space_ros.evaluation.evaluate import EvaluationError, horizons_from_text
    from reachable_space_ros.evaluation.truth import TruthError, TruthSettings
    from reachable_space_ros.evaluation.truth_run import (
        TruthRunSettings,
        known_models,
        models_from_text,
    )

    try:
        models = models_from_text(args.models) if args.models is not None else known_models()
        return TruthRunSettings(
            semantics=args.semantics, models=models, configs=args.configs,
            first_config=args.first_config,
            horizons=horizons_from_text(args.horizons or _TRUTH_HORIZONS), seed=args.seed,
            velocity_scale=args.velocity_scale, tolerance=args.tolerance, workers=args.workers,
            truth=TruthSettings(directions=args.directions, segments=args.segments, dt=args.dt,
                                rounds=args.rounds),
            truth_cache=args.truth_cache, nonlinear_preset=args.nonlinear_preset,
            refine_rounds=args.truth_rounds, refine_stop_mm=args.truth_stop)
    except (EvaluationError, TruthError) as exc:
        raise CliError(str(exc)) from exc


def _run_truth(args: argparse.Namespace, out: Path) -> int:
    from reachable_space_ros.app.progress import ProgressBar
    from reachable_space_ros.app.tables import rows_to_columns, write_parquet
    from reachable_space_ros.evaluation.truth_report import (
        CSV_COLUMNS,
        markdown_table,
        write_truth_outputs,
    )
    from reachable_space_ros.evaluation.truth_run import run_truth_evaluation

    settings = _truth_settings(args)
    first = (f" (from {settings.first_config})" if settings.first_config else "")
    refined = (f", truths refined by up to {settings.refine_rounds} rounds (until one adds < "
               f"{settings.refine_stop_mm:g} mm)" if settings.refine_rounds else "")
    print(f"ground truth '{settings.semantics}': {settings.configs} configurations{first} x "
          f"{len(settings.horizons)} horizons {list(settings.horizons)} s, models "
          f"{', '.join(settings.models)}, {settings.truth.directions} directions, seed "
          f"{settings.seed}{refined}, {settings.tasks} tasks (configuration x horizon, longest "
          f"first) on "
          f"{settings.worker_count} worker(s)", file=sys.stderr)
    bar = None if args.quiet else ProgressBar(settings.tasks, "tasks")
    with _mapper(args) as mapper:
        result = run_truth_evaluation(
            settings, progress=(lambda done, total: bar.update()) if bar else None,
            mapper=mapper)
    if bar:
        bar.close()
    data = result.to_dict()
    files = write_truth_outputs(data, out, plots=not args.no_plots)
    files["truth_samples_parquet"] = write_parquet(
        rows_to_columns([{k: r.get(k) for k in CSV_COLUMNS} for r in data["samples"]]),
        out / "truth_samples.parquet")
    print(markdown_table(result.summary()))
    bad = sum(1 for t in result.truths if t["status"] != "OK")
    print(f"\n{len(result.truths)} truths ({bad} not OK), wall time {result.wall_time_s:.1f} s "
          f"with {result.workers} worker(s)")
    for kind, path in files.items():
        print(f"{kind}: {path}")
    return 0


@contextlib.contextmanager
def _mapper(args: argparse.Namespace):
    """The evaluation's chunk mapper on --scheduler's cluster (None without --scheduler); a
    cluster error as one CliError line."""
    if args.scheduler is None:
        yield None
        return
    from reachable_space_ros.app.cluster import (
        ChunkRunner,
        ClusterError,
        open_cluster,
        parse_scheduler,
    )

    try:
        spec = parse_scheduler(args.scheduler)
        print(f"running on {spec.describe()}", file=sys.stderr)
        from reachable_space_ros.evaluation import evaluate

        with open_cluster(spec, (evaluate.__name__,)) as session:  # imported as workers join
            yield ChunkRunner(session)
    except ClusterError as exc:
        raise CliError(str(exc)) from exc


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out} exists and is not a directory")
    if args.truth:
        return _run_truth(args, out)
    settings = _settings(args)
    from reachable_space_ros.core.reachable_space import KNOWN_BACKENDS
    if settings.backend not in KNOWN_BACKENDS:
        raise CliError(f"unknown backend {settings.backend!r}; known: {', '.join(KNOWN_BACKENDS)}")
    from reachable_space_ros.app.progress import ProgressBar
    from reachable_space_ros.app.tables import rows_to_columns, write_parquet
    from reachable_space_ros.evaluation import report
    from reachable_space_ros.evaluation.evaluate import run_evaluation, settings_summary

    for line in settings_summary(settings):
        print(line, file=sys.stderr)
    bar = None if args.quiet else ProgressBar(settings.configs, "configurations")
    with _mapper(args) as mapper:
        result = run_evaluation(settings, progress=(lambda done, total: bar.update()) if bar
                                else None, mapper=mapper)
    if bar:
        bar.close()
    data = result.to_dict()
    files = report.write_outputs(data, out, plots=not args.no_plots)
    files["samples_parquet"] = write_parquet(rows_to_columns(report.sample_rows(data)),
                                             out / "samples.parquet")
    print(report.markdown_table(report.summarize(data)))
    excluded = sum(1 for s in result.samples if s.status != "OK")
    print(f"\n{len(result.samples)} samples ({excluded} without metrics), wall time "
          f"{result.wall_time_s:.1f} s with {result.workers} worker(s)")
    for kind, path in files.items():
        print(f"{kind}: {path}")
    return 0
