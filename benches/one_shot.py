#!/usr/bin/env python3
"""What a one-shot run costs against the calls after it, through the CLI and from Python.

    cargo build --release --features cli && pip install ./python
    python3 benches/one_shot.py [--cli PATH ...] [--runs 11] [--no-python]

The problem: the 12 m S-curve through 1001 points, y = sin(3 pi x / 12) (the `starts` group's
path), the Table I robot, Um = 10, Am = 40, the default graded grid of N = 1000 and 10000
segments, `strict`, from the path's first point facing 0.2 rad off its direction (as the
`starts` group's `facing_along`).

- CLI: `diffdrive-refine refine P -o law.json`, one process per run, reading the
  `solve_seconds` it writes (heading profile, wheel path, solve, report): the median over
  `--runs` processes, each a first solve; with several `--cli` builds their runs take turns,
  so that the machine's drift falls on all alike.
- Python: in a fresh interpreter per run, `Problem.refine()` six times, reading each law's
  `solve_seconds`: the medians over `--runs` interpreters of the first, the second and the
  sixth call.

Not run in CI (it times the machine).
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile

PYTHON_CALLS = """
import sys
import numpy as np
import diffdrive_refine as ddr
x = np.linspace(0.0, 12.0, 1001)
points = np.c_[x, np.sin(3.0 * np.pi * x / 12.0)]
problem = ddr.problem(ddr.Robot.table_i(), ddr.points(points), 10.0, wheel_accel=40.0,
                      heading=float(sys.argv[2]), grid=int(sys.argv[1]), strict=True)
print(" ".join(repr(problem.refine().solve_seconds) for _ in range(6)))
"""


# The path's direction at its first point, and 0.2 rad off it.
HEADING = math.atan(3.0 * math.pi / 12.0) + 0.2


def problem_file(directory, n):
    """The S-curve problem at grid `n` as a file in `directory`."""
    points = [[12.0 * i / 1000, math.sin(3.0 * math.pi * i / 1000)] for i in range(1001)]
    problem = {
        # Table I: r = 0.0346 m, L = 0.05 m, phi = 0.63 rad.
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "path": {"points": points},
        "start": {"heading": HEADING},
        "grid": n,
        "strict": True,
    }
    path = os.path.join(directory, f"s_curve_{n}.json")
    with open(path, "w") as f:
        json.dump(problem, f)
    return path


def ms(values):
    return f"{1e3 * statistics.median(values):.2f} ms"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", nargs="+", default=["target/release/diffdrive-refine"])
    parser.add_argument("--runs", type=int, default=11)
    parser.add_argument("--no-python", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        law = os.path.join(tmp, "law.json")
        for n in (1000, 10000):
            p = problem_file(tmp, n)
            cli = {path: [] for path in args.cli}
            for _ in range(args.runs):
                for path in args.cli:
                    subprocess.run([path, "refine", p, "-o", law], check=True,
                                   stderr=subprocess.DEVNULL)
                    with open(law) as f:
                        cli[path].append(json.load(f)["solve_seconds"])
            for path, runs in cli.items():
                print(f"N = {n}: CLI one-shot {ms(runs)} ({path}, median of {args.runs})")
            if args.no_python:
                continue
            calls = []
            for _ in range(args.runs):
                out = subprocess.run([sys.executable, "-c", PYTHON_CALLS, str(n), repr(HEADING)],
                                     check=True, capture_output=True, text=True).stdout
                calls.append([float(v) for v in out.split()])
            first, second, sixth = ([c[k] for c in calls] for k in (0, 1, 5))
            print(f"N = {n}: Python first call {ms(first)}, second {ms(second)}, "
                  f"sixth {ms(sixth)} (medians of {args.runs})")


if __name__ == "__main__":
    main()
