"""Many bags and evaluations on a real Dask engine: a LocalCluster of 2 worker processes, and a
`dask scheduler` + 2 `dask worker` processes on loopback started here (free ports, always
stopped). Each replays four bundled bags (free motion, planes, obstacles, and panda_malformed
with its bad messages; plus a broken bag that is reported and skipped) and runs a `--configs 3`
evaluation; the outputs equal the
single-process run message for message and row for row (timings aside), also when a worker is
killed in the middle of the batch, and no state is lost (Parquet rows = states computed =
polytopes in the output bags)."""
from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reachable_space_ros.app.cluster import (
    LOCAL_SETTINGS,
    ChunkRunner,
    ClusterError,
    SchedulerSpec,
    open_cluster,
    parse_scheduler,
)
from reachable_space_ros.app.tables import read_parquet
from reachable_space_ros.bag.batch import STATES_FILE, replay_batch
from reachable_space_ros.bag.replay import POLYTOPE_TOPIC, POLYTOPES_TOPIC, replay, results_path
from reachable_space_ros.bag.typestore import POLYTOPE_ARRAY_TYPE, POLYTOPE_TYPE, typestore
from reachable_space_ros.bag.verify import cross_read
from reachable_space_ros.evaluation.evaluate import (
    EvaluationSettings,
    accuracy_records,
    run_evaluation,
)
from reachable_space_ros.evaluation.report import sample_rows

REPO = Path(__file__).resolve().parents[1]
# every kind of input once (panda_payload is panda_free's kind of input with another trajectory)
BAGS = ["panda_free", "panda_planes", "panda_scene", "panda_malformed"]
PARAMS = [str(REPO / "test" / "data" / "batch.params.yaml")]
EVAL = dict(configs=3, horizons=(0.15,), plane_counts=(), seed=3)
TIMING_COLUMNS = {"compute_ms", "polytope_ms", "cube_ms", "simulation_s", "metrics_s"}
CLI = [sys.executable, "-c",
       "import sys; from reachable_space_ros.cli.main import main; sys.exit(main())"]


def _broken_bag(root: Path) -> Path:
    bag = root / "broken"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [not a bag\n")
    return bag


def _canonical(topic: str, data: bytes) -> bytes:
    """The message with its compute_time(s) zeroed (a timing: differs run to run), re-encoded
    by rosbags (zero padding)."""
    store = typestore()
    if topic == POLYTOPE_TOPIC:
        msg = dataclasses.replace(store.deserialize_cdr(data, POLYTOPE_TYPE), compute_time=0.0)
        return bytes(store.serialize_cdr(msg, POLYTOPE_TYPE))
    if topic == POLYTOPES_TOPIC:
        msg = store.deserialize_cdr(data, POLYTOPE_ARRAY_TYPE)
        msg = dataclasses.replace(msg, polytopes=[dataclasses.replace(p, compute_time=0.0)
                                                  for p in msg.polytopes])
        return bytes(store.serialize_cdr(msg, POLYTOPE_ARRAY_TYPE))
    return data


def _bag_content(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    return {topic: [(t, _canonical(topic, d)) for t, d in msgs]
            for topic, msgs in cross_read(path).messages.items()}


def _rows(path: Path) -> dict[str, list]:
    return {k: v for k, v in read_parquet(path).items() if k not in TIMING_COLUMNS}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The single-process replay of every bag and the single-process evaluation."""
    out = tmp_path_factory.mktemp("single")
    summaries = {name: replay(REPO / "bags" / name, out / name, PARAMS, progress=None)
                 for name in BAGS}
    evaluation = run_evaluation(EvaluationSettings(workers=1, **EVAL))
    return {"dir": out, "summaries": summaries, "evaluation": evaluation}


def _check_batch(reference, out: Path, skipped: dict[int, str], summaries) -> None:
    assert sorted(skipped) == [len(BAGS)]  # only the broken bag, with its reason
    assert "cannot open bag" in skipped[len(BAGS)]
    states = read_parquet(out / STATES_FILE)
    assert states["bag"] == [n for n in BAGS for _ in range(reference["summaries"][n].polytopes)]
    for i, name in enumerate(BAGS):
        want = reference["summaries"][name]
        got_bag = _bag_content(out / name)
        assert got_bag == _bag_content(reference["dir"] / name), name
        assert _rows(results_path(out / name)) == _rows(results_path(reference["dir"] / name))
        # no state lost: rows = states computed = polytopes in the output bag
        assert summaries[i].polytopes == want.polytopes
        assert len(read_parquet(results_path(out / name))["bag"]) == want.polytopes == \
            len(got_bag[POLYTOPE_TOPIC])
        assert summaries[i].rejected == want.rejected and summaries[i].statuses == want.statuses
    assert not [p for p in out.iterdir() if p.name.startswith(".partial")]


def _kill_one_worker(session, after_first: list) -> None:
    """Kill one worker process (SIGKILL: lost, not closed) once, at the first finished bag."""
    if after_first:
        return
    after_first.append(True)
    pids = session.client.run(os.getpid)
    os.kill(sorted(pids.values())[0], signal.SIGKILL)


def _callback_periods_ms(dask_worker) -> dict:
    return {name: pc.callback_time for name, pc in dask_worker.periodic_callbacks.items()}


#: the malloc settings a local cluster gives its workers (LOCAL_SETTINGS), or the ones this
#: test process was started with (the nanny lets the environment win)
_MALLOC = {key.rsplit(".", 1)[1]: os.environ.get(key.rsplit(".", 1)[1], str(value))
           for key, value in LOCAL_SETTINGS.items() if ".pre-spawn-environ." in key}


def _malloc_environ() -> dict:
    return {key: os.environ.get(key) for key in _MALLOC}


def test_local_cluster_of_two_processes_equals_one_process(reference, tmp_path) -> None:
    bags = [REPO / "bags" / n for n in BAGS] + [_broken_bag(tmp_path)]
    with open_cluster(parse_scheduler("local:2")) as session:
        assert session.worker_count() == 2
        info = session.client.scheduler_info()
        assert info["address"].startswith("tcp://127.0.0.1:")  # loopback only
        assert all(w.startswith("tcp://127.0.0.1:") for w in info["workers"])
        callbacks = session.client.run(_callback_periods_ms)  # LOCAL_SETTINGS reach the workers
        assert all("profile" not in c and c["tick"] >= 1000 for c in callbacks.values())
        assert set(_MALLOC) == {"MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_"}
        assert all(env == _MALLOC for env in session.client.run(_malloc_environ).values())
        killed: list = []
        batch = replay_batch(bags, tmp_path / "out", session, PARAMS,
                             on_done=lambda i, outcome: _kill_one_worker(session, killed))
        assert killed
        _check_batch(reference, tmp_path / "out", batch.errors, batch.summaries)
        evaluation = run_evaluation(EvaluationSettings(workers=1, **EVAL),
                                    mapper=ChunkRunner(session))
    assert accuracy_records(evaluation) == accuracy_records(reference["evaluation"])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen([str(exe), *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _wait_for_workers(address: str, count: int, timeout: float = 60.0) -> dict:
    from distributed import Client

    with Client(address, timeout=timeout) as client:
        client.wait_for_workers(count, timeout=timeout)
        return client.run(os.getpid)


@pytest.fixture()
def tcp_cluster():
    """`dask scheduler` + 2 `dask worker --no-nanny` on 127.0.0.1 (a killed worker stays gone)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        for _ in range(2):
            procs.append(_dask("worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                               "--no-nanny", "--no-dashboard"))
        yield address, _wait_for_workers(address, 2)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def test_scheduler_and_two_workers_from_the_cli_equal_one_process(reference, tmp_path,
                                                                   tcp_cluster) -> None:
    address, worker_pids = tcp_cluster
    bags = [str(REPO / "bags" / n) for n in BAGS] + [str(_broken_bag(tmp_path))]
    out = tmp_path / "out"
    cmd = [*CLI, "replay", *bags, "--out-dir", str(out), "--scheduler", address, "--quiet"]
    for p in PARAMS:
        cmd += ["--params", p]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any((out / n).is_dir() for n in BAGS) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    os.kill(sorted(worker_pids.values())[0], signal.SIGKILL)  # mid-batch: its tasks move
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 1, stderr  # one bag skipped
    assert "Traceback" not in stderr and "Traceback" not in stdout
    lines = stdout.splitlines()
    assert any(line.startswith(bags[-1]) and "SKIPPED: cannot open bag" in line
               for line in lines), stdout
    summaries = {}
    for i, name in enumerate(BAGS):
        summaries[i] = reference["summaries"][name]  # counts compared through the files
    _check_batch(reference, out, {len(BAGS): "cannot open bag"}, summaries)
    total = sum(reference["summaries"][n].polytopes for n in BAGS)
    assert f"{total} states from {len(BAGS)} of {len(bags)} bag(s)" in stdout

    ev_out = tmp_path / "evaluation"
    run = subprocess.run([*CLI, "evaluate", "--configs", "3", "--horizons", "0.15", "--planes",
                          "none", "--seed", "3", "--no-plots", "--quiet", "--out", str(ev_out),
                          "--scheduler", address], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    got = _rows(ev_out / "samples.parquet")
    want = sample_rows(reference["evaluation"].to_dict())
    assert got == {k: [r[k] for r in want] for k in want[0] if k not in TIMING_COLUMNS}


def test_cluster_errors_are_one_line() -> None:
    with pytest.raises(ClusterError, match="expected local, local:N"):
        parse_scheduler("udp://x")
    with pytest.raises(ClusterError, match="N >= 1"):
        parse_scheduler("local:0")
    assert parse_scheduler("local:3") == SchedulerSpec(workers=3)
    port = _free_port()  # nothing listens there
    run = subprocess.run([*CLI, "evaluate", "--configs", "1", "--scheduler",
                          f"tcp://127.0.0.1:{port}"], capture_output=True, text=True,
                         timeout=120,
                         env=dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="2s"))
    assert run.returncode != 0
    assert "Traceback" not in run.stderr
    assert f"cannot use the Dask scheduler at tcp://127.0.0.1:{port}" in run.stderr
    assert run.stderr.strip().splitlines()[-1].startswith("reachable-space evaluate: error: ")
