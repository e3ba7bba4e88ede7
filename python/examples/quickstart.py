"""Refines the Section V path (robot 2 of the paper, Um = 10) to its time-optimal law under a
wheel acceleration limit, follows it with the Theorem III controller, and plots the speed
against arc length and the wheel speeds against time (a PNG).

    pip install ./python matplotlib
    python python/examples/quickstart.py [out.png]
"""

import json
import sys
from pathlib import Path

import numpy as np

import diffdrive_refine as ddr

ROOT = Path(__file__).resolve().parents[2]


def main():
    file = ROOT / "examples" / "data" / "section_v_robot2.json"
    problem = ddr.load_problem(file)
    limit = json.loads(file.read_text())["limits"]["wheel_speed"]
    law = problem.refine()
    print(f"{law.objective}: {law.duration:.3f} s, largest wheel speed {law.max_wheel_speed:.3f} "
          f"rad/s, acceleration {law.max_wheel_accel}, status {law.status}, "
          f"{law.solve_seconds * 1e3:.1f} ms")
    run = problem.simulate(law)
    print(f"simulated: {run.stop_reason} after {run.duration:.3f} s, smallest gamma "
          f"{run.min_gamma}, largest wheel speed {run.max_wheel_speed:.3f} rad/s, largest "
          f"lateral error {run.max_lateral_error * 1e3:.1f} mm")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: pip install matplotlib for the figure")
        return
    out = sys.argv[1] if len(sys.argv) > 1 else "quickstart.png"
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6.5))
    a.plot(law.s, law.speed, label="time-optimal law")
    t = np.linspace(0.0, law.duration, 2000)
    a.plot(law.s_of_t(t), law.speed_at(t), ":", label="evaluated at times")
    a.set_xlabel("path arc length s (m)")
    a.set_ylabel("CoM speed (m/s)")
    a.set_title("Section V, robot 2: the time-optimal law (the sign law chatters between ticks below)")
    a.legend()
    b.plot(run.time, run.u_left, lw=0.6, label="left wheel")
    b.plot(run.time, run.u_right, lw=0.6, label="right wheel")
    b.axhline(limit, color="k", lw=0.5)
    b.axhline(-limit, color="k", lw=0.5)
    b.set_xlabel("time (s)")
    b.set_ylabel("wheel speed (rad/s)")
    b.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
