"""`reachable-space render`: a PNG of the robot with its reachable-space polytope(s)."""
from __future__ import annotations

import argparse
import math

from reachable_space_ros.cli.errors import CliError

HELP = ("Render the robot (stick figure) with its reachable-space polytope(s) to a PNG, at a "
        "state given on the command line or taken from a bag at a time.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--bag", help="rosbag2 bag: use its joint state (and planes) at --time")
    src.add_argument("--q", nargs="+", type=float, metavar="RAD", help="joint positions")
    parser.add_argument("--time", type=float, default=0.0,
                        help="seconds from the bag's start (with --bag; default 0)")
    parser.add_argument("--dq", nargs="+", type=float, metavar="RAD_S",
                        help="joint velocities (with --q; default zero)")
    parser.add_argument("-o", "--output", required=True, help="PNG file to write")
    parser.add_argument("--horizon", nargs="+", type=float, default=[0.15], metavar="S",
                        help="one or more horizons t_h [s] (nested polytopes; default 0.15)")
    parser.add_argument("--payload-mass", nargs="+", type=float, default=[0.0], metavar="KG",
                        help="one or more payload masses [kg] (nested polytopes; default 0)")
    parser.add_argument("--planes", nargs="+", type=float, metavar="A B C D",
                        help="planes a x + b y + c z <= d, 4 numbers each (base frame); "
                             "with --bag the bag's planes at --time are used unless given")
    parser.add_argument("--obstacle-margin", type=float, default=0.0, metavar="M",
                        help="with --bag: distance the obstacle planes keep from the bag's "
                             "environment_obstacles [m] (default 0)")
    parser.add_argument("--links", action="store_true",
                        help="also draw the envelopes of the links (collision boxes, eq. 13)")
    parser.add_argument("--whole-robot", action="store_true",
                        help="frame the whole arm (default: zoom on the polytopes)")
    parser.add_argument("--title", default=None, help="panel title (default: a summary)")


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.core.errors import ReachableSpaceError
    from reachable_space_ros.core.planes import Planes
    from reachable_space_ros.core.robot_model import RobotModel
    from reachable_space_ros.viz.render import render_state, state_from_bag

    if any(not h > 0 for h in args.horizon):
        raise CliError("--horizon values must be > 0")
    if any(not m >= 0 for m in args.payload_mass):
        raise CliError("--payload-mass values must be >= 0")
    if args.planes is not None and len(args.planes) % 4:
        raise CliError(f"--planes takes 4 numbers per plane, got {len(args.planes)}")
    robot = RobotModel.panda()
    planes, obstacles = None, []
    if not (math.isfinite(args.obstacle_margin) and args.obstacle_margin >= 0):
        raise CliError(f"--obstacle-margin must be >= 0, got {args.obstacle_margin}")
    try:
        if args.planes:
            planes = Planes.from_rows(
                [args.planes[i : i + 4] for i in range(0, len(args.planes), 4)]
            )
        if args.bag:
            if not math.isfinite(args.time):
                raise CliError(f"--time must be finite, got {args.time}")
            state = state_from_bag(args.bag, args.time, robot)
            q, dq = state.q, state.dq
            planes = planes if args.planes else state.planes
            obstacles = state.obstacles
            title = args.title if args.title is not None else f"{args.bag} at t = {args.time:g} s"
        else:
            if args.time:
                raise CliError("--time needs --bag")
            q = args.q
            dq = args.dq if args.dq is not None else [0.0] * len(q)
            if len(q) != robot.n or len(dq) != robot.n:
                raise CliError(f"--q and --dq need {robot.n} values each "
                               f"({', '.join(robot.joint_names)})")
            if not all(math.isfinite(v) for v in (*q, *dq)):
                raise CliError("--q and --dq must be finite numbers")
            title = args.title if args.title is not None else ""
        path, polytopes = render_state(robot, q, dq, args.output, horizons=args.horizon,
                                       masses=args.payload_mass, planes=planes, links=args.links,
                                       whole_robot=args.whole_robot, title=title,
                                       obstacles=obstacles,
                                       obstacle_margin=args.obstacle_margin)
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from exc
    for label, p in polytopes:
        print(
            f"{label}: {p.status.name} volume {p.volume * 1e3:.3f} dm^3, "
            f"{len(p.vertices)} vertices"
            + (f" ({p.status_message})" if p.status_message else "")
        )
    print(f"wrote {path}")
    return 0
