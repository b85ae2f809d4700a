"""`reachable-space simulate`: a simulated Panda publishing joint_states (and planes) over DDS."""
from __future__ import annotations

import argparse
import sys

from reachable_space_ros.cli.errors import CliError

HELP = ("Simulate a torque-driven Panda (Pinocchio) and publish /joint_states at 100 Hz, plus "
        "/environment_planes or /environment_obstacles following a scenario script.")

_DURATIONS = {"free": 30.0, "planes": 30.0, "payload": 30.0, "malformed": 6.0, "scene": 16.0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", choices=("free", "planes", "payload", "malformed", "scene"),
                        default="free", help="what to publish besides the motion (default free)")
    parser.add_argument("--duration", type=float, default=None,
                        help="seconds of motion (default: 30, malformed 6)")
    parser.add_argument("--payload-mass", type=float, default=None,
                        help="carried mass [kg] at the tool frame (default 0; payload scenario 2)")
    parser.add_argument(
        "--seed", type=int, default=0, help="random seed of the motion (default 0)"
    )
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="TIMEOUT",
                        help="wait up to TIMEOUT s for a /joint_states subscriber before starting")
    parser.add_argument("--quiet", action="store_true", help="do not print scenario events")


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.sim.simulated_panda import (
        SimSourceError,
        SimulatedPanda,
        run_over_dds,
    )

    duration = _DURATIONS[args.scenario] if args.duration is None else args.duration
    if not duration > 0:
        raise CliError(f"--duration must be > 0, got {duration}")
    if args.wait_for_subscribers < 0:
        raise CliError("--wait-for-subscribers must be >= 0")
    if args.seed < 0:
        raise CliError(f"--seed must be >= 0, got {args.seed}")
    try:
        source = SimulatedPanda(args.scenario, args.seed, args.payload_mass)
    except SimSourceError as exc:
        raise CliError(str(exc)) from exc
    log = (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    result = run_over_dds(source, duration, args.wait_for_subscribers, log)
    print(f"published {result.joint_states} joint states, {result.planes} plane sets and "
          f"{result.obstacles} obstacle sets "
          f"(scenario {args.scenario}, seed {args.seed}, payload {source.payload_mass} kg)"
          + (", interrupted" if result.interrupted else ""))
    return 0
