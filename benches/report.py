#!/usr/bin/env python3
"""The benchmark report's produced part: every criterion bench of the workspace with its
median, and the ratios to the baselines named below, measured in one run.

    python3 benches/report.py run     # runs every bench (about 6 minutes), then writes
    python3 benches/report.py write   # writes from the figures criterion stored last
    python3 benches/report.py check   # CI: the report lists exactly the benches there are,
                                      # and no measured figure lives outside the report

`write` replaces the part of BENCHMARKS.md between the two markers below; the rest of the
report (what is measured how, the comparisons with toppra and the CLI end to end) is
written by hand with the commands that produce it.
"""

import datetime
import json
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
REPORT = ROOT / "BENCHMARKS.md"
CRITERION = ROOT / "target" / "criterion"
BEGIN = "<!-- begin: produced by benches/report.py, do not edit by hand -->"
END = "<!-- end: produced by benches/report.py -->"
RUN = ["cargo", "bench", "--workspace", "--bench", "*", "--", "--warm-up-time", "1", "--measurement-time", "2"]

# A figure and the baseline it is read against, both from the same run.
RATIOS = [
    (f"minimal_warp/warp/{limits}/{n}", f"minimal_warp/time_optimal/{limits}/{n}",
     f"minimal warp, {what}, against the time-optimal solve of the same problem (N = {n})")
    for limits, what in [("speed_limits", "speed limits only"),
                         ("speed_and_accel_limits", "with an acceleration limit")]
    for n in (1000, 10000)
] + [
    ("starts/facing_along/end_to_end/graded/1000", "starts/steady/end_to_end/graded/1000",
     "end to end facing along the path, against the steady start (N = 1000)"),
    ("starts/facing_along/end_to_end/graded/10000", "starts/steady/end_to_end/graded/10000",
     "end to end facing along the path, against the steady start (N = 10000)"),
] + [
    (f"peer/{path}/{start}/{ours}/{n}", f"peer/{path}/{start}/{theirs}/{n}",
     f"{what}, {path_what} from {start_what} (N = {n})")
    for ours, theirs, what in [
        ("ours_end_to_end", "copp_build_and_solve",
         "ours end to end against copp building its constraints from the wheel path and solving"),
        ("ours_given_problem", "copp_solve", "ours given the problem against copp's solve"),
    ]
    for path, path_what in [("s_curve_12m", "12 m S-curve"), ("track_50m", "50 m kinked track")]
    for start, start_what in [("steady", "the steady heading"), ("facing_along", "facing along")]
    for n in (1000, 10000)
]


def defined_benches():
    """The bench ids the workspace's benches define now (criterion's `--list`)."""
    run = subprocess.run(["cargo", "bench", "--workspace", "--bench", "*", "--", "--list"],
                         cwd=ROOT, capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"the benches do not build or list:\n{run.stderr[-2000:]}")
    out = run.stdout
    return sorted(line[: -len(": benchmark")] for line in out.splitlines()
                  if line.endswith(": benchmark"))


def stored_figures():
    """Criterion's last median (ns) and its 95 % interval per bench id."""
    figures = {}
    for bench in CRITERION.glob("**/new/benchmark.json"):
        full_id = json.loads(bench.read_text())["full_id"]
        est = json.loads((bench.parent / "estimates.json").read_text())["median"]
        ci = est["confidence_interval"]
        figures[full_id] = (est["point_estimate"], ci["lower_bound"], ci["upper_bound"],
                            (bench.parent / "estimates.json").stat().st_mtime)
    return figures


def duration(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("us", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def produced(ids, figures):
    missing = [i for i in ids if i not in figures]
    if missing:
        sys.exit(f"no stored figure for {len(missing)} benches (first: {missing[0]}): "
                 "run `python3 benches/report.py run`")
    when = max(figures[i][3] for i in ids)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    # Changes to what was measured, not to the report.
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                            "src", "benches/*.rs", "examples/common", "Cargo.toml", "Cargo.lock"],
                           cwd=ROOT, capture_output=True, text=True).stdout.strip()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                if line.startswith("model name")), "unknown CPU") \
        if os.path.exists("/proc/cpuinfo") else "unknown CPU"
    lines = [
        BEGIN,
        "## Every bench",
        "",
        f"`{' '.join(a if a != '*' else repr(a) for a in RUN)}` (through `python3 benches/report.py run`) on {cpu}, "
        f"{os.cpu_count()} cores, finished {datetime.datetime.fromtimestamp(when):%Y-%m-%d %H:%M}, "
        f"at commit {commit}{' with changes not committed' if dirty else ''}. "
        "Criterion's median and its 95 % interval.",
        "",
        "| bench | median | 95 % interval |",
        "|---|---|---|",
    ]
    for i in ids:
        m, lo, hi, _ = figures[i]
        lines.append(f"| `{i}` | {duration(m)} | {duration(lo)} - {duration(hi)} |")
    lines += ["", "Ratios measured in the same run:", "", "| what | ratio |", "|---|---|"]
    for num, den, what in RATIOS:
        if num in figures and den in figures:
            lines.append(f"| {what} | {figures[num][0] / figures[den][0]:.2f}x |")
    lines.append(END)
    return "\n".join(lines)


def report_parts():
    text = REPORT.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        sys.exit(f"{REPORT.name}: needs one produced part between `{BEGIN}` and `{END}`")
    a, b = text.index(BEGIN), text.index(END) + len(END)
    return text[:a], text[a:b], text[b:]


def write():
    head, _, tail = report_parts()
    REPORT.write_text(head + produced(defined_benches(), stored_figures()) + tail)
    print(f"wrote {REPORT.relative_to(ROOT)}")


# Where a measured figure would rot: the crate's sources and the user-facing docs. A time
# with a word that says it was measured (a control period of 1 ms is a setting, not a figure).
OUTSIDE = ["README.md", "FORMAT.md", "src", "python/python", "python/README.md"]
MEASURED = re.compile(r"\b(took|takes|costs?|measured|median|faster|slower)\b[^.]*?"
                      r"\b\d+(\.\d+)?\s?(ms|us|µs|ns)\b"
                      r"|\b\d+(\.\d+)?\s?(ms|us|µs|ns)\b[^.]*?\b(took|measured|median)\b",
                      re.IGNORECASE)


def check():
    problems = []
    _, part, _ = report_parts()
    listed = re.findall(r"^\| `([^`]+)` \|", part, re.MULTILINE)
    ids = defined_benches()
    for i in sorted(set(ids) - set(listed)):
        problems.append(f"bench `{i}` is not in the report")
    for i in sorted(set(listed) - set(ids)):
        problems.append(f"the report lists `{i}`, which no bench defines")
    for place in OUTSIDE:
        path = ROOT / place
        files = sorted(path.rglob("*.rs")) + sorted(path.rglob("*.py")) if path.is_dir() \
            else [path] if path.exists() else []
        for f in files:
            for n, line in enumerate(f.read_text().splitlines(), 1):
                if MEASURED.search(line):
                    problems.append(f"{f.relative_to(ROOT)}:{n}: a measured figure outside "
                                    f"the report: {line.strip()}")
    for p in problems:
        print(p)
    if problems:
        sys.exit(f"{REPORT.name}: {len(problems)} problems (`python3 benches/report.py run` "
                 "rewrites the produced part)")
    print(f"{REPORT.name}: {len(ids)} benches listed, no figure outside the report")


if __name__ == "__main__":
    verb = sys.argv[1] if len(sys.argv) > 1 else ""
    if verb == "run":
        subprocess.run(RUN, cwd=ROOT, check=True)
        write()
    elif verb == "write":
        write()
    elif verb == "check":
        check()
    else:
        sys.exit(__doc__)
