"""The Dask worker plugin of app/cluster.py ``open_cluster(spec, preload)``: every worker imports
the given modules as it joins the cluster (also a worker that joins or restarts later), so no
task pays the package's imports. An entry ``"module:function"`` imports the module and calls
``function()`` (a warm-up: caches every task would otherwise fill on its worker first). Its own
module: importing it imports ``distributed``, which only a cluster run needs."""
from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin


class Preload(WorkerPlugin):
    """Imports ``modules`` (and calls their ``module:function`` entries) on each worker at its
    ``setup``."""

    idempotent = True  # the same modules registered again (a second session) is a no-op

    def __init__(self, modules: Sequence[str]) -> None:
        self.modules = tuple(modules)
        self.name = "reachable-space-preload:" + ",".join(self.modules)

    def setup(self, worker: Any) -> None:
        for entry in self.modules:
            module, _, function = entry.partition(":")
            imported = importlib.import_module(module)
            if function:
                getattr(imported, function)()
