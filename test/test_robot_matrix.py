"""The robot matrix from the CLI: every arm of core.robot_catalog.ROBOT_MATRIX gives an OK
polytope with only --urdf (plus --tip-frame where its URDF branches); every URDF of
example-robot-data, whatever frame is asked, gives an OK polytope or a one-line error, never a
traceback. The CLI runs in-process (`cli.main.main`, what the console script calls)."""
from __future__ import annotations

import contextlib
import glob
import io
import json
import os

import numpy as np
import pytest

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import ReachableSpaceEngine
from reachable_space_ros.cli.main import main
from reachable_space_ros.core import RobotModel, Status
from reachable_space_ros.core.robot_catalog import (
    EXAMPLE_ROBOT_DATA,
    ROBOT_MATRIX,
    resolve_urdf_path,
)
from reachable_space_ros.core.urdf_source import read_urdf

ROBOTS_DIR = os.path.dirname(os.path.dirname(os.path.dirname(resolve_urdf_path(
    f"{EXAMPLE_ROBOT_DATA}/panda_description/urdf/panda.urdf"))))
ALL_URDFS = sorted(glob.glob(os.path.join(ROBOTS_DIR, "*", "*", "*.urdf")))


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["polytope", *args])
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("entry", ROBOT_MATRIX, ids=[e.label for e in ROBOT_MATRIX])
def test_matrix_arm_gives_an_ok_polytope_from_its_urdf(entry) -> None:
    args = ["--urdf", entry.urdf, "--json"]
    if entry.tip_frame:
        args += ["--tip-frame", entry.tip_frame]
    code, out, err = cli(*args)
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "OK", d["status_message"]
    assert d["volume"] > 0 and d["frame"] == (entry.tip_frame or d["frame"])
    V, N, o = np.array(d["vertices"]), np.array(d["normals"]), np.array(d["offsets"])
    assert (V @ N.T <= o[None] + 1e-9).all()
    if entry.tip_frame is None:  # the default was found alone, and said so
        assert f"end effector: '{d['frame']}'" in err


CONFIGS = [e for e in ROBOT_MATRIX if e.config]


@pytest.mark.parametrize("entry", CONFIGS, ids=[e.config for e in CONFIGS])
def test_robot_config_file_runs_the_engine_on_that_arm(entry, repo_root) -> None:
    config = NodeConfig.from_yaml(repo_root / "config" / f"{entry.config}.yaml")
    engine = ReachableSpaceEngine(config, warm_up=False)
    want = RobotModel.from_urdf(entry.urdf, tip_frame=entry.tip_frame)
    assert engine.robot.joint_names == want.joint_names
    assert engine.robot.tip_frame == (config.end_effector_frame or want.tip_frame)
    q = engine.robot.working_configuration()
    result = engine.compute(q, np.zeros(engine.robot.n), 0)
    assert [p.status for p in result.polytopes] == [Status.OK] * len(result.polytopes)
    assert len(result.polytopes) == 1 + len(config.envelope_links)


def test_branching_urdf_without_a_frame_is_one_line_listing_tips() -> None:
    code, out, err = cli("--urdf", f"{EXAMPLE_ROBOT_DATA}/pr2_description/urdf/pr2.urdf")
    assert code == 2 and not out
    assert err.count("\n") == 1 and "l_gripper_tool_frame (8 joints)" in err
    assert "r_gripper_tool_frame (8 joints)" in err


def names_of(path: str) -> list[str]:
    return [f.name for f in read_urdf(path).model.frames]


def _frame_choices(path: str) -> list[str | None]:
    """Default, the last frame, a duplicated name if any, the root link, an unknown name."""
    try:
        model = read_urdf(path).model
    except ValueError:
        return [None]
    names = [f.name for f in model.frames]
    dup = next((n for n in names if names.count(n) > 1), None)
    return list(dict.fromkeys([None, names[-1], dup, names[min(1, len(names) - 1)],
                               names[-1] + "_x"]))


@pytest.mark.parametrize("path", ALL_URDFS, ids=[os.path.basename(p) for p in ALL_URDFS])
def test_every_urdf_and_frame_ok_or_one_line(path) -> None:
    for frame in _frame_choices(path):
        args = ["--urdf", path, "--json", "--tolerance", "0.005", "--horizon", "0.1"]
        if frame is not None:
            args += ["--tip-frame", frame]
        code, out, err = cli(*args)  # an exception here fails the test: no traceback allowed
        errors = [line for line in err.splitlines() if not line.startswith("note: ")]
        if code == 0:
            d = json.loads(out)
            assert d["status"] in ("OK", "DEGENERATE", "EMPTY"), (frame, d["status_message"])
            if frame is None:  # the polytope of another frame than the tip: the root's, the last
                for other in (names_of(path)[1], names_of(path)[-1]):
                    code, out, err = cli("--urdf", path, "--json", "--frame", other)
                    assert code == 0 and json.loads(out)["status"] in ("OK", "DEGENERATE"), err
        else:
            assert code == 2 and len(errors) == 1 and "error:" in errors[0], (frame, err)
