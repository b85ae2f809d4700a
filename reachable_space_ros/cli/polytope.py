"""`reachable-space polytope`: compute reachable-space polytopes offline and print them.

Examples::

    reachable-space polytope --q 0,0,0,-1.57,0,1.88,0 --horizon 0.15
    reachable-space polytope --plane 0,0,-1,-0.5 --json
    reachable-space polytope --model outer --horizon 0.5     # guaranteed outer bound
    reachable-space polytope --model nonlinear --nonlinear-preset accurate --horizon 0.5
    reachable-space polytope --configs states.json --json     # [{"q": [...], "dq": [...]}, ...]
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from reachable_space_ros.cli.errors import CliError
from reachable_space_ros.core.nonlinear import NONLINEAR_PRESETS
from reachable_space_ros.core.reachable_space import KNOWN_MODELS

HELP = "compute the reachable-space polytope of a robot state and print it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--q", help="joint positions, comma separated (default: mid-range, "
                                    "moved off a singular pose if need be)")
    parser.add_argument("--dq", help="joint velocities, comma separated (default: zeros)")
    parser.add_argument("--horizon", type=float, default=0.15, help="horizon t_h in s (0.15)")
    parser.add_argument("--model", default="linear",
                        help="reachable-space model: " + ", ".join(KNOWN_MODELS)
                        + " (linear: the paper's; outer: a guaranteed outer bound)")
    add_nonlinear_preset_argument(parser)
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="ICHM tolerance delta in m (0.001)")
    parser.add_argument("--frame", help="frame whose reachable space is computed (default: tip)")
    parser.add_argument("--urdf", help="URDF file (default: the example-robot-data Panda)")
    parser.add_argument("--tip-frame",
                        help="end of the controlled chain (default: the URDF chain's tip, e.g. "
                             "panda_hand_tcp, tool0; a branching URDF must name it)")
    parser.add_argument("--lock", action="append", default=[], metavar="JOINT[=VALUE]",
                        help="hold a joint fixed, at VALUE or its neutral value (repeatable)")
    parser.add_argument("--effort-limit", action="append", default=[], metavar="JOINT=VALUE",
                        help="effort limit of a joint, overriding the URDF (repeatable)")
    parser.add_argument("--velocity-limit", action="append", default=[], metavar="JOINT=VALUE",
                        help="velocity limit of a joint, overriding the URDF (repeatable)")
    parser.add_argument("--payload-mass", type=float, default=0.0, help="payload mass in kg")
    parser.add_argument("--payload-com", help="payload centre of mass x,y,z in the tip frame (m)")
    parser.add_argument("--plane", action="append", default=[], metavar="A,B,C,D",
                        help="environment half-space a x + b y + c z <= d (repeatable)")
    parser.add_argument("--configs", metavar="FILE",
                        help='JSON list of {"q": [...], "dq": [...]} states, computed in one run')
    parser.add_argument("--backend", default="native", help="LP backend (native, highs, ...)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")


def add_nonlinear_preset_argument(parser) -> None:
    """``--nonlinear-preset`` (the settings of model nonlinear; names of NONLINEAR_PRESETS)."""
    parser.add_argument("--nonlinear-preset", default="default", metavar="NAME",
                        help="settings of --model nonlinear: " + ", ".join(NONLINEAR_PRESETS)
                        + " (default; accurate: more of the reachable set at ~2x the CPU)")


def _floats(text: str, what: str, size: int | None = None) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=float)
    except ValueError:
        raise CliError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if size is not None and values.size != size:
        raise CliError(f"{what} needs {size} values, got {values.size}")
    if not np.isfinite(values).all():
        raise CliError(f"{what} must be finite, got {text!r}")
    return values


def _joint_values(items: list[str], what: str, need_value: bool) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for item in items:
        joint, sep, text = item.partition("=")
        if not joint or (need_value and not sep):
            raise CliError(f"{what} needs JOINT=VALUE, got {item!r}")
        out[joint] = float(_floats(text, what, 1)[0]) if sep else None
    return out


def _states(args, n: int, default_q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    if args.configs:
        if args.q or args.dq:
            raise CliError("give either --configs or --q/--dq, not both")
        try:
            with open(args.configs, encoding="utf-8") as fh:
                items = json.load(fh)
        except OSError as exc:
            raise CliError(f"cannot read {args.configs}: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise CliError(
                f"{args.configs} is not valid JSON: {exc.msg} (line {exc.lineno})"
            ) from None
        if not isinstance(items, list) or not items:
            raise CliError(f"{args.configs} must hold a non-empty JSON list of states")
        states = []
        for i, item in enumerate(items):
            if not isinstance(item, dict) or "q" not in item:
                raise CliError(f"state {i} in {args.configs} needs a \"q\" list")
            try:
                q = np.asarray(item["q"], dtype=float).reshape(-1)
                dq = np.asarray(item.get("dq", np.zeros(n)), dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise CliError(
                    f"state {i} in {args.configs}: q/dq must be lists of numbers"
                ) from None
            if q.size != n or dq.size != n:
                raise CliError(f"state {i} in {args.configs}: q and dq need {n} values")
            states.append((q, dq))
        return states
    q = _floats(args.q, "--q", n) if args.q else default_q
    dq = _floats(args.dq, "--dq", n) if args.dq else np.zeros(n)
    return [(q, dq)]


def _build(args):
    from reachable_space_ros.core import (
        Payload,
        Planes,
        ReachableSpaceComputer,
        ReachableSpaceError,
        ReachableSpaceOptions,
        RobotModel,
    )
    from reachable_space_ros.core.frames import find_frame
    try:
        payload = None
        if args.payload_mass or args.payload_com:
            com = _floats(args.payload_com, "--payload-com", 3) if args.payload_com else (0, 0, 0)
            payload = Payload(mass=args.payload_mass, com=com)
        kw = dict(tip_frame=args.tip_frame, payload=payload,
                  locked_joints=_joint_values(args.lock, "--lock", False) or None,
                  effort_limits=_joint_values(args.effort_limit, "--effort-limit", True) or None,
                  velocity_limits=_joint_values(args.velocity_limit, "--velocity-limit",
                                                True) or None)
        if args.urdf:
            robot = RobotModel.from_urdf(args.urdf, **kw)
        else:
            robot = RobotModel.panda(**kw)
        planes = None
        if args.plane:
            planes = Planes.from_rows([_floats(p, "--plane", 4) for p in args.plane])
        options = ReachableSpaceOptions(horizon=args.horizon, tolerance=args.tolerance,
                                        backend=args.backend, planes=planes, warm_start=False,
                                        model=args.model,
                                        nonlinear_preset=args.nonlinear_preset)
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from None
    frame = args.frame or robot.tip_frame
    try:
        note = find_frame(robot.model, frame, "--frame").note
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from None
    for line in robot.notes + ((note,) if note and frame != robot.tip_frame else ()):
        print(f"note: {line}", file=sys.stderr)
    return robot, ReachableSpaceComputer(robot, options), frame


def _fmt_rows(rows, fmt: str = "{:.6f}") -> list[str]:
    return ["  " + " ".join(fmt.format(v) if isinstance(v, float) else str(v) for v in row)
            for row in np.asarray(rows).tolist()]


def _text(poly) -> str:
    lines = [
        f"frame: {poly.frame}",
        f"base_frame: {poly.base_frame}",
        f"horizon: {poly.horizon:g} s",
        f"status: {poly.status.name}"
        + (f" ({poly.status_message})" if poly.status_message else ""),
        f"volume: {poly.volume:.6g} m^3",
        f"lp_count: {poly.lp_count}",
        f"compute_ms: {poly.compute_ms:.3f}",
        f"vertices ({len(poly.vertices)}): x y z [m]",
        *_fmt_rows(poly.vertices),
        f"triangles ({len(poly.triangles)}): vertex indices, counter-clockwise from outside",
        *_fmt_rows(poly.triangles),
        f"normals / offsets ({len(poly.normals)}): nx ny nz offset, meaning n.x <= offset",
        *_fmt_rows(
            np.hstack([poly.normals, poly.offsets[:, None]])
            if len(poly.normals)
            else np.zeros((0, 4))
        ),
    ]
    return "\n".join(lines)


def _json_ready(poly) -> dict:
    d = poly.to_dict()
    keep = ("frame", "base_frame", "horizon", "vertices", "triangles", "normals", "offsets",
            "volume", "status", "status_code", "status_message", "lp_count", "compute_ms",
            "max_gap", "iterations", "converged", "tolerance", "backend")
    return {k: d[k] for k in keep}


def run(args) -> int:
    for name in ("horizon", "tolerance"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise CliError(f"--{name} must be a finite number > 0, got {value}")
    robot, computer, frame = _build(args)
    states = _states(args, robot.n, robot.working_configuration())
    # one discarded computation: compute_ms then measures the computation, not lazy start-up
    # work (not computer.warmup(): it also loads every collision mesh for the arm envelope)
    computer.compute(*states[0], frame=frame)
    results = [computer.compute(q, dq, frame=frame) for q, dq in states]
    if args.json:
        payload = [_json_ready(p) for p in results]
        json.dump(payload if args.configs else payload[0], sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print("\n\n".join(_text(p) for p in results))
    return 0
