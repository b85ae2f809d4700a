#!/usr/bin/env python3
"""Long differential fuzz of the core (issue #11): the generator and checks of
test/support/fuzz.py (certificate against independent ground-truth HiGHS LPs from eq. 7, mesh,
volume, torque limits, EMPTY decisions, no FAILED on valid input, no exception).

    nice -n 10 .venv/bin/python tools/fuzz_core.py --minutes 20 --seed 1

Prints a progress line every minute and the counts at the end; exit code 1 if anything was
found (the first 50 problems are printed with their reproducing inputs).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from support.fuzz import fuzz  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--cases", type=int, default=None, help="stop after this many cases")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--probes", type=int, default=24, help="ground-truth directions per result")
    args = ap.parse_args(argv)
    last = [0.0]

    def progress(tally, elapsed):
        if elapsed - last[0] >= 60.0:
            last[0] = elapsed
            print(f"[fuzz] {elapsed / 60:5.1f} min | {tally.cases} cases "
                  f"({tally.cases / max(elapsed / 60, 1e-9):.0f}/min) | {tally.summary()}",
                  flush=True)

    t0 = time.monotonic()
    tally = fuzz(args.seed, cases=args.cases, seconds=args.minutes * 60.0, probes=args.probes,
                 progress=progress, echo=True)
    minutes = (time.monotonic() - t0) / 60.0
    print(f"[fuzz] done: {minutes:.1f} min, {tally.cases / max(minutes, 1e-9):.0f} cases/min")
    print(tally.summary())
    for p in tally.problems:
        print(p)
    return 1 if tally.bad else 0


if __name__ == "__main__":
    sys.exit(main())
