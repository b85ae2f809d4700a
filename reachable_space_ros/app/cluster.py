"""Tasks on a Dask distributed cluster: the offline batch (many bags) and the evaluation chunks.

- ``parse_scheduler(text) -> SchedulerSpec``: ``local`` (a LocalCluster, one worker process per
  core), ``local:N`` (N worker processes), ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (an
  existing cluster's scheduler; TLS certificates from Dask's own settings, docs/BAGS.md).
- ``open_cluster(spec, preload=()) -> ClusterSession`` (a context manager): connects a
  ``distributed.Client``; a local cluster is started on the loopback interface only (scheduler
  and workers on 127.0.0.1, no dashboard), one thread per worker process, with Dask's
  monitoring that only a dashboard reads turned down (``LOCAL_SETTINGS``), and stopped on exit.
  ``preload``: modules every worker imports when it joins (a ``WorkerPlugin``, also on workers
  that join later, e.g. a restarted one), so no task pays the package's imports (seconds, and
  once per worker: with more workers the batch would pay them more often). Failures (an
  unreachable scheduler, a cluster that cannot start) raise ``ClusterError`` with one line.
- ``ClusterSession.run(fn, items, on_done)``: ``fn(item)`` for every item as one task each;
  ``on_done(index, outcome)`` in completion order, the outcome a ``TaskOutcome`` (the value, or
  the error text of a task whose function raised: reported, the others go on). A task whose
  worker is lost is rerun by the scheduler on another worker (Dask's own rescheduling, up to
  ``distributed.scheduler.allowed-failures`` times); a raised error is retried ``retries``
  times. Results are returned by index, so their order never depends on the workers.

Everything a task needs must be importable on the workers (this package installed there) and
every path it reads or writes must be the same on the workers and the client (a shared
filesystem for a remote cluster).
"""
from __future__ import annotations

import logging
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from reachable_space_ros.core.errors import ReachableSpaceError

CONNECT_TIMEOUT_S = 10.0
DEFAULT_RETRIES = 0  # a raised error is the bag's own (deterministic): reported, not retried
_ADDRESS = re.compile(r"^(tcp|tls)://[^\s/:]+:\d+$")
#: Dask settings of a local cluster (its scheduler, nannies and workers; a remote cluster keeps
#: its own). Dask's defaults serve its dashboard, which a local cluster does not start, and wake
#: every worker process ~160 times a second: the statistical profiler samples the task thread's
#: stack every 10 ms (and takes the GIL from it), the event loop's responsiveness check runs
#: every 20 ms in every server, the memory monitor every 100 ms and the system monitor every
#: 500 ms. Measured on the 8-bag batch (benchmarks/bench_batch.py): the workers' threads other
#: than the task's took 1.7-1.9 s of CPU (~13 % of the tasks' 13-15 s), this process (client and
#: scheduler) 1.0-1.6 s; with these settings 0.2-0.4 s and 0.4-0.5 s, and the task threads
#: themselves 5 % less CPU. A lost worker is still noticed at once (its connection closes).
#: The worker processes' glibc malloc (``MALLOC_*`` of the nanny's ``pre-spawn-environ``): Dask
#: sets ``MALLOC_TRIM_THRESHOLD_`` to 64 KiB (memory handed back to the system at once), which
#: also fixes glibc's mmap threshold at 128 KiB: every buffer above it (a bag's 4 MiB MCAP
#: chunks as they grow, their compressed copies, each chunk read back by the count) is a fresh
#: mapping whose every page the kernel zeroes on first touch. With the mmap threshold at
#: ``MALLOC_MMAP_BYTES`` and the heap kept up to ``MALLOC_TRIM_BYTES``, a worker reuses its
#: buffers: 4 bags (rate 20) take ~3,600 page faults instead of ~32,600 (13,500 with glibc's
#: own defaults), i.e. ~115 MB less page zeroing per 4 bags.
MALLOC_MMAP_BYTES = 64 << 20
MALLOC_TRIM_BYTES = 256 << 20
LOCAL_SETTINGS: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": MALLOC_TRIM_BYTES,
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": MALLOC_MMAP_BYTES,
}


class ClusterError(ReachableSpaceError, RuntimeError):
    """A Dask scheduler given by the user cannot be parsed, reached or started."""


@dataclass(frozen=True)
class SchedulerSpec:
    """Where tasks run: ``workers`` local processes (``address`` None) or a scheduler address."""

    address: str | None = None
    workers: int = 0  # local: worker processes (0: one per core)

    @property
    def local(self) -> bool:
        return self.address is None

    def worker_count(self) -> int:
        return max(1, self.workers or (os.cpu_count() or 1))

    def describe(self) -> str:
        if self.local:
            return f"a local Dask cluster of {self.worker_count()} worker process(es)"
        return f"the Dask scheduler at {self.address}"


def parse_scheduler(text: str) -> SchedulerSpec:
    """``local`` | ``local:N`` | ``tcp://HOST:PORT`` | ``tls://HOST:PORT``; ClusterError else."""
    text = text.strip()
    if text == "local":
        return SchedulerSpec()
    if text.startswith("local:"):
        count = text.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise ClusterError(f"--scheduler {text}: local:N needs a worker count N >= 1")
        return SchedulerSpec(workers=int(count))
    if _ADDRESS.match(text):
        return SchedulerSpec(address=text)
    raise ClusterError(f"--scheduler {text!r}: expected local, local:N, tcp://HOST:PORT or "
                       "tls://HOST:PORT")


@dataclass(frozen=True)
class TaskOutcome:
    """What one task gave: its value, or the one-line error of its function."""

    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def _connect_timeout() -> float:
    """Seconds to reach a scheduler: Dask's ``distributed.comm.timeouts.connect`` setting, at
    most CONNECT_TIMEOUT_S."""
    import dask.config
    from dask.utils import parse_timedelta

    configured = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect", None))
    return min(CONNECT_TIMEOUT_S, float(configured or CONNECT_TIMEOUT_S))


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, ReachableSpaceError) else f"{type(exc).__name__}: {text}"


class ClusterSession:
    """A connected Dask client (and the local cluster it started); see the module docstring."""

    def __init__(self, spec: SchedulerSpec, preload: Sequence[str] = ()) -> None:
        self.spec = spec
        self.preload = tuple(preload)
        self._cluster: Any = None
        self.client: Any = None

    def __enter__(self) -> ClusterSession:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a pinned dependency
            raise ClusterError(f"dask[distributed] is not installed: {exc}") from exc
        try:
            if self.spec.local:
                import dask.config

                with dask.config.set(LOCAL_SETTINGS):  # the nannies pass it to their workers
                    self._cluster = LocalCluster(
                        n_workers=self.spec.worker_count(), threads_per_worker=1,
                        processes=True, host="127.0.0.1", scheduler_port=0,
                        dashboard_address=None, silence_logs=logging.CRITICAL)
                self.client = Client(self._cluster, timeout=CONNECT_TIMEOUT_S)
            else:
                self.client = Client(self.spec.address, timeout=_connect_timeout())
            if self.preload:
                from .worker_preload import Preload

                self.client.register_plugin(Preload(self.preload))
        except Exception as exc:
            self.__exit__(None, None, None)
            raise ClusterError(f"cannot use {self.spec.describe()}: {_one_line(exc)}") from exc
        return self

    def __exit__(self, *exc_info: object) -> None:
        for closable in (self.client, self._cluster):
            if closable is not None:
                try:
                    closable.close()
                except Exception:  # already gone (a stopped scheduler): nothing to release
                    pass
        self.client = self._cluster = None

    def worker_count(self) -> int:
        """Workers connected now."""
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any],
            on_done: Callable[[int, TaskOutcome], None] | None = None,
            retries: int = DEFAULT_RETRIES, name: str = "task") -> list[TaskOutcome]:
        """``fn(item)`` for each item, one task each (module docstring); outcomes by index."""
        from distributed import as_completed

        keys = [f"{name}-{i}-{os.getpid()}-{id(items)}" for i in range(len(items))]
        futures = self.client.map(fn, list(items), key=keys, retries=retries, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        outcomes: list[TaskOutcome | None] = [None] * len(items)
        try:
            for future in as_completed(futures):
                i = index[future.key]
                try:
                    outcome = TaskOutcome(value=future.result())
                except Exception as exc:  # the task's own error (or KilledWorker): report it
                    outcome = TaskOutcome(error=_one_line(exc))
                outcomes[i] = outcome
                if on_done is not None:
                    on_done(i, outcome)
        finally:
            for future in futures:
                future.release()
        return [o if o is not None else TaskOutcome(error="no result") for o in outcomes]


def open_cluster(spec: SchedulerSpec, preload: Sequence[str] = ()) -> ClusterSession:
    """A ``ClusterSession`` for ``spec`` (use it with ``with``), its workers importing
    ``preload`` as they join."""
    return ClusterSession(spec, preload)


class ChunkRunner:
    """The session as an evaluation ``ChunkMapper`` (evaluation/evaluate.py): each chunk of
    configurations one task; a failed chunk stops the evaluation with ClusterError (an
    evaluation is only whole)."""

    def __init__(self, session: ClusterSession) -> None:
        self.session = session
        self.workers = max(1, session.worker_count())

    def __call__(self, task: Callable[[list[int]], list], chunks: list[list[int]],
                 on_chunk: Callable[[list], None]) -> None:
        def done(i: int, outcome: TaskOutcome) -> None:
            if not outcome.ok:
                raise ClusterError(f"evaluation chunk {i} (configurations {chunks[i][0]}.."
                                   f"{chunks[i][-1]}) failed: {outcome.error}")
            on_chunk(outcome.value)

        self.session.run(task, chunks, done, name="evaluate")
