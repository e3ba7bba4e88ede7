"""The Python bindings against the command-line tool, and their contracts: errors naming the
field, the interpreter detached and thread-safe, bounded memory."""

import json
import os
import resource
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import diffdrive_refine as ddr

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "data"
OBJECTIVES = ["time_optimal", "minimal_warp", "global_rescale", "online_gamma"]


@pytest.fixture(scope="session")
def cli():
    """The CLI binary: `DDR_CLI`, else the workspace's release build (built if missing)."""
    path = Path(os.environ.get("DDR_CLI", ROOT / "target" / "release" / "diffdrive-refine"))
    if not path.exists():
        # Said on the terminal, past pytest's capture: the first build takes minutes.
        sys.__stderr__.write(
            f"\n{path} is missing: building it (cargo build --release --bin diffdrive-refine)"
            " for the tests that run the CLI; set DDR_CLI to use another binary\n"
        )
        subprocess.run(
            ["cargo", "build", "--release", "--bin", "diffdrive-refine"], cwd=ROOT, check=True
        )
    return path


def valid():
    """The problem the CLI's malformed-file test mutates (the same file)."""
    return json.loads((ROOT / "tests" / "data" / "valid_problem.json").read_text())


def with_(v, path, new):
    v = json.loads(json.dumps(v))
    cur = v
    for key in path[:-1]:
        cur = cur[key]
    cur[path[-1]] = new
    return json.dumps(v)


def close(a, b, tol=1e-12):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b)))


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("name", ["section_v_robot2.json", "figure_eight.json", "composite.json"])
def test_every_objective_equals_the_cli(cli, tmp_path, name, objective):
    text = json.loads((EXAMPLES / name).read_text())
    text["objective"] = objective
    if objective == "minimal_warp":
        # A desired law the acceleration limit allows, so that the QPs settle quickly.
        text["limits"].pop("wheel_accel", None)
    problem_file = tmp_path / "problem.json"
    problem_file.write_text(json.dumps(text))
    out = tmp_path / "out.json"
    run = subprocess.run(
        [str(cli), "refine", str(problem_file), "-o", str(out)], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    want = json.loads(out.read_text())
    got = ddr.load_problem(problem_file).refine()
    for key in ["t", "s", "sigma", "speed"]:
        assert close(getattr(got, key), want[key]), key
    assert close(got.duration, want["duration"])
    assert close(got.max_wheel_speed, want["max_wheel_speed"])
    if want["max_wheel_accel"] is None:
        assert got.max_wheel_accel is None
    else:
        assert close(got.max_wheel_accel, want["max_wheel_accel"])
    assert got.status == want["status"] and got.objective == want["objective"] == objective
    # Warnings: the file's objects, with the text as `message`.
    assert [{k: v for k, v in w.items() if k != "message"} for w in got.warnings] == want["warnings"]
    assert all(isinstance(w["message"], str) and w["kind"] for w in got.warnings)
    assert got.problem_hash == want["problem_hash"]
    # The law's own file is the CLI's, but for the solve time.
    mine = json.loads(got.to_json())
    mine.pop("solve_seconds"), want.pop("solve_seconds")
    assert mine.keys() == want.keys()


def test_keyword_problem_equals_its_file(tmp_path):
    pts = np.c_[np.linspace(0.0, 2.0, 40), 0.3 * np.sin(np.linspace(0.0, 3.0, 40))]
    robot = ddr.Robot.table_i()
    p = ddr.problem(robot, ddr.points(pts), 10.0, wheel_accel=40.0, heading=0.2, speed=0.3)
    f = tmp_path / "p.json"
    f.write_text(json.dumps({
        "robot": {"wheel_radius": robot.wheel_radius, "com_distance": robot.com_distance,
                  "phi": robot.phi},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "start": {"heading": 0.2},
        "controller": {},
        "path": {"points": pts.tolist()},
        "timing": {"speed": 0.3},
        "objective": "time_optimal",
        "strict": True,
    }))
    q = ddr.load_problem(f)
    assert p.hash == q.hash
    assert close(p.refine().t, q.refine().t, 0.0)


def test_omitted_heading_is_the_steady_one_and_the_period_reaches_the_file(tmp_path):
    pts = np.c_[np.linspace(0.0, 2.0, 40), 0.3 * np.sin(np.linspace(0.0, 3.0, 40))]
    robot = ddr.Robot.table_i()
    p = ddr.problem(robot, ddr.points(pts), 10.0, wheel_accel=40.0, period=2e-3)
    f = tmp_path / "p.json"
    f.write_text(json.dumps({
        "robot": {"wheel_radius": robot.wheel_radius, "com_distance": robot.com_distance,
                  "phi": robot.phi},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "controller": {"period": 2e-3},
        "path": {"points": pts.tolist()},
        "timing": {"speed": 0.3},
    }))
    q = ddr.load_problem(f)
    assert close(p.refine().t, q.refine().t, 0.0)
    assert [w["kind"] for w in p.warnings] == ["coarse_grid"]
    # Facing along the path the robot turns round first, and is told so.
    tangent = float(np.arctan2(pts[1, 1] - pts[0, 1], pts[1, 0] - pts[0, 0]))
    along = ddr.problem(robot, ddr.points(pts), 10.0, wheel_accel=40.0, heading=tangent + 0.3)
    assert [w["kind"] for w in along.warnings] == ["start_turns_round", "coarse_grid"]
    assert along.refine().duration > p.refine().duration


def test_spacing_defaults_to_graded_and_uniform_is_kept(tmp_path):
    text = json.loads((EXAMPLES / "section_v_robot2.json").read_text())
    graded = ddr.Problem.from_json(json.dumps(text))
    uniform = ddr.Problem.from_json(json.dumps({**text, "spacing": "uniform"}))
    assert (graded.spacing, uniform.spacing) == ("graded", "uniform")
    g, u = graded.refine(), uniform.refine()
    assert len(g.sigma) == len(u.sigma)
    # Uniform: equal segments (a corner may add a node); graded: not.
    du = np.diff(u.sigma)
    assert np.median(np.abs(du - np.median(du))) <= 1e-9 * u.sigma[-1]
    assert not close(g.sigma, u.sigma, 1e-6)


MALFORMED = [
    ("unknown_field", lambda: json.dumps({**valid(), "robot": {**valid()["robot"], "colour": "red"}}), "robot"),
    ("wrong_type", lambda: with_(valid(), ["limits", "wheel_speed"], "fast"), "limits.wheel_speed"),
    ("missing_field", lambda: json.dumps({**valid(), "robot": {"wheel_radius": 0.0346, "com_distance": 0.05}}), "robot"),
    ("nan", lambda: json.dumps(valid()).replace("0.63", "NaN"), "robot.phi"),
    ("infinite", lambda: json.dumps(valid()).replace("0.0346", "1e999"), "robot.wheel_radius"),
    ("negative_length", lambda: with_(valid(), ["robot", "com_distance"], -0.05), "robot.com_distance"),
    ("zero_radius", lambda: with_(valid(), ["robot", "wheel_radius"], 0.0), "robot.wheel_radius"),
    ("zero_limit", lambda: with_(valid(), ["limits", "wheel_speed"], 0.0), "limits.wheel_speed"),
    ("negative_accel", lambda: with_(valid(), ["limits", "wheel_accel"], -1.0), "limits.wheel_accel"),
    ("phi_range", lambda: with_(valid(), ["robot", "phi"], 1.7), "robot.phi"),
    ("one_point", lambda: with_(valid(), ["path"], {"points": [[0.0, 0.0]]}), "path.points"),
    ("all_points_repeated", lambda: with_(valid(), ["path"], {"points": [[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]}), "path.points"),
    ("zero_length_line", lambda: with_(valid(), ["path"], {"line": {"start": [1.0, 1.0], "end": [1.0, 1.0]}}), "path.line"),
    ("negative_arc_radius", lambda: with_(valid(), ["path"], {"arc": {"centre": [0.0, 0.0], "radius": -1.0, "start_angle": 0.0, "sweep": 1.0}}), "path.arc.radius"),
    ("times_not_increasing", lambda: with_(valid(), ["timing"], {"times": [0.0, 1.0, 1.0, 2.0]}), "timing.times"),
    ("times_count", lambda: with_(valid(), ["timing"], {"times": [0.0, 1.0]}), "timing.times"),
    ("zero_speed", lambda: with_(valid(), ["timing"], {"speed": 0.0}), "timing.speed"),
    ("bad_switching", lambda: with_(valid(), ["controller", "switching"], {"boundary_layer": 0.0}), "controller.switching"),
    ("bad_eta", lambda: with_(valid(), ["controller", "eta"], 2.0), "controller.eta"),
    ("bad_objective", lambda: with_(valid(), ["objective"], "fastest"), "objective"),
    ("bad_spacing", lambda: with_(valid(), ["spacing"], "logarithmic"), "spacing"),
    ("composite_gap", lambda: with_(valid(), ["path"], {"composite": [
        {"line": {"start": [0.0, 0.0], "end": [1.0, 0.0]}},
        {"line": {"start": [1.5, 0.0], "end": [2.0, 0.0]}}]}), "path.composite[1]"),
    ("margin", lambda: with_(valid(), ["limits", "margin"], 1.5), "limits.margin"),
    ("infeasible_start_speed", lambda: with_(valid(), ["boundary"], {"start_speed": 5.0}), "boundary.start_speed"),
    ("not_json", lambda: '{"robot": ', "robot"),
    ("not_an_object", lambda: "[1, 2]", "(file)"),
]


@pytest.mark.parametrize("name,text,field", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_bad_input_raises_the_value_error_naming_the_field(name, text, field):
    with pytest.raises(ddr.ProblemError) as info:
        ddr.Problem.from_json(text()).refine()
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field.startswith(field), (err.field, str(err))
    assert str(err).startswith(err.field + ": ")


def test_bad_arguments_raise_too():
    with pytest.raises(ddr.ProblemError) as info:
        ddr.Robot(0.03, 0.05, 2.0)
    assert info.value.field == "phi"
    with pytest.raises(ddr.ProblemError) as info:
        ddr.points(np.zeros((3, 3)))
    assert info.value.field == "path.points"
    with pytest.raises(TypeError):
        ddr.Problem.from_json(42)
    p = ddr.Problem.from_json(json.dumps(valid()))
    with pytest.raises(ddr.ProblemError) as info:
        p.simulate(every=0)
    assert info.value.field == "every"
    other = ddr.Problem.from_json(with_(valid(), ["grid"], 100)).refine()
    with pytest.raises(ddr.ProblemError) as info:
        p.simulate(other)
    assert info.value.field == "timing"
    with pytest.raises(TypeError):
        p.refine().speed_at("soon")


def test_a_refined_law_simulated_needs_no_gamma():
    for name in ["section_v_robot2.json", "composite.json"]:
        p = ddr.load_problem(EXAMPLES / name)
        law = p.refine()
        run = p.simulate(law)
        assert run.arrived and run.stop_reason == "arrived", (name, run)
        assert np.all(run.gamma == 1.0) and run.min_gamma == 1.0
        assert len(run.time) == run.ticks
        # The log against the law: the run lasts what the law says, to a few ticks.
        assert abs(run.duration - law.duration) < 0.01 * law.duration
        # Within the robot's wheel-speed limit (the law keeps the default margin inside it).
        limit = json.loads((EXAMPLES / name).read_text())["limits"]["wheel_speed"]
        assert run.max_wheel_speed <= limit, (name, run.max_wheel_speed, limit)


def test_evaluation_on_arrays_matches_the_nodes():
    law = ddr.Problem.from_json(json.dumps(valid())).refine()
    assert close(law.sigma_of_t(law.t), law.sigma, 1e-9)
    assert close(law.s_of_t(law.t), law.s, 1e-6)
    mid = 0.5 * (law.t[1:] + law.t[:-1])
    v = law.speed_at(mid)
    assert v.shape == mid.shape and np.all(v >= 0.0)
    assert law.speed_at(float(law.t[3])) == pytest.approx(law.speed[3], rel=1e-9, abs=1e-12)


def test_two_threads_give_what_one_after_the_other_gives():
    problems = [ddr.load_problem(EXAMPLES / n) for n in ["figure_eight.json", "composite.json"]]
    alone = [p.refine() for p in problems]
    out = [None, None]

    def work(i):
        out[i] = problems[i].refine()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, out):
        assert close(a.t, b.t, 0.0) and close(a.speed, b.speed, 0.0)
    many = ddr.refine_many(problems * 3, threads=2)
    for i, r in enumerate(many):
        assert close(r.t, alone[i % 2].t, 0.0)


def test_refine_many_names_the_failing_problem():
    good = ddr.Problem.from_json(json.dumps(valid()))
    bad = ddr.Problem.from_json(with_(valid(), ["boundary"], {"start_speed": 5.0}))
    with pytest.raises(ddr.ProblemError) as info:
        ddr.refine_many([good, bad])
    assert info.value.field == "problems[1].boundary.start_speed"
    with pytest.raises(TypeError):
        ddr.refine_many([good, "not a problem"])


def rss_kb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def test_repeated_calls_do_not_grow_memory():
    p = ddr.Problem.from_json(json.dumps(valid()))
    for _ in range(50):
        p.refine().t
    before = rss_kb()
    for _ in range(1000):
        law = p.refine()
        law.t, law.speed_at(law.t)
        try:
            ddr.Problem.from_json(with_(valid(), ["robot", "phi"], 1.7))
        except ddr.ProblemError:
            pass
    grown = rss_kb() - before
    assert grown < 20_000, f"resident memory grew by {grown} kB over 1000 calls"


def test_robot_figures():
    r = ddr.Robot.table_i()
    smin, smax = r.singular_values()
    assert smin < smax
    t1, t2, tight = r.speed_bounds(10.0)
    assert tight == pytest.approx(r.wheel_radius * 10.0 * np.sin(r.phi), rel=1e-12)
    assert t2 <= tight <= t1
    # The exact set: at its largest speed in a direction the larger wheel is at the limit.
    v = r.max_speed(10.0, 0.4, 1.0)
    ul, ur = r.wheel_speeds(0.4, v * np.cos(1.0), v * np.sin(1.0))
    assert max(abs(ul), abs(ur)) == pytest.approx(10.0, rel=1e-9)
    verdicts = ddr.check(ddr.Problem.from_json(json.dumps(valid())))
    assert "tight_disc" in verdicts


def test_the_shared_law_is_no_faster_than_its_slowest_robot():
    robot = ddr.Robot.table_i()
    kw = dict(wheel_accel=40.0, heading=0.0, grid=400)
    inner = ddr.problem(robot, ddr.arc((0.0, 0.0), 1.0, -np.pi / 2, 1.5), 10.0, **kw)
    outer = ddr.problem(robot, ddr.arc((0.0, 0.0), 1.5, -np.pi / 2, 1.5), 10.0, **kw)
    alone = [p.refine().duration for p in (inner, outer)]
    law = ddr.shared_time_optimal([inner, outer], segments=400, strict=True)
    assert law.duration >= max(alone) * (1 - 1e-3), (law.duration, alone)
    assert law.max_wheel_speed <= 10.0 and law.max_wheel_accel <= 40.0
    assert law.p[0] == 0.0 and law.p[-1] == pytest.approx(1.0)
    assert len(law.sigma) == 2 and all(len(s) == len(law.t) for s in law.sigma)
    # In step: both at the same fraction of their (closed-loop) travel at every node.
    f0, f1 = law.sigma[0] / law.sigma[0][-1], law.sigma[1] / law.sigma[1][-1]
    assert np.max(np.abs(f0 - f1)) < 0.02
    other = ddr.problem(robot, ddr.arc((0.0, 0.0), 1.5, -np.pi / 2, 1.5), 8.0, **kw)
    with pytest.raises(ddr.ProblemError) as info:
        ddr.shared_time_optimal([inner, other])
    assert info.value.field == "problems[1].limits"
    # The grid is bounded before any work: a million segments asked 13 GB and aborted.
    for too_many in (-1, 0, 20_001, 10**6, 10**7):
        with pytest.raises(ddr.ProblemError) as info:
            ddr.shared_time_optimal([inner, outer], segments=too_many)
        assert info.value.field == "segments", info.value
        assert "[1, 20000]" in str(info.value)
    slow = ddr.problem(robot, ddr.arc((0.0, 0.0), 1.5, -np.pi / 2, 1.5), 10.0, period=2e-3, **kw)
    with pytest.raises(ddr.ProblemError) as info:
        ddr.shared_time_optimal([inner, slow])
    assert info.value.field == "problems[1].controller.period"


def test_a_robot_by_its_dimensions_is_the_papers_robot():
    r = ddr.Robot.from_dimensions(0.0346, 0.08, 0.03)
    assert r.com_distance == pytest.approx(0.05, abs=1e-15)
    assert r.phi == pytest.approx(np.arctan2(0.03, 0.04), abs=1e-15)
    with pytest.raises(ddr.ProblemError) as info:
        ddr.Robot.from_dimensions(0.0346, -0.08, 0.03)
    assert info.value.field == "track_width"


def test_numpy_values_are_numbers_and_non_finite_ones_are_named():
    """numpy scalars and arrays are taken as the numbers and lists they hold (the same
    problem, to the last bit); NaN and infinities are refused by their field."""
    robot = ddr.Robot.table_i()
    pts = np.column_stack([np.linspace(0.0, 3.0, 7), 0.2 * np.sin(np.linspace(0.0, 3.0, 7))])
    plain = ddr.problem(robot, ddr.points(pts), 10.0, wheel_accel=40.0, grid=100, speed=0.3)
    numpy = ddr.problem(
        robot,
        ddr.points(pts),
        np.float32(10.0),
        wheel_accel=np.float64(40.0),
        grid=np.int64(100),
        speed=np.float64(0.3),
        position=np.array([0.0, 0.0]),
    )
    a, b = plain.refine(), numpy.refine()
    assert a.duration == b.duration
    for value, field in [
        (dict(wheel_accel=float("nan")), "limits.wheel_accel"),
        (dict(speed=np.float64("inf")), "timing.speed"),
        (dict(margin=-float("inf")), "limits.margin"),
    ]:
        with pytest.raises(ddr.ProblemError) as info:
            ddr.problem(robot, ddr.points(pts), 10.0, **value)
        assert info.value.field == field, (info.value.field, str(info.value))
        assert "finite" in str(info.value)


def test_python_arguments_are_named_when_wrong():
    """Each wrong argument raises ProblemError with the name the Python caller used."""
    robot = ddr.Robot.table_i()
    p = ddr.problem(robot, ddr.points(np.array([[0.0, 0.0], [1.0, 0.2], [2.0, 0.0]])), 10.0,
                    wheel_accel=40.0)
    law = p.refine()
    cases = [
        (lambda: ddr.shared_time_optimal([p]), "members", "robots"),
        (lambda: ddr.Problem.from_json("{"), "(file)", "EOF"),
        (lambda: law.speed_at(float("nan")), "t", "finite"),
        (lambda: law.speed_at(np.array([0.0, np.inf])), "t", "finite"),
        (lambda: p.simulate(max_time=-1.0), "max_time", "max_time"),
        (lambda: p.simulate(every=-1), "every", "at least 1"),
        (lambda: ddr.refine_many([p], threads=-2), "threads", "at least 1"),
    ]
    for call, field, text in cases:
        with pytest.raises(ddr.ProblemError) as info:
            call()
        assert info.value.field == field, (info.value.field, str(info.value))
        assert text in str(info.value), str(info.value)
        assert "--max-time" not in str(info.value)


def _schema_keys(schema):
    """The keys of the problem file's schema, two levels deep (``robot.phi``, ``path.csv``)."""
    defs = schema.get("$defs", {})

    def resolve(node):
        while True:
            if "$ref" in node:
                node = defs[node["$ref"].split("/")[-1]]
            elif "anyOf" in node or "oneOf" in node:
                options = [n for n in node.get("anyOf", node.get("oneOf")) if n.get("type") != "null"]
                if len(options) != 1:
                    return node
                node = options[0]
            else:
                return node

    keys = set()
    for key, sub in schema["properties"].items():
        keys.add(key)
        for inner in resolve(sub).get("properties", {}):
            keys.add(f"{key}.{inner}")
    return keys


def test_every_key_of_the_problem_file_reaches_problem():
    """Each key of the problem file's schema (``diffdrive-refine schema``) has its argument
    in ``problem()`` or a path helper (the robot's keys through the ``Robot``), so a key added
    to the file without one fails here; ``spacing`` reaches the grid."""
    import inspect

    keys = _schema_keys(ddr.schema())
    arguments = {
        "robot": "robot", "robot.wheel_radius": "robot", "robot.com_distance": "robot",
        "robot.phi": "robot", "robot.track_width": "robot", "robot.point_ahead": "robot",
        "limits": "wheel_speed", "limits.wheel_speed": "wheel_speed",
        "limits.wheel_accel": "wheel_accel", "limits.margin": "margin",
        "start": "position", "start.heading": "heading", "start.position": "position",
        "controller": "eta", "controller.eta": "eta", "controller.switching": "boundary_layer",
        "controller.period": "period", "timing": "speed", "boundary": "start_speed",
        "boundary.start_speed": "start_speed", "boundary.end_speed": "end_speed",
        "boundary.free": "free_ends", "objective": "objective", "grid": "grid",
        "spacing": "spacing", "strict": "strict", "path": "path",
    }
    helpers = {
        "path.points": ("points", "xy"), "path.csv": ("csv", "file"),
        "path.columns": ("csv", "columns"), "path.ros_path": ("ros_path", "file"),
        "path.line": ("line", "start"), "path.arc": ("arc", "centre"),
        "path.composite": ("composite", "pieces"), "path.closed": ("points", "closed"),
        "path.laps": ("points", "laps"),
    }
    assert keys == set(arguments) | set(helpers), keys ^ (set(arguments) | set(helpers))
    taken = inspect.signature(ddr.problem).parameters
    for key, name in arguments.items():
        assert name in taken, f"{key}: problem() has no {name}"
    for key, (helper, name) in helpers.items():
        assert name in inspect.signature(getattr(ddr, helper)).parameters, f"{key}: {helper}() has no {name}"
    robot = ddr.Robot.table_i()
    path = ddr.line((0.0, 0.0), (2.0, 0.0))
    uniform = ddr.problem(robot, path, 10.0, wheel_accel=40.0, grid=200, spacing="uniform")
    assert uniform.spacing == "uniform"
    graded = ddr.problem(robot, path, 10.0, wheel_accel=40.0, grid=200)
    assert graded.spacing == "graded"
    with pytest.raises(ddr.ProblemError) as info:
        ddr.problem(robot, path, 10.0, spacing="random")
    assert info.value.field == "spacing", info.value


def _numpy_values(value, k=[0]):
    """``value`` with its numbers as numpy scalars (float64, float32 where exact, int64) and
    its lists of numbers as arrays."""
    if isinstance(value, dict):
        return {key: _numpy_values(v) for key, v in value.items()}
    if isinstance(value, list):
        if value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return np.array(value, dtype=float)
        if value and all(isinstance(v, list) for v in value) and all(
            isinstance(x, (int, float)) for v in value for x in v
        ) and len({len(v) for v in value}) == 1:
            return np.array(value, dtype=float)
        return [_numpy_values(v) for v in value]
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return np.int64(value)
    if isinstance(value, float):
        k[0] += 1
        if k[0] % 2 and float(np.float32(value)) == value:
            return np.float32(value)
        return np.float64(value)
    return value


def _as_json(text):
    try:
        return json.loads(text)
    except ValueError:
        return None


# The malformed problems that are JSON (a dict, or for one, a list that is not one).
AS_VALUES = [m for m in MALFORMED if _as_json(m[1]()) is not None]


@pytest.mark.parametrize("name,text,field", AS_VALUES, ids=[m[0] for m in AS_VALUES])
def test_malformed_problems_with_numpy_values_name_the_same_field(name, text, field):
    """The malformed problems above, their numbers given as numpy scalars and arrays, are
    refused by the same field."""
    file = json.loads(text())
    if not isinstance(file, dict):
        with pytest.raises(ddr.ProblemError) as info:
            ddr.from_dict(file)
        assert info.value.field == field
        return
    with pytest.raises(ddr.ProblemError) as info:
        ddr.from_dict(_numpy_values(file)).refine()
    assert info.value.field.startswith(field), (info.value.field, str(info.value))


def _oval(n):
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.c_[6.0 * np.cos(a) + 0.8 * np.sin(2 * a), 3.0 * np.sin(a)]


def test_csv_and_ros_paths_and_closed_tracks(tmp_path):
    """A CSV and a ROS path give the law of their points; a problem file finds its CSV
    beside it; a closed track's flying lap starts and ends at one speed."""
    robot = ddr.Robot.from_dimensions(0.0346, 0.1, 0.05)
    pts = np.c_[np.linspace(0.0, 4.0, 80), 0.5 * np.sin(np.linspace(0.0, 4.0, 80))]
    (tmp_path / "plan.csv").write_text(
        "# planner output\nx,y,cost\n" + "".join(f"{float(x)!r},{float(y)!r},1\n" for x, y in pts)
    )
    poses = "".join(
        f"- pose:\n    position: {{x: {float(x)!r}, y: {float(y)!r}, z: 0.0}}\n    orientation: {{x: 0, y: 0, z: 0, w: 1}}\n"
        for x, y in pts
    )
    (tmp_path / "plan.yaml").write_text("header:\n  frame_id: map\nposes:\n" + poses + "---\n")
    base = ddr.problem(robot, ddr.points(pts), 20.0, wheel_accel=40.0, heading=3.0).refine()
    by_csv = ddr.problem(robot, ddr.csv(tmp_path / "plan.csv"), 20.0, wheel_accel=40.0, heading=3.0).refine()
    assert close(base.t, by_csv.t, 1e-12)
    ros = ddr.problem(robot, ddr.ros_path(tmp_path / "plan.yaml"), 20.0, wheel_accel=40.0)
    assert close(ros.refine().t, ddr.problem(robot, ddr.points(pts), 20.0, wheel_accel=40.0, heading=0.0).refine().t, 1e-12)
    (tmp_path / "p.json").write_text(json.dumps({
        "robot": {"wheel_radius": 0.0346, "track_width": 0.1, "point_ahead": 0.05},
        "limits": {"wheel_speed": 20.0, "wheel_accel": 40.0},
        "start": {"heading": 3.0},
        "path": {"csv": "plan.csv"},
    }))
    assert close(ddr.load_problem(tmp_path / "p.json").refine().t, base.t, 1e-12)
    with pytest.raises(ddr.ProblemError) as info:
        ddr.problem(robot, ddr.csv(tmp_path / "plan.csv", columns=["x", "z"]), 20.0)
    assert info.value.field == "path.csv" and "no column `z`" in str(info.value)
    fly = ddr.problem(robot, ddr.points(_oval(120), closed=True), 20.0, wheel_accel=40.0,
                      objective="flying_lap", grid=400).refine()
    assert fly.speed[0] > 0.1 and fly.speed[0] == pytest.approx(fly.speed[-1], rel=1e-12)
    with pytest.raises(ddr.ProblemError) as info:
        ddr.problem(robot, ddr.points(pts), 20.0, objective="minimal_warp")
    assert info.value.field == "timing"


def test_trajectory_arrays_are_the_cli_trajectory(tmp_path, cli):
    """``Refined.trajectory()`` holds the columns ``refine --trajectory`` writes, to the last
    bit, and the wheel speeds are within the limit."""
    robot = ddr.Robot.table_i()
    pts = np.c_[np.linspace(0.0, 3.0, 60), 0.4 * np.sin(np.linspace(0.0, 3.0, 60))]
    p = ddr.problem(robot, ddr.points(pts), 10.0, wheel_accel=40.0, heading=3.0)
    law = p.refine()
    traj = law.trajectory(rate=200.0)
    assert traj["t"][0] == 0.0 and traj["t"][-1] == law.duration
    assert np.all(np.abs(traj["u_left"]) <= 10.0) and np.all(np.abs(traj["u_right"]) <= 10.0)
    f = tmp_path / "p.json"
    f.write_text(json.dumps({
        "robot": {"wheel_radius": robot.wheel_radius, "com_distance": robot.com_distance, "phi": robot.phi},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "start": {"heading": 3.0},
        "path": {"points": pts.tolist()},
    }))
    out = tmp_path / "traj.csv"
    subprocess.run([cli, "refine", str(f), "-o", str(tmp_path / "law.json"), "--trajectory", str(out), "--rate", "200"], check=True)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    names = ["t", "s", "x", "y", "heading", "v", "omega", "u_left", "u_right"]
    for i, name in enumerate(names):
        assert close(rows[:, i], traj[name], 0.0), name
    with pytest.raises(ddr.ProblemError) as info:
        law.trajectory(rate=0.0)
    assert info.value.field == "rate"
