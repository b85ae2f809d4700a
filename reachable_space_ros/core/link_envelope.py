"""Reachable space of link geometry (§2.3, eq. 11-13) as one ICHM on a union support oracle.

A link is a set of points rigidly attached to frames: a segment (the origins of two frames,
eq. 11) or a box (its 8 vertices, eq. 12-13); the whole arm is the union of its links. The
envelope is CH(P_1 ∪ ... ∪ P_k), with P_i the polytope of point i (eq. 10). Its support function is

    h(d) = max_i h_{P_i}(d) = max_i [ d.x_free_i + max_{y ∈ Y_i} (J_i^T d).y ],

and all points share the joint-space set Y of eq. 7 (only J_i and x_free_i differ; planes add
rows per point), so one ICHM on this oracle replaces one ICHM per point plus a final hull.

Per direction the oracle skips points that cannot win: the zonotope bound ub_i(d) of planes.py
bounds h_{P_i}(d) from above, and any y already known to be feasible bounds it from below, so
points with ub_i(d) <= max_j lb_j(d) need no LP. The answer is exact either way.

`UnionSupport` is the Python oracle (fallback path and reference); the default path runs the same
union in C (core/_ichm_module.c `source_support`, driven by core/_ichm.c): sources by decreasing
ub_i(d), stopping when none can beat the best solved one, or when all are <= offset + δ.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .frames import frame_by_name
from .robot_model import LinkBox, ModelError, RobotModel

__all__ = ["Segment", "LinkSpec", "PointSpec", "envelope_points", "UnionSupport", "arm_links"]


@dataclass(frozen=True)
class Segment:
    """A straight link between the origins of two frames (eq. 11)."""

    name: str
    frame_a: str
    frame_b: str


LinkSpec = Segment | LinkBox


@dataclass(frozen=True)
class PointSpec:
    """The points of some links: point i is at offsets[i] in frames[i], part of
    links[labels[i]].
    """

    frames: tuple[str, ...]
    offsets: np.ndarray
    labels: np.ndarray
    link_names: tuple[str, ...]


def envelope_points(links: Sequence[LinkSpec]) -> PointSpec:
    """The points whose polytopes make up the envelope of `links` (2 per segment, 8 per box)."""
    frames: list[str] = []
    offsets: list[np.ndarray] = []
    labels: list[int] = []
    for k, link in enumerate(links):
        if isinstance(link, Segment):
            frames += [link.frame_a, link.frame_b]
            offsets += [np.zeros(3), np.zeros(3)]
            labels += [k, k]
        elif isinstance(link, LinkBox):
            corners = link.corners()
            frames += [link.frame] * 8
            offsets += list(corners)
            labels += [k] * 8
        else:
            raise ModelError(f"unknown link geometry {link!r}")
    if not frames:
        raise ModelError("no link geometry given")
    return PointSpec(tuple(frames), np.asarray(offsets, float).reshape(-1, 3),
                     np.asarray(labels, dtype=int),
                     tuple(getattr(link, "name", "") for link in links))


def arm_links(robot: RobotModel, moving_only: bool = True) -> tuple[LinkBox, ...]:
    """The robot's collision boxes (robot.link_boxes()); `moving_only` drops base-fixed ones
    (their polytope is the box itself and they move nothing).
    """
    boxes = robot.link_boxes()
    if not moving_only:
        return boxes
    out = []
    for box in boxes:
        if frame_by_name(robot.model, box.frame).parentJoint > 0:
            out.append(box)
    return tuple(out)


class UnionSupport:
    """Support oracle of CH(∪_i P_i) (module docstring).

    `solvers[i]`: the LP support solver of point i's set (points without planes share one
    object, so their LPs are stacked into one `maximize` call); `bound(C)`: upper bound of
    max c.y over the shared set Y (YConstraints.support_bound; valid for every point since the
    plane rows only shrink Y); `zero_feasible[i]`: y = 0 (tau = tau_d) is in point i's set, so
    x_free_i is in the union. Witnesses are rows [y, point index].

    Exactness: for direction d let lb(d) = max d.x over every point returned so far (all lie in
    the union). A point whose bound ub_i(d) <= lb(d) cannot beat it, so only the others are
    solved; the answer is the best of the solved LPs and the best known point.
    """

    def __init__(self, solvers: Sequence, J: np.ndarray, x_free: np.ndarray, bound,
                 zero_feasible: np.ndarray | None = None) -> None:
        self.solvers = list(solvers)
        self.J = J              # (P, 3, n)
        self.x_free = x_free    # (P, 3)
        self.bound = bound
        self.n = J.shape[2]
        self.lp_solves = 0      # LPs actually solved (after skipping)
        groups: dict[int, list[int]] = {}
        for i, s in enumerate(self.solvers):
            groups.setdefault(id(s), []).append(i)
        self._groups = [(self.solvers[idx[0]], np.asarray(idx)) for idx in groups.values()]
        zf = np.zeros(len(self.solvers), bool) if zero_feasible is None else zero_feasible
        idx = np.flatnonzero(zf)
        self._known = x_free[idx]                                   # (H, 3) points in the union
        self._known_w = np.hstack([np.zeros((idx.size, self.n)), idx[:, None].astype(float)])

    def __call__(self, D: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ICHM support query over the union: (points, values, witnesses) of directions D."""
        """The ICHM support query over the union: (points, values, witnesses) of directions D."""
        """The ICHM support query over the union: (points, values, witnesses) of directions D."""
        """The ICHM support query over the union: (points, values, witnesses) of directions D."""
        K, P, n = D.shape[0], self.J.shape[0], self.n
        rows = np.arange(K)
        if self._known.shape[0]:
            kv = D @ self._known.T
            kbest = np.argmax(kv, axis=1)
            lb = kv[rows, kbest]
        else:
            kbest = np.zeros(K, dtype=int)
            lb = np.full(K, -np.inf)
        C = np.einsum("kd,pdn->kpn", D, self.J)          # (K, P, n) objectives in y
        base = D @ self.x_free.T                           # (K, P) d.x_free_i
        ub = base + self.bound(C.reshape(K * P, n)).reshape(K, P)
        need = ub > lb[:, None]                            # points that may beat lb
        values = np.full((K, P), -np.inf)
        Yall = np.zeros((K, P, n))
        for solver, idx in self._groups:
            kk, pp = np.nonzero(need[:, idx])
            if kk.size == 0:
                continue
            cols = idx[pp]
            Y, v = solver.maximize(C[kk, cols])
            self.lp_solves += int(kk.size)
            values[kk, cols] = base[kk, cols] + v
            Yall[kk, cols] = Y
        win = np.argmax(values, axis=1)
        solved = values[rows, win] > lb                    # else the best known point stands
        Y = Yall[rows, win]
        pts = np.where(solved[:, None],
                       self.x_free[win] + np.einsum("kdn,kn->kd", self.J[win], Y),
                       self._known[kbest] if self._known.shape[0] else 0.0)
        wit = np.where(solved[:, None], np.hstack([Y, win[:, None].astype(float)]),
                       self._known_w[kbest] if self._known.shape[0] else 0.0)
        self._known = np.vstack([self._known, pts[solved]])
        self._known_w = np.vstack([self._known_w, wit[solved]])
        return pts, np.einsum("kd,kd->k", D, pts), wit
