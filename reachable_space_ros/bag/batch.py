"""Many bags, one command: every bag replayed as one task on a Dask cluster (app/cluster.py).

``replay_batch(bags, out_dir, session, params, on_done)``: bag ``B`` becomes
``out_dir/B.name`` (the output bag) and ``out_dir/B.name.parquet`` (its state rows), exactly
what ``replay(B, out_dir/B.name, params)`` writes in one process, and the rows of every bag go
to ``out_dir/states.parquet`` in the order the bags were given. A task replays into a hidden
``out_dir/.partial-*/B.name`` and moves it when the bag is complete and verified, so a task rerun
after its worker was lost starts afresh and a half-written bag is never left under the final
name (the batch removes what a lost worker left once every task is done). A bag whose replay
raises (unreadable, no joint states) is reported with its one-line reason and skipped; the
others finish. Results are the same whatever the scheduler and the number of workers: each bag
is replayed from its start by the same code, alone.

Tasks are submitted longest first (by the input bag's size on disk), so the last task to finish
is a short one and the workers end together (longest-processing-time-first scheduling); results
are still reported and returned in the order given. ``PRELOAD``: what a batch's workers import as
they join (``open_cluster(spec, PRELOAD)``), before any bag is timed or replayed, ending with
``warm_worker()``: the modules a replay imports on first use and the message typestore, which the
first bag of every worker would otherwise pay (~0.3 s of CPU; the engine itself is rebuilt per
bag, ~10 ms, so that every bag starts from the same state whatever the worker ran before).
"""
from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from reachable_space_ros.app.cluster import ClusterSession, TaskOutcome

from .bagio import BagError
from .replay import STATE_COLUMNS, ReplaySummary, replay, results_path

STATES_FILE = "states.parquet"  # the batch's rows, every bag
#: the modules every task needs, imported by each worker as it joins (app/cluster.py)
PRELOAD = ("reachable_space_ros.bag.replay", "reachable_space_ros.app.tables", "pyarrow.parquet",
           "reachable_space_ros.bag.batch:warm_worker")


def warm_worker() -> None:
    """What every replay needs and imports or builds on first use (module docstring)."""
    import mcap.stream_reader  # noqa: F401  (bag/verify.py's read-back, imported on first use)

    from reachable_space_ros.ros import inputs, tick_outputs  # noqa: F401

    from .typestore import typestore

    typestore()


@dataclass(frozen=True)
class BagJob:
    """One bag of a batch: where it is, where its outputs go, the params files."""

    bag: str
    output: str
    params: tuple[str, ...] = ()


def run_job(job: BagJob) -> ReplaySummary:
    """Replay one bag (a task: runs on a worker); the summary without its reports' excess."""
    final = Path(job.output)
    scratch = final.parent / f".partial-{final.name}-{uuid.uuid4().hex[:12]}"
    partial = scratch / final.name  # the same name: the same files as a direct replay
    try:
        scratch.mkdir(parents=True)
        summary = replay(job.bag, partial, list(job.params), progress=None)
        if final.exists():  # a rerun of a task whose first worker finished but was lost
            shutil.rmtree(final)
        partial.rename(final)
        results_path(partial).replace(results_path(final))
        return summary
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


@dataclass
class BatchResult:
    """Per bag (in the order given): its summary, or why it was skipped."""

    bags: list[str]
    summaries: dict[int, ReplaySummary] = field(default_factory=dict)
    errors: dict[int, str] = field(default_factory=dict)
    states_file: Path | None = None

    @property
    def states(self) -> int:
        return sum(s.polytopes for s in self.summaries.values())


def plan(bags: Sequence[Path | str], out_dir: Path | str,
         params: Sequence[Path | str] = ()) -> list[BagJob]:
    """The jobs of a batch (absolute paths: the workers may run elsewhere); BagError when two
    bags share a name or an output exists already."""
    out = Path(os.path.abspath(out_dir))
    names = [Path(os.path.abspath(b)).name for b in bags]  # a symbolic link keeps its name
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise BagError(f"bags with the same directory name ({', '.join(twice)}) would write the "
                       "same output; give each batch bag a distinct name")
    jobs = []
    for bag, name in zip(bags, names):
        target = out / name
        for existing in (target, results_path(target)):
            if existing.exists():
                raise BagError(f"{existing} exists already; choose a new --out-dir")
        jobs.append(BagJob(os.path.abspath(bag), str(target),
                           tuple(os.path.abspath(p) for p in params)))
    return jobs


def _size(bag: str) -> int:
    """Bytes of a bag directory's files (0 when unreadable: a broken bag goes last)."""
    try:
        return sum(f.stat().st_size for f in Path(bag).iterdir() if f.is_file())
    except OSError:
        return 0


def longest_first(jobs: Sequence[BagJob]) -> list[int]:
    """Indices of ``jobs`` by decreasing input size (ties in the order given)."""
    sizes = [_size(j.bag) for j in jobs]
    return sorted(range(len(jobs)), key=lambda i: -sizes[i])


def replay_batch(bags: Sequence[Path | str], out_dir: Path | str, session: ClusterSession,
                 params: Sequence[Path | str] = (),
                 on_done: Callable[[int, TaskOutcome], None] | None = None) -> BatchResult:
    """Replay every bag on the session's cluster (module docstring)."""
    from reachable_space_ros.app.tables import write_parquet

    jobs = plan(bags, out_dir, params)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    result = BatchResult([j.bag for j in jobs])
    order = longest_first(jobs)
    done = None if on_done is None else (lambda k, outcome: on_done(order[k], outcome))
    ran = session.run(run_job, [jobs[i] for i in order], done, name="replay")
    outcomes: list[TaskOutcome] = [TaskOutcome()] * len(jobs)
    for k, outcome in enumerate(ran):
        outcomes[order[k]] = outcome
    for i, outcome in enumerate(outcomes):
        if outcome.ok:
            result.summaries[i] = outcome.value
        else:
            result.errors[i] = outcome.error or "failed"
    for job in jobs:  # what a lost worker left half-written
        final = Path(job.output)
        for scratch in final.parent.glob(f".partial-{final.name}-*"):
            shutil.rmtree(scratch, ignore_errors=True)
    columns: dict[str, list] = {c: [] for c in STATE_COLUMNS}
    for i in sorted(result.summaries):
        for c in STATE_COLUMNS:
            columns[c].extend(result.summaries[i].states[c])
    result.states_file = write_parquet(columns, Path(out_dir) / STATES_FILE, STATE_COLUMNS)
    return result
