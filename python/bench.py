"""Speed of the bindings, in one run (not run in CI):

1. Python overhead over the Rust call for one time-optimal refine at N = 1000 (a 1001-point
   S-curve, Um = 10, Am = 40, strict): the wall time of ``Problem.refine()`` from Python
   against the time the Rust side reports for the same call (``solve_seconds``, which covers
   everything ``tool::refine`` does), and the same with the four node arrays read.
2. ``refine_many`` on 100 such problems (N = 1000) against a Python loop of ``refine``.

    pip install ./python && python python/bench.py
"""

import os
import statistics
import time

import numpy as np

import diffdrive_refine as ddr


def s_curve(n=1001, phase=0.0):
    x = np.linspace(0.0, 10.0, n)
    return np.c_[x, 1.2 * np.sin(0.6 * x + phase)]


def make(phase=0.0, heading=0.0):
    return ddr.problem(ddr.Robot.table_i(), ddr.points(s_curve(phase=phase)), 10.0,
                       wheel_accel=40.0, heading=heading, grid=1000)


def overhead(reps=200):
    p = make()
    for _ in range(10):
        p.refine()
    walls, rusts, with_arrays = [], [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        law = p.refine()
        t1 = time.perf_counter()
        law.t, law.s, law.sigma, law.speed
        t2 = time.perf_counter()
        walls.append(t1 - t0)
        with_arrays.append(t2 - t0)
        rusts.append(law.solve_seconds)
    wall, rust, arrays = (statistics.median(x) for x in (walls, rusts, with_arrays))
    print(f"one refine, N = 1000: Rust {rust * 1e3:.3f} ms, from Python {wall * 1e3:.3f} ms "
          f"(overhead {100 * (wall / rust - 1):.2f} %), with the four arrays read "
          f"{arrays * 1e3:.3f} ms ({100 * (arrays / rust - 1):.2f} %)")


def batch(count=100, rounds=3):
    problems = [make(phase=0.01 * i, heading=0.02 * i) for i in range(count)]
    ddr.refine_many(problems[:4])
    loops, pools = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        one = [p.refine() for p in problems]
        t1 = time.perf_counter()
        many = ddr.refine_many(problems)
        t2 = time.perf_counter()
        loops.append(t1 - t0)
        pools.append(t2 - t1)
        assert all(np.array_equal(a.t, b.t) for a, b in zip(one, many))
    loop, pool = min(loops), min(pools)
    print(f"{count} problems, N = 1000: Python loop {loop:.3f} s, refine_many {pool:.3f} s on "
          f"{os.cpu_count()} cores: {loop / pool:.2f}x (best of {rounds})")


if __name__ == "__main__":
    overhead()
    batch()
