"""Session-wide test setup.

- Under CI=true a skipped test counts as a failure: a skip there means a broken install.
- Every test session gets its own DDS domain, limited to this host, so concurrent sessions and
  other ROS graphs on the machine never cross-talk. Child processes inherit it.
"""
from __future__ import annotations

import os
import random
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


def _ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if _ci() and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = (
            f"skipped under CI=true (a skip hides a broken install): {report.longrepr}"
        )


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO
