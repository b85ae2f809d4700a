"""Bad arguments to any `reachable-space` subcommand: one line on stderr, exit code 2."""
from __future__ import annotations

import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "reachable_space_ros.cli.main"]


@pytest.mark.parametrize("args", [
    ["render", "--q", "0", "0", "0", "-1.5", "0", "1.8", "nan", "-o", "x.png"],
    ["simulate", "--seed", "-1"],
    ["demo", "--rate", "0"],
    ["demo", "--duration", "-1"],
    ["polytope", "--q", "1,2"],
    ["polytope", "--horizon", "-0.1"],
    ["replay", "no_such_bag", "out"],
    ["play", "no_such_bag"],
])
def test_bad_arguments_give_one_line_and_exit_2(args, tmp_path) -> None:
    proc = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("reachable-space ")]
    assert len(lines) == 1 and "error:" in lines[0], proc.stderr
