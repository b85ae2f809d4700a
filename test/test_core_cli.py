"""`reachable-space polytope` run as a real subprocess."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "reachable_space_ros.cli.main", "polytope", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
    )


def test_json_output_is_a_valid_polytope():
    out = run("--q", "0,0,0,-1.5708,0,1.885,0", "--dq", "0,0.1,0,0,0,0,0", "--horizon", "0.1",
              "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert (
        d["status"] == "OK" and d["frame"] == "panda_hand_tcp" and d["base_frame"] == "panda_link0"
    )
    assert d["horizon"] == 0.1 and d["volume"] > 0 and d["lp_count"] > 0 and d["compute_ms"] > 0
    V, N, o = np.array(d["vertices"]), np.array(d["normals"]), np.array(d["offsets"])
    assert (V @ N.T <= o + 1e-9).all() and np.array(d["triangles"]).max() < len(V)

    # the same state with the guaranteed outer bound: it holds the linear polytope's vertices
    outer = run("--q", "0,0,0,-1.5708,0,1.885,0", "--dq", "0,0.1,0,0,0,0,0", "--horizon", "0.1",
                "--model", "outer", "--json")
    assert outer.returncode == 0, outer.stderr
    o_d = json.loads(outer.stdout)
    assert o_d["status"] == "OK" and o_d["lp_count"] == 0 and o_d["volume"] > d["volume"]
    No, oo = np.array(o_d["normals"]), np.array(o_d["offsets"])
    assert (V @ No.T <= oo + 1e-9).all()

    # model nonlinear with a named preset (--nonlinear-preset)
    nonlin = run("--q", "0,0,0,-1.5708,0,1.885,0", "--horizon", "0.05", "--model", "nonlinear",
                 "--nonlinear-preset", "fast", "--json")
    assert nonlin.returncode == 0, nonlin.stderr
    n_d = json.loads(nonlin.stdout)
    assert n_d["status"] == "OK" and n_d["lp_count"] > 0 and n_d["volume"] > 0


def test_planes_payload_and_text_output():
    free = json.loads(run("--json").stdout)
    z = np.array(free["vertices"])[:, 2]
    cut_z = z.min() + 0.5 * (z.max() - z.min())
    cut = run("--plane", f"0,0,1,{cut_z}", "--payload-mass", "2", "--payload-com", "0,0,0.05",
              "--json")
    d = json.loads(cut.stdout)
    assert d["status"] == "OK" and d["volume"] < free["volume"]
    assert np.array(d["vertices"])[:, 2].max() <= cut_z + 1e-9
    text = run("--frame", "panda_link5", "--tolerance", "0.002")
    assert text.returncode == 0
    for key in ("frame: panda_link5", "base_frame: panda_link0", "horizon:", "vertices (",
                "triangles (", "normals / offsets (", "volume:", "status: OK", "lp_count:",
                "compute_ms:"):
        assert key in text.stdout


def test_configs_file_in_one_process(tmp_path):
    states = [{"q": [0, 0, 0, -1.5, 0, 1.8, 0]},
              {"q": [0.3, -0.2, 0.1, -2.0, 0.1, 1.7, 0.2], "dq": [0.1] * 7},
              {"q": [0, 0, 0, 0.5, 0, 1.8, 0]}]  # joint 4 beyond its limit -> EMPTY
    f = tmp_path / "states.json"
    f.write_text(json.dumps(states))
    out = run("--configs", str(f), "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert [x["status"] for x in d] == ["OK", "OK", "EMPTY"]
    assert "joint position limits" in d[2]["status_message"]


@pytest.mark.parametrize("args, message", [
    (("--q", "1,2,3"), "--q needs 7 values"),
    (("--q", "a,b"), "comma-separated numbers"),
    (("--plane", "0,0,0,1"), "zero normal"),
    (("--plane", "0,0,1"), "--plane needs 4 values"),
    (("--horizon", "0"), "--horizon must be"),
    (("--model", "quadratic"), "unknown model 'quadratic'; valid models: linear"),
    (("--model", "nonlinear", "--nonlinear-preset", "fastest"),
     "unknown nonlinear preset 'fastest'; valid presets: default, accurate, fast"),
    (("--frame", "nope"), "frame 'nope' not in the model"),
    (("--configs", "/nonexistent.json"), "cannot read"),
    (("--urdf", "/nonexistent.urdf"), "URDF file not found"),
    (("--payload-mass", "-1"), "payload mass"),
])
def test_bad_arguments_give_one_line_and_exit_2(args, message):
    out = run(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in out.stderr
