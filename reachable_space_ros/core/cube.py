"""The Cartesian-limits baseline C_x of §3.2 (eq. 23-24): a box from datasheet limits.

Eq. 24 as printed constrains "ẋ_k t_h ∈ [ẋ_min, ẋ_max]", which mixes a displacement with a
velocity. We read it as the analogue of the velocity line of eq. 7: a constant Cartesian
acceleration ẍ held over the horizon, with the end-of-horizon velocity within the limits,

    x_{k+1} = x_k + ẋ_k t_h + ẍ t_h^2 / 2,   ẍ ∈ [ẍ_min, ẍ_max],   ẋ_k + ẍ t_h ∈ [ẋ_min, ẋ_max],

i.e. per axis ẍ ∈ [max(ẍ_min, (ẋ_min - ẋ_k)/t_h), min(ẍ_max, (ẋ_max - ẋ_k)/t_h)]. The limits are
per axis (a box, as in eq. 23), in the base frame.

Defaults: Franka Emika Panda translational Cartesian limits, ṗ_max = 1.7 m/s and
p̈_max = 13.0 m/s² ("Robot and interface specifications", Limits for Panda,
https://frankaemika.github.io/docs/control_parameters.html).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .hull import convex_hull
from .polytope import Polytope, Status

__all__ = ["CartesianLimits", "FRANKA_PANDA_CARTESIAN", "cube_bounds", "cube_polytope"]

EMPTY_CUBE = "Cartesian velocity limits cannot be met within the horizon"


@dataclass(frozen=True)
class CartesianLimits:
    """Per-axis Cartesian velocity (m/s) and acceleration (m/s²) limits of eq. 23."""

    v_max: float | tuple = 1.7
    a_max: float | tuple = 13.0
    v_min: float | tuple | None = None   # default -v_max
    a_min: float | tuple | None = None   # default -a_max

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(v_min, v_max, a_min, a_max) as (3,) arrays, the minima -max by default."""
        """(v_min, v_max, a_min, a_max) as (3,) arrays, the minima -max by default."""
        """(v_min, v_max, a_min, a_max) as (3,) arrays, the minima -max by default."""
        """(v_min, v_max, a_min, a_max) as (3,) arrays, the minima -max by default."""
        v_max = np.broadcast_to(np.asarray(self.v_max, float), (3,))
        a_max = np.broadcast_to(np.asarray(self.a_max, float), (3,))
        v_min = (
            -v_max if self.v_min is None else np.broadcast_to(np.asarray(self.v_min, float), (3,))
        )
        a_min = (
            -a_max if self.a_min is None else np.broadcast_to(np.asarray(self.a_min, float), (3,))
        )
        for name, arr in (("v_max", v_max), ("a_max", a_max), ("v_min", v_min), ("a_min", a_min)):
            if not np.isfinite(arr).all():
                raise ValueError(f"Cartesian limit {name} must be finite")
        if (v_min > v_max).any() or (a_min > a_max).any():
            raise ValueError("Cartesian limits need min <= max")
        return v_min, v_max, a_min, a_max


FRANKA_PANDA_CARTESIAN = CartesianLimits()


def cube_bounds(x, dx, horizon: float, limits: CartesianLimits = FRANKA_PANDA_CARTESIAN
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """The box C_x of eq. 24 as its two corners.

    Per axis, with the admissible accelerations a in [max(a_min, (v_min - dx)/t_h),
    min(a_max, (v_max - dx)/t_h)] (module docstring),

        lo = x + dx t_h + a_lo t_h^2 / 2,    hi = x + dx t_h + a_hi t_h^2 / 2.

    Parameters
    ----------
    x, dx : array_like, shape (3,)
        Position [m] and velocity [m/s] of the point in the base frame.
    horizon : float
        t_h [s].
    limits : CartesianLimits
        Per-axis velocity and acceleration limits (eq. 23); the Panda datasheet by default.

    Returns
    -------
    (lo, hi) : tuple of ndarray, shape (3,) each, or None
        None when on some axis no acceleration brings the velocity within its limits by the
        end of the horizon (C_x is empty).
    """
    x, dx = np.asarray(x, float).reshape(3), np.asarray(dx, float).reshape(3)
    t = float(horizon)
    v_min, v_max, a_min, a_max = limits.arrays()
    a_lo = np.maximum(a_min, (v_min - dx) / t)
    a_hi = np.minimum(a_max, (v_max - dx) / t)
    if (a_lo > a_hi).any():
        return None
    base = x + dx * t
    s = 0.5 * t * t
    return base + a_lo * s, base + a_hi * s


def cube_polytope(x, dx, horizon: float, limits: CartesianLimits = FRANKA_PANDA_CARTESIAN,
                  *, frame: str = "", base_frame: str = "") -> Polytope:
    """C_x as a Polytope (kind "cube"); EMPTY when the velocity cannot be brought back within
    limits by the end of the horizon, FAILED on non-finite input.
    """
    t0 = time.perf_counter()
    common: dict[str, Any] = dict(frame=frame, base_frame=base_frame, kind="cube",
                                  horizon=float(horizon), torques=np.zeros((0, 0)))
    x_arr, dx_arr = np.asarray(x, float).reshape(-1), np.asarray(dx, float).reshape(-1)
    if x_arr.shape != (3,) or dx_arr.shape != (3,) or not (
            np.isfinite(x_arr).all() and np.isfinite(dx_arr).all()) or not (
            np.isfinite(horizon) and horizon > 0):
        return Polytope(status=Status.FAILED, status_message="cube needs finite x, dx (3,) and "
                        "a horizon > 0", compute_ms=(time.perf_counter() - t0) * 1e3, **common)
    try:
        bounds = cube_bounds(x_arr, dx_arr, horizon, limits)
    except ValueError as exc:
        return Polytope(status=Status.FAILED, status_message=str(exc), **common)
    free = x_arr + dx_arr * horizon
    if bounds is None:
        return Polytope(status=Status.EMPTY, status_message=EMPTY_CUBE, current_position=x_arr,
                        free_position=free, compute_ms=(time.perf_counter() - t0) * 1e3, **common)
    lo, hi = bounds
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                        for c in (lo[2], hi[2])])
    hull = convex_hull(corners)
    return Polytope(
        vertices=hull.vertices, triangles=hull.triangles, normals=hull.normals,
        offsets=hull.offsets, volume=float(np.prod(hi - lo)),
        status=Status.OK if hull.dimension == 3 else Status.DEGENERATE,
        current_position=x_arr, free_position=free, converged=True,
        compute_ms=(time.perf_counter() - t0) * 1e3, **common)
