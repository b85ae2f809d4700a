"""Cross-check against pycapacity's reachable_space_approximation (same paper, same ICHM idea).

pycapacity has no joint-velocity input: the state's dq is folded in the way eq. 7 does (bias
torque tau_d = C dq + g, velocity limits shifted by -dq, position reference q + dq t_h, x0 =
x_free). Its vertices are offset by x0, but its H-representation (H, d) is not (it describes
Δx = x - x0), so only vertices are compared. Volumes agree within 1 %: both are inner
approximations certified to δ, and δ = 1e-4 m keeps the δ-induced volume slack far below 1 %.
"""
import numpy as np
from pycapacity.robot import reachable_space_approximation
from scipy.spatial import ConvexHull

from reachable_space_ros.core import (
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
    Status,
)


def test_volumes_match_pycapacity():
    robot = RobotModel.panda()
    L = robot.limits
    ev = StateEvaluator(robot)
    ours = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=1e-4, warm_start=False))
    rng = np.random.default_rng(2022)
    compared = 0
    for k in range(20):
        q = rng.uniform(L.q_min, L.q_max)
        dq = rng.uniform(-0.5, 0.5, 7) if k % 2 else np.zeros(7)
        for h in (0.05, 0.15, 0.5):
            poly = ours.compute(q, dq, options=ours.options.replace(horizon=h))
            dyn = ev.evaluate(q, dq)
            pt = ev.point(robot.tip_frame)
            x0 = pt.free_position(h)
            ref = reachable_space_approximation(
                M=dyn.M, J=pt.J, q0=q + dq * h, horizon=h, t_max=L.tau_max, t_min=L.tau_min,
                t_bias=dyn.tau_d, q_max=L.q_max, q_min=L.q_min, dq_max=L.dq_max - dq,
                dq_min=L.dq_min - dq, x0=x0, options={"tolerance": 1e-4})
            ref_vol = ConvexHull(ref.vertices.T).volume
            assert poly.status == Status.OK
            assert abs(poly.volume - ref_vol) <= 0.01 * ref_vol, (k, h, poly.volume, ref_vol)
            # same place in space: pycapacity's vertices (offset by x0) lie in our polytope
            assert poly.distance_outside(ref.vertices.T).max() <= 2e-4
            compared += 1
    assert compared == 60
