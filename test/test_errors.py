"""One error base: every error class of the package derives from ReachableSpaceError."""
from __future__ import annotations

import importlib
import inspect
import pkgutil

import reachable_space_ros
from reachable_space_ros.core.errors import ReachableSpaceError


def test_every_error_class_has_the_one_base() -> None:
    found, orphans = [], []
    for info in pkgutil.walk_packages(reachable_space_ros.__path__, "reachable_space_ros."):
        if info.name.endswith((".__main__", "._simplex", "._ichm", "._clip")):
            continue
        module = importlib.import_module(info.name)
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__ or not issubclass(cls, Exception):
                continue
            if name.startswith("_"):  # private control flow (e.g. reachable_space._Failure)
                continue
            found.append(name)
            if not issubclass(cls, ReachableSpaceError):
                orphans.append(f"{info.name}.{name}")
    assert len(found) >= 19, found
    assert not orphans, orphans


def test_built_in_bases_kept() -> None:
    from reachable_space_ros.bag.bagio import BagError
    from reachable_space_ros.core.robot_model import ModelError

    assert issubclass(ModelError, ValueError) and issubclass(BagError, RuntimeError)
