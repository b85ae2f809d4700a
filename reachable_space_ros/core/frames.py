"""Frame look-up by name: the one place every module turns a frame name into a Pinocchio index.

Pinocchio names a frame after its link (BODY), its joint (JOINT / FIXED_JOINT) or a user frame
(OP_FRAME, SENSOR); a URDF may reuse one name for a link and a joint (Z1's ``gripperStator``,
SO-100's ``gripper``), and then ``Model.getFrameId(name)`` raises "Several frames match the
filter". `find_frame` never does: among the frames of that name it takes the link (BODY) frame,
else a fixed-joint frame, else the joint frame, else the first, and says which in ``note``.
An unknown name raises ModelError listing the closest names.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass

import pinocchio as pin

from .errors import ModelError

__all__ = ["FrameMatch", "find_frame", "frame_index", "frame_by_name", "close_names"]

# Preference among frames that share a name: the link first (what users mean by a frame).
_TYPE_ORDER = (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT,
               pin.FrameType.OP_FRAME, pin.FrameType.SENSOR)
_TYPE_LABEL = {pin.FrameType.BODY: "link (BODY)", pin.FrameType.FIXED_JOINT: "fixed joint",
               pin.FrameType.JOINT: "joint", pin.FrameType.OP_FRAME: "operational frame",
               pin.FrameType.SENSOR: "sensor"}


@dataclass(frozen=True)
class FrameMatch:
    """The frame chosen for a name: its index, and a note when the name was ambiguous."""

    index: int
    note: str | None = None


def close_names(name: str, names, limit: int = 5) -> list[str]:
    """Up to ``limit`` of ``names`` closest to ``name`` (difflib, then substring matches)."""
    names = list(dict.fromkeys(names))
    close = difflib.get_close_matches(name, names, n=limit, cutoff=0.5)
    low = name.lower()
    close += [n for n in names if low and low in n.lower() and n not in close]
    return close[:limit]


def find_frame(model: pin.Model, name: str, what: str = "frame",
               where: str = "the model") -> FrameMatch:
    """The index of the frame called ``name`` in ``model`` (see the module docstring).

    Raises ModelError ("<what> 'x' not in <where>; close matches: a, b") for an unknown name.
    """
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        close = close_names(name, (f.name for f in model.frames))
        hint = f"; close matches: {', '.join(close)}" if close else ""
        raise ModelError(f"{what} {name!r} not in {where}{hint}")
    if len(matches) == 1:
        return FrameMatch(matches[0])
    rank = {t: k for k, t in enumerate(_TYPE_ORDER)}
    best = min(matches, key=lambda i: (rank.get(model.frames[i].type, len(rank)), i))
    kinds = ", ".join(_TYPE_LABEL.get(model.frames[i].type, str(model.frames[i].type))
                      for i in matches)
    label = _TYPE_LABEL.get(model.frames[best].type, "first")
    return FrameMatch(best, f"{len(matches)} frames are named {name!r} ({kinds}): using the "
                            f"{label} frame")


def frame_index(model: pin.Model, name: str, what: str = "frame",
                where: str = "the model") -> int:
    """``find_frame(model, name, what, where).index``: the index alone."""
    return find_frame(model, name, what, where).index


def frame_by_name(model: pin.Model, name: str, what: str = "frame") -> pin.Frame:
    """``model.frames[frame_index(model, name, what)]``: the frame itself."""
    return model.frames[frame_index(model, name, what)]
