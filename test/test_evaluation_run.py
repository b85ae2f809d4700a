"""The evaluation run: determinism over worker counts, plane generation, the CLI end to end."""
from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reachable_space_ros.app.progress import ProgressBar
from reachable_space_ros.core.polytope import Status
from reachable_space_ros.core.simulation import steps_for
from reachable_space_ros.evaluation.evaluate import (
    ConfigurationEvaluator,
    EvaluationError,
    EvaluationSettings,
    accuracy_records,
    random_planes,
    run_evaluation,
    sample_state,
)

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(configs=3, horizons=(0.05, 0.25), plane_counts=(0, 10), seed=7)


def test_results_do_not_depend_on_the_worker_count():
    one = run_evaluation(EvaluationSettings(workers=1, **SMALL))
    two = run_evaluation(EvaluationSettings(workers=2, **SMALL))
    assert two.workers == 2
    assert accuracy_records(one) == accuracy_records(two)
    assert [(t.config, t.horizon, t.planes, t.n_vertices) for t in one.plane_timings] == \
        [(t.config, t.horizon, t.planes, t.n_vertices) for t in two.plane_timings]
    other = run_evaluation(EvaluationSettings(workers=1, **dict(SMALL, seed=8)))
    assert accuracy_records(other) != accuracy_records(one)


def test_configurations_are_seeded_per_index():
    ev = ConfigurationEvaluator(EvaluationSettings(configs=1, horizons=(0.05,), plane_counts=(),
                                                   workers=1))
    q5, dq5 = sample_state(ev.robot, 3, 5)
    assert np.array_equal(q5, sample_state(ev.robot, 3, 5)[0]) and not dq5.any()
    assert not np.array_equal(q5, sample_state(ev.robot, 3, 6)[0])
    lim = ev.robot.limits
    assert np.all(q5 >= lim.q_min) and np.all(q5 <= lim.q_max)
    _, dq = sample_state(ev.robot, 3, 5, velocity_scale=0.5)
    assert dq.any() and np.all(np.abs(dq) <= 0.5 * lim.dq_max)


def test_random_planes_cut_the_polytope_and_keep_its_centre():
    ev = ConfigurationEvaluator(EvaluationSettings(configs=1, horizons=(0.15,), plane_counts=(),
                                                   workers=1))
    q, dq = sample_state(ev.robot, 0, 0)
    _, poly = ev.evaluate_horizon(0, q, dq, 0.15)
    planes = random_planes(np.random.default_rng(1), poly, 50)
    support = (poly.vertices @ planes.A.T).max(axis=0)
    assert np.all(support > planes.b)                                    # each plane cuts P_x
    assert np.all(planes.A @ poly.vertices.mean(axis=0) < planes.b)      # the centre stays
    cut = ev.computer.compute(q, dq, options=ev.options.replace(horizon=0.15, planes=planes))
    assert cut.status == Status.OK and 0 < cut.volume < poly.volume


def test_bad_settings_are_rejected():
    with pytest.raises(EvaluationError, match="whole number"):
        EvaluationSettings(horizons=(0.0123,))
    with pytest.raises(EvaluationError):
        EvaluationSettings(configs=0)
    with pytest.raises(EvaluationError):
        EvaluationSettings(limits="soft")
    with pytest.raises(EvaluationError):
        EvaluationSettings(plane_counts=(10, 10))


def test_progress_bar_on_a_pipe_prints_short_lines():
    out = io.StringIO()
    bar = ProgressBar(20, "configurations", stream=out)
    for _ in range(20):
        bar.update()
    bar.close()
    lines = out.getvalue().splitlines()
    assert 2 <= len(lines) <= 11
    assert lines[-1].startswith("evaluate [" + "#" * 30 + "] 20/20 configurations")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    # as the `reachable-space` console script does (python -m would load cli.main twice)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    entry = "import sys; from reachable_space_ros.cli.main import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", entry, "evaluate", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_cli_reduced_evaluation_writes_consistent_outputs(tmp_path):
    out = tmp_path / "eval"
    proc = _cli("--configs", "3", "--horizons", "0.05,0.25", "--planes", "0,10", "--seed", "2",
                "--workers", "2", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "3/3 configurations" in proc.stderr          # the progress bar
    assert "| 0.05 |" in proc.stdout and "| 0.25 |" in proc.stdout
    data = json.loads((out / "results.json").read_text())
    assert data["settings"]["horizons"] == [0.05, 0.25] and data["workers"] == 2
    assert len(data["samples"]) == 6
    for s in data["samples"]:
        assert s["status"] == "OK", s["reason"]
        steps = steps_for(s["horizon"], 0.005)
        for name in ("polytope", "cube"):
            m = s[name]
            assert m["n_points"] == steps * s["n_vertices"]
            assert 0.0 <= m["m1"] <= 1.0 and 0.0 <= m["m2"] <= 1.0 + 1e-9 and m["m3"] > 0.0
            assert math.isclose(m["m1"], m["n_inside"] / m["n_points"])
            assert math.isclose(m["m3"], m["volume"] / m["volume_r2"])
    # CSV files agree with the JSON
    rows = list(csv.DictReader((out / "samples.csv").open()))
    assert len(rows) == 6
    assert [float(r["polytope_m1"]) for r in rows] == [
        s["polytope"]["m1"] for s in data["samples"]
    ]
    summary = list(csv.DictReader((out / "summary.csv").open()))
    for row, horizon in zip(summary, (0.05, 0.25)):
        values = [s["polytope"]["m2"] for s in data["samples"] if s["horizon"] == horizon]
        assert float(row["horizon"]) == horizon
        assert math.isclose(float(row["polytope_m2_mean"]), float(np.mean(values)))
    planes = list(csv.DictReader((out / "planes.csv").open()))
    assert {int(r["planes"]) for r in planes} == {0, 10}
    assert len(data["plane_timings"]) == 3 * 2 * 2
    for name in ("metrics.png", "time_horizon.png", "time_planes.png"):
        blob = (out / name).read_bytes()
        assert blob[:8] == b"\x89PNG\r\n\x1a\n" and 5_000 < len(blob) < 200_000


def test_cli_rejects_bad_arguments(tmp_path):
    proc = _cli(
        "--configs", "1", "--horizons", "0.0123", "--out", str(tmp_path / "x"), cwd=tmp_path
    )
    assert proc.returncode == 2
    assert "whole number" in proc.stderr
    (tmp_path / "file").write_text("")
    proc = _cli("--configs", "1", "--out", str(tmp_path / "file"), cwd=tmp_path)
    assert proc.returncode == 2 and "not a directory" in proc.stderr
