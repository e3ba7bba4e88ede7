"""Our time-optimal law against toppra's on the same wheel path, from Python.

Both get the wheel path q'(sigma), q''(sigma) at our grid nodes (both wheels, for each
direction the sign law may command: four columns) and the same wheel speed and acceleration
limits; toppra (0.6.10, collocation at the nodes) solves on that grid, we solve our own
problem (which also keeps the acceleration limit between the nodes). Times: ours as the
library reports it (heading profile, wheel path, solve, report, strict), toppra's for building
its constraints and solving. toppra is optional: ``pip install toppra==0.6.10``.

    python python/examples/toppra_compare.py [N]
"""

import statistics
import sys
import time

import numpy as np

import diffdrive_refine as ddr


def s_curve(n=1001):
    """A 12 m S-curve given as n points, as a planner would."""
    x = np.linspace(0.0, 10.0, n)
    return np.c_[x, 1.2 * np.sin(0.6 * x)]


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    try:
        import toppra as ta
        import toppra.algorithm as algo
        import toppra.constraint as constraint
    except ImportError:
        print("toppra is not installed (pip install toppra==0.6.10): nothing to compare")
        return
    ta.setup_logging("WARNING")
    um, am = 10.0, 40.0
    problem = ddr.problem(ddr.Robot.table_i(), ddr.points(s_curve()), um, wheel_accel=am,
                          margin=0.0, heading=0.3, grid=n)
    ours = [problem.refine() for _ in range(5)]
    law = ours[-1]
    first, second = law.wheel_path()
    sigma = law.sigma

    class Tabulated(ta.interpolator.AbstractGeometricPath):
        def __init__(self):
            ds = np.diff(sigma)[:, None]
            self.q = np.vstack([np.zeros(4), np.cumsum(0.5 * (first[1:] + first[:-1]) * ds, 0)])

        def __call__(self, ss, order=0):
            table = (self.q, first, second)[order]
            ss = np.atleast_1d(ss)
            out = np.stack([np.interp(ss, sigma, table[:, j]) for j in range(4)], axis=1)
            return out if out.shape[0] > 1 else out[0]

        @property
        def dof(self):
            return 4

        @property
        def path_interval(self):
            return np.array([sigma[0], sigma[-1]])

    def toppra_solve():
        vel = constraint.JointVelocityConstraint(np.array([[-um, um]] * 4))
        acc = constraint.JointAccelerationConstraint(
            np.array([[-am, am]] * 4),
            discretization_scheme=constraint.DiscretizationType.Collocation)
        inst = algo.TOPPRA([vel, acc], Tabulated(), gridpoints=sigma,
                           parametrizer="ParametrizeConstAccel")
        return inst.compute_parameterization(0.0, 0.0, return_data=True)[1]

    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        sd = toppra_solve()
        times.append(time.perf_counter() - t0)
    theirs = float(np.sum(2.0 * np.diff(sigma) / (sd[1:] + sd[:-1])))
    mine = statistics.median(r.solve_seconds for r in ours)
    print(f"N = {n}: ours {law.duration:.6f} s in {mine * 1e3:.2f} ms (end to end, status "
          f"{law.status}), toppra {theirs:.6f} s in {statistics.median(times) * 1e3:.2f} ms "
          f"(given the wheel path); duration ratio {law.duration / theirs:.8f}, "
          f"speed-up {statistics.median(times) / mine:.1f}x")


if __name__ == "__main__":
    main()
