"""Golden values of the offline replay of every bundled bag (test/test_bag_replay.py checks them).

    PYTHONPATH=test python -m support.goldens           # rewrites test/data/bag_replay_golden.json

Each bag is replayed with test/data/bag_replay.params.yaml (+ its own params file, e.g. the
payload); the golden keeps the message counts, the statuses, the rejected-input counts and the
end-effector volume of every computed polytope. Regenerate after a deliberate change of the
computation (and say why in the commit).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from reachable_space_ros.bag.replay import ReplaySummary, replay

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "test" / "data" / "bag_replay_golden.json"
TEST_PARAMS = "test/data/bag_replay.params.yaml"
# bundled bag -> params files (relative to the repository), in order
BUNDLED: dict[str, list[str]] = {
    "panda_free": [TEST_PARAMS],
    "panda_planes": [TEST_PARAMS],
    "panda_payload": [TEST_PARAMS, "bags/panda_payload.params.yaml"],
    "panda_malformed": [TEST_PARAMS],
    "panda_scene": [TEST_PARAMS],
}


def summary_record(summary: ReplaySummary) -> dict:
    """The golden fields of a replay summary (JSON-ready)."""
    return {"input_counts": dict(sorted(summary.input_counts.items())),
            "output_counts": dict(sorted(summary.output_counts.items())),
            "statuses": dict(sorted(summary.statuses.items())),
            "rejected": dict(sorted(summary.rejected.items())),
            "polytopes": summary.polytopes,
            "volumes": [round(v, 9) for v in summary.volumes]}


def replay_bundled(name: str, out_dir: Path) -> ReplaySummary:
    """Replay bags/<name> with its params into out_dir/<name>."""
    params = [REPO / p for p in BUNDLED[name]]
    return replay(REPO / "bags" / name, out_dir / name, params, progress=None)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(GOLDEN))
    args = parser.parse_args(argv)
    goldens = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in BUNDLED:
            summary = replay_bundled(name, Path(tmp))
            goldens[name] = {"params": BUNDLED[name], **summary_record(summary)}
            print(f"{name}: {summary.polytopes} polytopes, statuses {dict(summary.statuses)}",
                  file=sys.stderr)
    Path(args.out).write_text(json.dumps(goldens, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
