"""The live view's CPU priority: below every process it watches (issue #15).

``lower_priority()`` puts every thread of this process under ``SCHED_IDLE`` (Linux: it runs
only on CPU time no other task wants, and any waking task preempts it), or, where that is not
allowed, at nice 19; it returns what it did, for the view's log. The view calls it once started
(an idle-priority start-up can starve on a busy machine): it covers every thread there is by
then (DDS, the WebSocket server), and threads started later inherit it.
"""
from __future__ import annotations

import os


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]  # no procfs: the calling thread only


def lower_priority() -> str:
    """This process's threads at idle CPU priority; the policy applied, or why none was."""
    tids = _threads()
    try:
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        return "idle (SCHED_IDLE)"
    except (AttributeError, OSError) as exc:  # not Linux, or refused
        idle_error = exc
    try:
        for tid in tids:  # Linux: the nice value is per thread
            os.setpriority(os.PRIO_PROCESS, tid, 19)
        return f"nice 19 (SCHED_IDLE refused: {idle_error})"
    except (AttributeError, OSError) as exc:
        return f"unchanged (SCHED_IDLE refused: {idle_error}; nice 19 refused: {exc})"
