#!/usr/bin/env python3
"""Runs our time-optimal solver and toppra 0.6.10 on the same problems, in one go.

    pip install toppra==0.6.10
    python3 benches/toppra_compare.py            # N = 1000 and 10000: the S-curve, and a 50 m
                                                 # track of 1001 points (steady, facing along)
    python3 benches/toppra_compare.py --starts   # also the 1001-point path from every start

Three of ours against toppra's one: collocation at the nodes of a uniform grid (toppra's
problem), with our guard between the nodes, and as by default (the graded grid of the same
N, with the guard).

For each N the Rust example `topp_problem` writes the grid, the wheel path q'(sigma),
q''(sigma) at the nodes and the tightened limits, with its own duration and median solve
time. toppra then solves the same problem: a 4-dof path (the two wheel angles for each of the
two directions the sign law chatters between; the same twice where there is one) whose
derivatives at the grid points are exactly ours, joint velocity and acceleration limits
equal to ours, collocation at the same grid. Its time covers building the constraints and
the solve (median of repeated runs). Not run in CI.
"""
import json
import statistics
import subprocess
import sys
import time

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

ta.setup_logging("WARNING")


class TabulatedPath(ta.interpolator.AbstractGeometricPath):
    """Wheel path with exact first and second derivatives at the grid points (linear in between)."""

    def __init__(self, sigma, qp, qpp):
        self.s = np.asarray(sigma)
        self.qp = np.asarray(qp)
        self.qpp = np.asarray(qpp)
        ds = np.diff(self.s)[:, None]
        self.q = np.vstack([np.zeros(self.qp.shape[1]),
                            np.cumsum(0.5 * (self.qp[1:] + self.qp[:-1]) * ds, axis=0)])

    def __call__(self, ss, order=0):
        table = (self.q, self.qp, self.qpp)[order]
        ss = np.atleast_1d(ss)
        out = np.stack([np.interp(ss, self.s, table[:, j]) for j in range(table.shape[1])], axis=1)
        return out if out.shape[0] > 1 else out[0]

    @property
    def dof(self):
        return self.qp.shape[1]

    @property
    def path_interval(self):
        return np.array([self.s[0], self.s[-1]])


def ours(n, path="s-curve", start="steady"):
    out = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "topp_problem", "--", str(n),
         path, start],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout)


def toppra_solve(p):
    path = TabulatedPath(p["sigma"], p["qp"], p["qpp"])
    um, am = p["wheel_speed"], p["wheel_accel"]
    grid = np.asarray(p["sigma"])

    dof = path.dof

    def solve():
        pc_vel = constraint.JointVelocityConstraint(np.array([[-um, um]] * dof))
        pc_acc = constraint.JointAccelerationConstraint(
            np.array([[-am, am]] * dof),
            discretization_scheme=constraint.DiscretizationType.Collocation,
        )
        inst = algo.TOPPRA([pc_vel, pc_acc], path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
        sd_start, sd_end = 0.0, 0.0
        sdd, sd, _, _ = inst.compute_parameterization(sd_start, sd_end, return_data=True)
        return sd

    times, sd = [], None
    for _ in range(5):
        t0 = time.perf_counter()
        sd = solve()
        times.append(time.perf_counter() - t0)
    if sd is None:
        raise RuntimeError("toppra found no parameterization")
    ds = np.diff(grid)
    duration = float(np.sum(2.0 * ds / (sd[1:] + sd[:-1])))
    return duration, statistics.median(times)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    sizes = [int(a) for a in args] or [1000, 10000]
    cases = [("s-curve", "steady"), ("track-50m", "steady"), ("track-50m", "facing-along")]
    if "--starts" in sys.argv:
        cases += [("points-1001", s) for s in ("steady", "facing-along", "facing-across", "off-path")]
    print("same problem (constraints at the nodes, as toppra's collocation); our times: everything")
    print("from the wheel path on (Refiner::new + solve) / the solve given the problem (both passes")
    print("and the 10x dense report) / the two passes alone; toppra's: constraints built from the")
    print("tabulated wheel path and its solve")
    print(f"{'case':>26} {'N':>6} {'ours s':>11} {'toppra s':>11} {'duration ratio':>15} {'toppra':>10}"
          f" {'ours all':>10} {'x':>6} {'given':>10} {'x':>6} {'passes':>10} {'x':>6}")
    rows = []

    def line(case, n, o, d_t, t_t):
        ts = [o["solve_seconds_median"], o["given_problem_seconds_median"], o["passes_seconds_median"]]
        cols = " ".join(f"{t * 1e3:>8.3f}ms {t_t / t:>5.1f}x" for t in ts)
        return (f"{case:>26} {n:>6} {o['duration']:>11.5f} {d_t:>11.5f} {o['duration'] / d_t:>15.8f}"
                f" {t_t * 1e3:>8.3f}ms {cols}")

    for path, start in cases:
        for n in sizes:
            p = ours(n, path, start)
            d_t, t_t = toppra_solve(p)
            rows.append((f"{path}/{start}", n, p, d_t, t_t))
            print(line(f"{path}/{start}", n, p["ours"], d_t, t_t))
    print("ours with the default guard between nodes (no excess on the dense resampling):")
    for case, n, p, d_t, t_t in rows:
        g = p["ours_between_nodes"]
        print(line(case, n, g, d_t, t_t) + f"   dense max |du/dt| {g['max_wheel_accel_dense']:.4f}"
              f" (nodes only: {p['ours']['max_wheel_accel_dense']:.4f})")
    print("ours as by default: the graded grid of the same N, with the guard (toppra on its uniform grid):")
    for case, n, p, d_t, t_t in rows:
        g = p["ours_default"]
        print(line(case, n, g, d_t, t_t) + f"   dense max |du/dt| {g['max_wheel_accel_dense']:.4f}")
    print("end to end: ours from the problem (closed loop and heading profile, wheel path, solve,")
    print("dense report; the sampled-loop certificate at 1 ms) against toppra given our wheel path:")
    for case, n, p, d_t, t_t in rows:
        e = p["ours_default"]["end_to_end_seconds_median"]
        print(f"{case:>26} {n:>6} {p['length']:>7.1f} m  ours {e * 1e3:>8.3f}ms  toppra"
              f" {t_t * 1e3:>8.3f}ms  {t_t / e:>5.1f}x")


if __name__ == "__main__":
    main()
