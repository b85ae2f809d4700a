"""The README's first command: node + bundled bag over DDS, live line, an MCAP bag of the
outputs."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from mcap.reader import make_reader

from support.foxglove import check_robot_topics, foxglove_decode

REPO = Path(__file__).resolve().parents[1]


def test_run_demo_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.run([str(REPO / "tools" / "run_demo.sh"), "--duration", "5", "-o", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    lines = [line for line in proc.stdout.splitlines() if "ticks/s" in line]
    assert lines, proc.stdout
    rates = [float(m.group(1)) for line in lines
             if (m := re.search(r"\|\s*([\d.]+) ticks/s", line))]
    assert max(rates) >= 50.0, lines  # the bag is 100 Hz and the node keeps up
    assert any("status OK" in line for line in lines), lines
    assert "nan" not in lines[-1].split("|")[3], lines[-1]  # a volume was received
    assert f"wrote {out.resolve()}" in proc.stdout

    mcaps = sorted(out.glob("*.mcap"))
    assert len(mcaps) == 1, list(out.iterdir())
    counts: dict[str, int] = {}
    with mcaps[0].open("rb") as f:
        for _schema, channel, _message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts.get("/reachable_space/polytope", 0) >= 100, counts
    assert counts.get("/reachable_space/markers", 0) >= 100, counts
    assert counts.get("/diagnostics", 0) >= 1, counts

    # The bag shows the robot, read by Foxglove's own libraries.
    for topic in ("/robot_description", "/tf_static", "/tf", "/joint_states"):
        assert counts.get(topic, 0) >= 1, counts
    (summary,) = foxglove_decode(mcaps)
    assert {t: e["count"] for t, e in summary["topics"].items() if e["count"]} == counts
    check_robot_topics(summary)
