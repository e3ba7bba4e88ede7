//! Robustness of the problem file and the command-line tool: bounded work, arrival checked,
//! corners and the unstable heading, outputs written only on success, finite output, errors
//! that name their field, refined-law files checked against their problem, and a fuzz test of
//! mutated problem files through the same code as the tool.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use diffdrive_refine::{
    front::{tool, Problem, ProblemError},
    refine::{SolveStatus, MAX_GRID},
    sim::StopReason,
    warning::Warning,
};
use proptest::prelude::*;
use serde_json::{json, Value};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_diffdrive-refine"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ddr-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn file(name: &str, v: &Value) -> PathBuf {
    let f = tmp(name);
    std::fs::write(&f, v.to_string()).expect("write");
    f
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn s(p: &std::path::Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A small, valid problem: a spline, accelerations limited, a start off the path.
fn valid() -> Value {
    json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "start": {"heading": 3.0, "position": [0.0, 0.02]},
        "path": {"points": [[0.0, 0.0], [0.5, 0.2], [1.0, 0.0], [1.5, -0.1]]},
        "timing": {"speed": 0.3},
        "grid": 200
    })
}

fn with(mut v: Value, path: &[&str], new: Value) -> Value {
    let mut cur = &mut v;
    for key in &path[..path.len() - 1] {
        cur = &mut cur[*key];
    }
    cur[path[path.len() - 1]] = new;
    v
}

fn parse(v: &Value) -> Result<Problem, ProblemError> {
    Problem::from_json(&v.to_string())
}

/// The error of parsing and refining `v`, which must fail.
fn refine_error(v: &Value) -> ProblemError {
    match parse(v).and_then(|p| tool::refine(&p).map(|_| ())) {
        Err(e) => e,
        Ok(()) => panic!("expected an error for {v}"),
    }
}

fn lines(a: [f64; 2], pts: &[[f64; 2]]) -> Value {
    let mut prev = a;
    let mut pieces = vec![];
    for &p in pts {
        pieces.push(json!({"line": {"start": prev, "end": p}}));
        prev = p;
    }
    json!({"composite": pieces})
}

// ---- 1. Limits on work ---------------------------------------------------------------------

#[test]
fn work_a_file_can_ask_for_is_bounded() {
    let e = parse(&with(valid(), &["grid"], json!(10_000_000u64))).expect_err("grid too large");
    assert_eq!(e.path, "grid");
    assert!(e.message.contains(&MAX_GRID.to_string()), "{e}");
    assert!(e.message.contains("10000000"), "{e}");
    let many: Vec<[f64; 2]> = (0..200_001).map(|i| [i as f64 * 1e-3, 0.0]).collect();
    let e = parse(&with(valid(), &["path"], json!({ "points": many }))).expect_err("too many");
    assert_eq!(e.path, "path");
    assert!(e.message.contains("200001"), "{e}");

    // A desired speed of 1e-9 m/s asks for a 1.6e9 s simulation: refused at once, by name.
    let slow = with(valid(), &["timing"], json!({"speed": 1e-9}));
    let p = parse(&slow).expect("valid");
    let geo = tool::geometry(&p).expect("geometry");
    let e =
        tool::simulate(&p, &geo, None, tool::TimeLimit::cli(None), |_| {}).expect_err("too long");
    assert_eq!(e.path, "timing");
    assert!(e.message.contains("control periods"), "{e}");
    let e = tool::simulate(&p, &geo, None, tool::TimeLimit::cli(Some(1e9)), |_| {})
        .expect_err("too long");
    assert_eq!(e.path, "--max-time");
    // Sampled times of 1e9 s: the same, named by the timing.
    let huge = with(valid(), &["timing"], json!({"times": [0.0, 1e9, 2e9, 3e9]}));
    let p = parse(&huge).expect("valid");
    let geo = tool::geometry(&p).expect("geometry");
    let e =
        tool::simulate(&p, &geo, None, tool::TimeLimit::cli(None), |_| {}).expect_err("too long");
    assert_eq!(e.path, "timing", "{e}");
    let p = parse(&slow).expect("valid");
    let geo = tool::geometry(&p).expect("geometry");
    // ... and --max-time simulates a part of it, streamed: no record is kept.
    let mut ticks = 0usize;
    let (summary, reason) = tool::simulate(&p, &geo, None, tool::TimeLimit::cli(Some(0.5)), |_| {
        ticks += 1
    })
    .expect("a part");
    assert_eq!(reason, StopReason::TimeLimit);
    assert!(
        !summary.arrived && ticks == summary.ticks && ticks >= 499,
        "{summary:?}"
    );
}

#[test]
fn a_long_refined_law_is_simulated_to_its_end() {
    // 10 m at a desired 2 m/s (5 s) but 0.07 m/s allowed: the law takes about 30x the
    // desired time, and a time limit of 20x the desired timing used to cut it short.
    let v = json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 2.0, "wheel_accel": 40.0},
        "start": {"heading": 3.1},
        "path": {"line": {"start": [0.0, 0.0], "end": [10.0, 0.0]}},
        "timing": {"speed": 2.0},
        "grid": 2000
    });
    let p = parse(&v).expect("valid");
    let done = tool::refine(&p).expect("refined");
    assert!(done.file.duration > 30.0 * 5.0, "{}", done.file.duration);
    let law = tool::read_timing(
        &serde_json::to_string(&done.file).expect("json"),
        &p,
        &done.geometry,
    )
    .expect("law");
    let (summary, reason) = tool::simulate(
        &p,
        &done.geometry,
        Some(law),
        tool::TimeLimit::cli(None),
        |_| {},
    )
    .expect("simulated");
    assert_eq!(reason, StopReason::Arrived, "{summary:?}");
    assert!(
        summary.distance_to_end < 0.01 && summary.min_gamma == 1.0,
        "{summary:?}"
    );
}

// ---- 2. Arrival is checked -----------------------------------------------------------------

#[test]
fn a_robot_that_does_not_arrive_is_reported_so() {
    // 1 km beside a 2 m line: the projection is at the end at once.
    let far = json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0},
        "start": {"heading": 0.0, "position": [1.0, 1000.0]},
        "path": {"line": {"start": [0.0, 0.0], "end": [2.0, 0.0]}},
        "timing": {"speed": 0.3}
    });
    let f = file("far.json", &far);
    let log = tmp("far.csv");
    let out = run(&["simulate", s(&f), "-o", s(&log)]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(summary["arrived"], json!(false));
    assert_eq!(summary["stop"], json!("stopped_away"));
    let d = summary["distance_to_end"].as_f64().expect("number");
    assert!(d > 990.0, "{summary}");
    for key in [
        "max_lateral_error",
        "min_gamma",
        "max_wheel_speed",
        "max_wheel_accel",
    ] {
        assert!(summary[key].as_f64().is_some_and(f64::is_finite), "{key}");
    }
    assert!(
        log.exists(),
        "the log of a run that did not arrive is still written"
    );

    // A run that arrives exits 0 with the same summary.
    let ok = file("ok.json", &valid());
    let out = run(&["simulate", s(&ok), "-o", s(&tmp("ok.csv"))]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let summary: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(summary["arrived"], json!(true));
    assert_eq!(summary["stop"], json!("arrived"));
}

// ---- 3. Corners and the unstable heading -----------------------------------------------------

/// Composites of axis-aligned lines from several start headings, among them the heading's
/// unstable equilibrium (facing along the first line): refined with an acceleration limit,
/// the law simulated arrives with gamma = 1 at every tick, and when the robot did not follow
/// the geometry (driving straight on at a corner) it would not.
#[test]
fn corners_of_axis_aligned_lines_from_several_headings() {
    let square = lines([0.0, 0.0], &[[1.0, 0.0], [1.0, 1.0], [2.0, 1.0]]);
    let stair = lines(
        [0.0, 0.0],
        &[[0.1, 0.0], [0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.3, 0.2]],
    );
    let down = lines([0.0, 0.0], &[[0.0, -1.0], [1.0, -1.0]]);
    use std::f64::consts::{FRAC_PI_2, PI};
    for (name, path, along) in [
        ("square", &square, 0.0),
        ("stair", &stair, 0.0),
        ("down", &down, -FRAC_PI_2),
    ] {
        for heading in [along, along + 0.05, along + FRAC_PI_2, along + PI, 3.0] {
            let v = json!({
                "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
                "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
                "start": {"heading": heading},
                "path": path,
                "timing": {"speed": 0.3},
                "grid": 1000
            });
            let p = parse(&v).expect("valid");
            let near_equilibrium = (heading - along).abs() < 0.1;
            assert_eq!(
                p.warnings
                    .iter()
                    .any(|w| matches!(w, Warning::StartHeadingMoved { .. })),
                near_equilibrium,
                "{name} {heading}: {:?}",
                p.warnings
            );
            let done = tool::refine(&p).expect("refined");
            let law = tool::read_timing(
                &serde_json::to_string(&done.file).expect("json"),
                &p,
                &done.geometry,
            )
            .expect("law");
            let mut gamma: f64 = 1.0;
            let (summary, reason) = tool::simulate(
                &p,
                &done.geometry,
                Some(law),
                tool::TimeLimit::cli(None),
                |r| gamma = gamma.min(r.command.gamma),
            )
            .expect("simulated");
            assert_eq!(reason, StopReason::Arrived, "{name} {heading}: {summary:?}");
            assert_eq!(gamma, 1.0, "{name} {heading}: {summary:?}");
            // The law's duration is the simulated one: the controller followed the geometry.
            assert!(
                (summary.duration - done.file.duration).abs() < 0.05 * done.file.duration,
                "{name} {heading}: {} s simulated, {} s refined",
                summary.duration,
                done.file.duration
            );
        }
    }
}

// ---- 4. Outputs only on success --------------------------------------------------------------

#[test]
fn outputs_are_written_only_when_everything_succeeded() {
    let f = file("outputs.json", &valid());
    let missing = "/nonexistent-dir-ddr/x.svg";
    for (sub, extra) in [
        ("refine", vec!["--plot", missing]),
        ("refine", vec!["--csv", missing]),
        ("simulate", vec!["--plot", missing]),
    ] {
        let a = tmp(&format!("{sub}-{}.out", extra[0].trim_start_matches('-')));
        let _ = std::fs::remove_file(&a);
        let mut args = vec![sub, s(&f), "-o", s(&a)];
        args.extend(extra.iter().copied());
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {out:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(missing), "{stderr}");
        assert!(!a.exists(), "{args:?} wrote {}", a.display());
    }
    // A failure after the work leaves no file and no temporary file either.
    let bad = file(
        "outputs-bad.json",
        &with(valid(), &["boundary"], json!({"end_speed": 5.0})),
    );
    let a = tmp("outputs-bad.out");
    let out = run(&["refine", s(&bad), "-o", s(&a)]);
    assert_eq!(out.status.code(), Some(2));
    let left: Vec<_> = std::fs::read_dir(a.parent().expect("dir"))
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("outputs-bad.out"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

// ---- 5. Finite output, degenerate requests named -----------------------------------------

#[test]
fn degenerate_requests_are_errors_naming_their_field() {
    let line = json!({"line": {"start": [0.0, 0.0], "end": [2.0, 0.0]}});
    let on_line = |position: Value| {
        with(
            with(valid(), &["path"], line.clone()),
            &["start", "position"],
            position,
        )
    };
    let cases = [
        (
            "grid_one_with_accel",
            with(on_line(json!([0.0, 0.0])), &["grid"], json!(1)),
            "grid",
        ),
        ("start_at_end", on_line(json!([2.0, 0.0])), "start.position"),
        (
            "start_beyond_end",
            on_line(json!([5.0, 1.0])),
            "start.position",
        ),
        (
            "subnormal_radius",
            with(valid(), &["robot", "wheel_radius"], json!(1e-320)),
            "robot.wheel_radius",
        ),
        (
            "huge_heading",
            with(valid(), &["start", "heading"], json!(1e300)),
            "start.heading",
        ),
        (
            "tiny_speed_limit",
            with(valid(), &["limits", "wheel_speed"], json!(1e-320)),
            "limits.wheel_speed",
        ),
    ];
    for (name, v, field) in cases {
        let e = refine_error(&v);
        assert_eq!(e.path, field, "{name}: {e}");
    }
    // Text after the object is not ignored.
    for tail in [" garbage", " {}", "\n{\"robot\": 1}"] {
        let e = Problem::from_json(&format!("{}{tail}", valid())).expect_err("trailing text");
        assert_eq!(e.path, "(file)", "{e}");
        assert!(e.message.contains("after the problem object"), "{e}");
    }
}

#[test]
fn every_number_written_is_finite() {
    for objective in [
        "time_optimal",
        "minimal_warp",
        "global_rescale",
        "online_gamma",
    ] {
        let p = parse(&with(valid(), &["objective"], json!(objective))).expect("valid");
        let done = tool::refine(&p).expect("refined");
        let f = &done.file;
        for x in f.s.iter().chain(&f.sigma).chain(&f.t).chain(&f.speed) {
            assert!(x.is_finite(), "{objective}");
        }
        assert!(f.duration.is_finite() && f.max_wheel_speed.is_finite());
    }
}

// ---- 6. Every error starts with its field, the value and the bound ---------------------------

#[test]
fn errors_name_the_field_the_value_and_the_bound() {
    // A boundary speed the robot cannot reach: the value and the largest admissible one.
    let e = refine_error(&with(valid(), &["boundary"], json!({"end_speed": 5.0})));
    assert_eq!(e.path, "boundary.end_speed", "{e}");
    assert!(
        e.message
            .starts_with("5 m/s cannot be met: the largest admissible is"),
        "{e}"
    );
    let largest: f64 = e
        .message
        .split("admissible is ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .expect("a number");
    // ... and that largest one is admissible, a little more is not.
    let ok = with(
        valid(),
        &["boundary"],
        json!({"end_speed": largest * 0.999}),
    );
    assert!(tool::refine(&parse(&ok).expect("valid")).is_ok());
    let over = with(valid(), &["boundary"], json!({"end_speed": largest * 1.01}));
    assert_eq!(refine_error(&over).path, "boundary.end_speed");
    let e = refine_error(&with(valid(), &["boundary"], json!({"start_speed": 5.0})));
    assert_eq!(e.path, "boundary.start_speed", "{e}");

    // An eta with which the robot cannot reach the end (cos(eta) of progress per metre).
    let e = refine_error(&with(
        valid(),
        &["controller"],
        json!({"eta": std::f64::consts::FRAC_PI_2 - 1e-4, "switching": "sign"}),
    ));
    assert_eq!(e.path, "controller.eta", "{e}");
    assert!(e.message.contains("without reaching the end"), "{e}");

    // A boundary layer too thin for the path is the layer's fault, not the path's.
    let e = refine_error(&with(
        valid(),
        &["controller"],
        json!({"switching": {"boundary_layer": 1e-12}}),
    ));
    assert_eq!(e.path, "controller.switching.boundary_layer", "{e}");

    // A line from -1e300 to 1e300 is not of zero length: it is too long for the robot.
    let e = refine_error(&with(
        valid(),
        &["path"],
        json!({"line": {"start": [-1e300, 0.0], "end": [1e300, 0.0]}}),
    ));
    assert_eq!(e.path, "path", "{e}");
    assert!(!e.message.contains("zero length"), "{e}");

    // Missing and repeated keys are named by their own path.
    let mut missing = valid();
    missing["robot"]
        .as_object_mut()
        .expect("object")
        .remove("phi");
    assert_eq!(parse(&missing).expect_err("missing").path, "robot.phi");
    let twice = valid()
        .to_string()
        .replace("\"phi\":0.63", "\"phi\":0.63,\"phi\":0.5");
    let e = Problem::from_json(&twice).expect_err("duplicate");
    assert_eq!(e.path, "robot.phi", "{e}");
    // The schedule is missing only where the objective follows one.
    let mut no_timing = valid();
    no_timing.as_object_mut().expect("object").remove("timing");
    let p = parse(&no_timing).expect("time_optimal needs no schedule");
    assert!(p.desired.is_none());
    no_timing["objective"] = serde_json::json!("minimal_warp");
    let e = parse(&no_timing).expect_err("missing");
    assert_eq!(e.path, "timing", "{e}");
    assert!(e.message.starts_with("missing"), "{e}");

    // Every message the tool prints starts with a field path.
    let f = file(
        "eta.json",
        &with(
            valid(),
            &["controller"],
            json!({"eta": std::f64::consts::FRAC_PI_2 - 1e-4}),
        ),
    );
    let out = run(&["refine", s(&f)]);
    assert!(
        String::from_utf8_lossy(&out.stderr).starts_with("error: controller.eta: "),
        "{out:?}"
    );
}

/// A desired law a million times faster than the limits allow: the minimal warp is solved by
/// the interior point, from rest and to a nonzero end speed, within the limits.
#[test]
fn a_minimal_warp_far_from_the_limits_is_solved() {
    let eight = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/data/figure_eight.json"
    ))
    .expect("example");
    let eight: Value = serde_json::from_str(&eight).expect("json");
    // A desired 27 s against a fastest 1.2e6 s. From rest to rest the interior-point method
    // solves it: within the limits, and no faster than the fastest law.
    let v = with(
        with(eight, &["objective"], json!("minimal_warp")),
        &["limits", "wheel_accel"],
        json!(1e-9),
    );
    let done = tool::refine(&parse(&v).expect("valid")).expect("solved");
    assert_eq!(done.file.status, SolveStatus::Solved);
    assert!(done
        .file
        .max_wheel_accel
        .is_some_and(|a| a <= 1e-9 * (1.0 + 1e-9)));
    assert!(done.file.duration > 1e6, "{}", done.file.duration);
    // With a nonzero end speed too, from a start strictly inside every row (the fastest law
    // under lowered limits), where the Gauss-Newton QPs could not progress. (The message of
    // a solver that stops is tested in `tool`.)
    let v = with(v, &["boundary"], json!({"end_speed": 1e-7}));
    let done = tool::refine(&parse(&v).expect("valid")).expect("solved");
    assert_eq!(done.file.status, SolveStatus::Solved);
    assert_eq!(done.file.speed[done.file.speed.len() - 1], 1e-7);
    assert!(done
        .file
        .max_wheel_accel
        .is_some_and(|a| a <= 1e-9 * (1.0 + 1e-9)));
}

/// Valid extremes of scale are solved, within their limits, or rejected at once by name; a
/// robot dimension no robot has is refused with the range.
#[test]
fn extreme_scales_are_solved_within_their_limits() {
    for (field, value) in [
        ("wheel_radius", 1e6),
        ("com_distance", 1e30),
        ("wheel_radius", 1e-7),
    ] {
        let e = parse(&with(valid(), &["robot", field], json!(value))).expect_err("no robot");
        assert_eq!(e.path, format!("robot.{field}"), "{e}");
        assert!(e.message.contains("[1e-6, 1e3] m"), "{e}");
    }
    for (place, value) in [
        (["robot", "wheel_radius"], 1e3),
        (["limits", "wheel_speed"], 1e9),
        (["limits", "wheel_accel"], 1e-9),
        (["robot", "wheel_radius"], 1e-4),
        (["limits", "wheel_accel"], 1e9),
    ] {
        let v = with(valid(), &place, json!(value));
        let p = parse(&v).expect("valid");
        let f = match tool::refine(&p) {
            Ok(done) => done.file,
            // A wheel so fast that a 1 ms controller swings the heading wildly in one period:
            // refused by name, with the period that would work.
            Err(e) if e.path == "controller.period" => {
                assert!(
                    e.message.contains("longest period"),
                    "{place:?} {value}: {e}"
                );
                assert!(value >= 1e3, "{place:?} {value}: {e}");
                continue;
            }
            Err(e) => panic!("{place:?} {value}: {e}"),
        };
        assert!(
            f.duration.is_finite() && f.duration > 0.0,
            "{place:?} {value}"
        );
        let (um, am) = (p.limits.wheel_speed, p.limits.wheel_accel.expect("limited"));
        assert!(
            f.max_wheel_speed <= um * (1.0 + 1e-12),
            "{place:?} {value}: {f:?}"
        );
        assert!(
            f.max_wheel_accel.is_some_and(|a| a <= am * (1.0 + 1e-12)),
            "{place:?} {value}: {f:?}"
        );
    }
}

/// A 100,000-point path from a start facing along it (a heading transient, which used to
/// send the whole problem to the SOCP) is refined by the windowed pass.
#[test]
fn a_path_of_100000_points_is_refined() {
    let pts: Vec<[f64; 2]> = (0..100_000)
        .map(|i| {
            let x = i as f64 * 1.2e-4;
            [x, 0.2 * x.sin()]
        })
        .collect();
    let v = json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "start": {"heading": 0.4},
        "path": {"points": pts},
        "timing": {"speed": 0.3}
    });
    let p = parse(&v).expect("valid");
    assert_eq!(p.grid, 100_000);
    let f = tool::refine(&p).expect("refined").file;
    // Facing along the path (a heading transient as the robot turns round), and told so.
    assert!(
        matches!(
            f.warnings[..],
            [diffdrive_refine::warning::Warning::StartTurnsRound { .. }]
        ),
        "{:?}",
        f.warnings
    );
    assert_eq!(
        f.status,
        diffdrive_refine::refine::SolveStatus::Solved,
        "windows were needed"
    );
    assert!(f.max_wheel_speed <= 10.0 && f.max_wheel_accel.is_some_and(|a| a <= 40.0));
}

// ---- 7. Refined-law files carry their problem ------------------------------------------------

#[test]
fn timing_files_are_checked_against_their_problem() {
    let p = parse(&valid()).expect("valid");
    let done = tool::refine(&p).expect("refined");
    let good: Value = serde_json::to_value(&done.file).expect("json");
    assert_eq!(good["problem_hash"].as_str(), Some(p.hash.as_str()));
    let read = |v: &Value| tool::read_timing(&v.to_string(), &p, &done.geometry);
    assert!(read(&good).is_ok());
    // The same problem laid out differently has the same hash.
    let pretty = serde_json::to_string_pretty(&valid()).expect("json");
    assert_eq!(Problem::from_json(&pretty).expect("valid").hash, p.hash);

    let scaled = |k: f64, key: &str| {
        let mut v = good.clone();
        for x in v[key].as_array_mut().expect("array") {
            *x = json!(x.as_f64().expect("number") * k);
        }
        v
    };
    let zero = scaled(0.0, "speed");
    let negative = scaled(-1.0, "speed");
    let fast = scaled(0.1, "t");
    let mut other = good.clone();
    other["problem_hash"] = json!("0123");
    let mut extra = good.clone();
    extra["comment"] = json!("hand edited");
    for (name, v, field) in [
        ("zero speeds", zero, "--timing.speed["),
        ("negative speeds", negative, "--timing.speed["),
        ("times scaled by 0.1", fast, "--timing.t"),
        ("another problem", other, "--timing.problem_hash"),
        ("unknown key", extra, "--timing"),
    ] {
        let e = read(&v).expect_err(name);
        assert!(e.path.starts_with(field), "{name}: {e}");
    }
    // A law refined for another problem (another speed limit) is refused by its hash.
    let q = parse(&with(valid(), &["limits", "wheel_speed"], json!(12.0))).expect("valid");
    let e = tool::read_timing(&good.to_string(), &q, &done.geometry).expect_err("other");
    assert_eq!(e.path, "--timing.problem_hash");
}

// ---- 8. A dense excess without strict is a warning -------------------------------------------

#[test]
fn a_dense_excess_without_strict_is_a_warning() {
    // Margin 0 and a start transient: the acceleration peaks between the guard rows.
    let mut found = false;
    for heading in [0.3, 0.6, 1.0, 1.5, 2.0, 2.5] {
        let v = with(
            with(
                with(valid(), &["limits", "margin"], json!(0.0)),
                &["strict"],
                json!(false),
            ),
            &["start"],
            json!({"heading": heading}),
        );
        let done = tool::refine(&parse(&v).expect("valid")).expect("refined");
        let over = done.file.max_wheel_speed > 10.0 * (1.0 + 1e-12)
            || done
                .file
                .max_wheel_accel
                .is_some_and(|a| a > 40.0 * (1.0 + 1e-12));
        let warned = done
            .file
            .warnings
            .iter()
            .any(|w| matches!(w, Warning::DenseExcess { .. }));
        assert_eq!(over, warned, "heading {heading}: {:?}", done.file);
        found |= over;
        // With strict the same problem ends within the limits, to rounding, after one
        // re-solve at most (the tightening's neighbours and factor two; it took three solves
        // before them).
        let strict = with(v, &["strict"], json!(true));
        let done = tool::refine(&parse(&strict).expect("valid")).expect("strict");
        let rounds = done.refined.report.rounds;
        assert!(rounds <= 2, "heading {heading}: {rounds} solves");
        assert!(done.file.max_wheel_speed <= 10.0 * (1.0 + 1e-12));
        assert!(done
            .file
            .max_wheel_accel
            .is_some_and(|a| a <= 40.0 * (1.0 + 1e-12)));
    }
    assert!(
        found,
        "no case with a dense excess: the warning was not exercised"
    );
}

// ---- 9. Fuzz: mutated problem files through the tool's code ---------------------------------

/// Every field of the problem file, with the values to mutate it to.
fn places() -> Vec<Vec<&'static str>> {
    vec![
        vec!["robot", "wheel_radius"],
        vec!["robot", "com_distance"],
        vec!["robot", "phi"],
        vec!["limits", "wheel_speed"],
        vec!["limits", "wheel_accel"],
        vec!["limits", "margin"],
        vec!["start", "heading"],
        vec!["start", "position"],
        vec!["controller", "eta"],
        vec!["controller", "switching"],
        vec!["path"],
        vec!["timing"],
        vec!["boundary", "start_speed"],
        vec!["boundary", "end_speed"],
        vec!["objective"],
        vec!["grid"],
        vec!["strict"],
    ]
}

fn fuzz_base() -> Value {
    json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0, "margin": 0.005},
        "start": {"heading": 3.0, "position": [0.0, 0.02]},
        "controller": {"eta": 0.3, "switching": "sign"},
        "path": {"points": [[0.0, 0.0], [0.3, 0.1], [0.6, 0.0]]},
        "timing": {"speed": 0.3},
        "boundary": {"start_speed": 0.0, "end_speed": 0.0},
        "objective": "time_optimal",
        "grid": 60,
        "strict": true
    })
}

#[derive(Debug, Clone)]
enum Mutation {
    Extreme(f64),
    WrongType(Value),
    Missing,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let extreme = prop_oneof![
        Just(0.0),
        Just(-1.0),
        Just(1e-320),
        Just(1e-30),
        Just(1e-9),
        Just(1e-3),
        Just(0.5),
        Just(1.5),
        Just(3.2),
        Just(7.0),
        Just(1e3),
        Just(1e9),
        Just(1e30),
        Just(1e300),
        Just(-1e300),
        Just(f64::MAX),
    ];
    prop_oneof![
        extreme.prop_map(Mutation::Extreme),
        prop_oneof![
            Just(json!("text")),
            Just(json!(true)),
            Just(json!(null)),
            Just(json!([])),
            Just(json!([1.0])),
            Just(json!({})),
            Just(json!({"x": 1})),
        ]
        .prop_map(Mutation::WrongType),
        Just(Mutation::Missing),
    ]
}

/// The value a mutation puts at a place: a number where a number is, in every number of a
/// compound field (a position, a path), or the whole field replaced.
fn mutate(place: &[&str], m: &Mutation) -> Value {
    let mut v = fuzz_base();
    let parent = place[..place.len() - 1]
        .iter()
        .fold(&mut v, |cur, k| &mut cur[*k]);
    let key = place[place.len() - 1];
    match m {
        Mutation::Missing => {
            parent.as_object_mut().expect("object").remove(key);
        }
        Mutation::WrongType(x) => parent[key] = x.clone(),
        Mutation::Extreme(x) => {
            fn numbers(v: &mut Value, x: f64) {
                match v {
                    Value::Number(_) => *v = json!(x),
                    Value::Array(a) => a.iter_mut().take(1).for_each(|e| numbers(e, x)),
                    Value::Object(o) => o.values_mut().take(1).for_each(|e| numbers(e, x)),
                    _ => {}
                }
            }
            let target = &mut parent[key];
            if target.is_string() || target.is_boolean() {
                *target = json!(x);
            } else {
                numbers(target, *x);
            }
        }
    }
    v
}

/// Field paths of the problem file (and the pseudo-paths of the whole file or problem).
fn known_path(path: &str) -> bool {
    let base: String = path
        .split('[')
        .next()
        .unwrap_or(path)
        .trim_end_matches('.')
        .to_string();
    [
        "(file)",
        "(problem)",
        "robot",
        "limits",
        "start",
        "controller",
        "path",
        "timing",
        "boundary",
        "objective",
        "grid",
        "strict",
    ]
    .iter()
    .any(|top| base == *top || base.starts_with(&format!("{top}.")))
}

/// What the tool must do with a mutated file: fail with a known field named (the mutated one
/// for a wrong type or a missing required key), or succeed with finite output within the
/// limits.
fn check_mutated(place: &[&str], m: &Mutation) -> Result<(), TestCaseError> {
    let v = mutate(place, m);
    let text = v.to_string();
    let field = place.join(".");
    let result = Problem::from_json(&text).and_then(|p| {
        let done = tool::refine(&p)?;
        Ok((p, done))
    });
    match result {
        Err(e) => {
            prop_assert!(known_path(&e.path), "{field} {m:?}: unknown path in {e}");
            prop_assert!(!e.message.is_empty());
            if let Mutation::WrongType(_) = m {
                prop_assert!(
                    e.path.starts_with(&field) || field.starts_with(&e.path),
                    "{field} {m:?}: {e}"
                );
            }
        }
        Ok((p, done)) => {
            let f = &done.file;
            prop_assert!(f.duration.is_finite() && f.duration > 0.0, "{field} {m:?}");
            for x in f.s.iter().chain(&f.sigma).chain(&f.t).chain(&f.speed) {
                prop_assert!(x.is_finite(), "{field} {m:?}");
            }
            let tightened = matches!(
                f.objective,
                diffdrive_refine::refine::ObjectiveKind::TimeOptimal
            ) || (matches!(
                f.objective,
                diffdrive_refine::refine::ObjectiveKind::MinimalWarp
            ) && p.limits.wheel_accel.is_some());
            if p.strict && tightened {
                let um = p.limits.wheel_speed;
                prop_assert!(
                    f.max_wheel_speed <= um * (1.0 + 1e-12),
                    "{field} {m:?}: {f:?}"
                );
                if let (Some(a), Some(am)) = (f.max_wheel_accel, p.limits.wheel_accel) {
                    prop_assert!(a <= am * (1.0 + 1e-12), "{field} {m:?}: {f:?}");
                }
            }
        }
    }
    if let Mutation::Missing = m {
        // The schedule is required by the objectives that follow one.
        let follows = !text.contains("\"time_optimal\"") && text.contains("\"objective\"");
        let required = ["robot", "limits", "path"];
        let req = (required.contains(&place[0]) || (follows && place[0] == "timing"))
            && matches!(
                place.last(),
                Some(&"wheel_radius")
                    | Some(&"com_distance")
                    | Some(&"phi")
                    | Some(&"wheel_speed")
                    | Some(&"path")
                    | Some(&"timing")
            );
        if req {
            let e = Problem::from_json(&text).expect_err("a required key is missing");
            prop_assert_eq!(e.path, field);
        }
    }
    Ok(())
}

fn cases() -> u32 {
    std::env::var("DDR_FUZZ_CASES")
        .ok()
        .and_then(|x| x.parse().ok())
        .unwrap_or(2000)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// 2,000 cases by default; `DDR_FUZZ_CASES=100000 cargo test --release --test robustness
    /// -- --ignored` runs the long one.
    #[test]
    fn mutated_problem_files_fail_by_name_or_succeed_within_limits(
        pick in any::<prop::sample::Index>(),
        m in mutation(),
    ) {
        let all = places();
        check_mutated(pick.get(&all).as_slice(), &m)?;
    }
}

#[test]
#[ignore = "long: 100,000 fuzz cases (see the README)"]
fn mutated_problem_files_long() {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(
        std::env::var("DDR_FUZZ_CASES")
            .ok()
            .and_then(|x| x.parse().ok())
            .unwrap_or(100_000),
    ));
    let all = places();
    runner
        .run(&(any::<prop::sample::Index>(), mutation()), |(pick, m)| {
            check_mutated(pick.get(&all).as_slice(), &m)
        })
        .expect("every mutated file fails by name or succeeds within its limits");
}

#[test]
fn outputs_write_through_devices_and_symlinks_and_never_onto_an_input() {
    use std::os::unix::fs::FileTypeExt;
    let f = file("through.json", &valid());
    // A device is written through, not replaced by a regular file.
    for sub in ["refine", "simulate"] {
        let out = run(&[sub, s(&f), "-o", "/dev/null"]);
        assert_eq!(out.status.code(), Some(0), "{sub}: {out:?}");
        let kind = std::fs::symlink_metadata("/dev/null")
            .expect("/dev/null")
            .file_type();
        assert!(kind.is_char_device(), "{sub} replaced /dev/null: {kind:?}");
    }
    // `-o /dev/stdout` writes to stdout.
    let out = run(&["refine", s(&f), "-o", "/dev/stdout"]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(
        String::from_utf8_lossy(&out.stdout).starts_with("{\"status\""),
        "{out:?}"
    );
    // A symlink stays a link; the file it names receives the output.
    let real = tmp("through-real.json");
    let link = tmp("through-link.json");
    let _ = std::fs::remove_file(&link);
    std::fs::write(&real, "old").expect("write");
    std::os::unix::fs::symlink(&real, &link).expect("symlink");
    let out = run(&["refine", s(&f), "-o", s(&link)]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(std::fs::symlink_metadata(&link)
        .expect("link")
        .file_type()
        .is_symlink());
    let written = std::fs::read_to_string(&real).expect("read");
    assert!(written.starts_with("{\"status\""), "{written}");
    // Two outputs to one file (also through the link), or an output over an input, are
    // refused before anything is written.
    let twice = tmp("through-twice.out");
    let _ = std::fs::remove_file(&twice);
    for (args, named) in [
        (
            vec!["refine", s(&f), "-o", s(&twice), "--plot", s(&twice)],
            "-o",
        ),
        (
            vec!["refine", s(&f), "-o", s(&twice), "--csv", s(&twice)],
            "-o",
        ),
        (
            vec!["refine", s(&f), "-o", s(&real), "--csv", s(&link)],
            "-o",
        ),
        (vec!["refine", s(&f), "-o", s(&f)], "problem"),
        (vec!["simulate", s(&f), "-o", s(&f)], "problem"),
    ] {
        let before = std::fs::read(&f).expect("read");
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {out:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("names the same file as") && stderr.contains(named),
            "{stderr}"
        );
        assert!(!twice.exists(), "{args:?} wrote {}", twice.display());
        assert_eq!(
            std::fs::read(&f).expect("read"),
            before,
            "{args:?} changed the input"
        );
    }
}

/// A run ended by a signal leaves no temporary file behind: `simulate` holds its log's
/// temporary file while it waits to open a FIFO for its plot; SIGTERM then removes the file
/// and the process exits as the signal would (128 + 15), with no output written.
#[test]
fn a_signal_removes_the_temporary_files() {
    let fifo = tmp("plot.fifo");
    let _ = std::fs::remove_file(&fifo);
    let made = Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo runs");
    assert!(made.success());
    let log = tmp("signalled.csv");
    let problem = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/section_v_robot2.json");
    let mut child = bin()
        .arg("simulate")
        .arg(&problem)
        .arg("-o")
        .arg(&log)
        .arg("--plot")
        .arg(&fifo)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the binary runs");
    let temporary = log.with_file_name(format!(".signalled.csv.{}.tmp", child.id()));
    let waited = std::time::Instant::now();
    while !temporary.exists() {
        assert!(
            waited.elapsed().as_secs() < 20,
            "no temporary file appeared"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let status = child.wait().expect("it ends");
    assert_eq!(status.code(), Some(128 + 15));
    assert!(!temporary.exists(), "{} left behind", temporary.display());
    assert!(!log.exists());
    let _ = std::fs::remove_file(&fifo);
}

/// A device as a problem or a timing file is read up to the size limit, not until memory
/// runs out (its size is 0 to `stat`): `/dev/zero` is refused by name.
#[test]
fn an_endless_input_is_read_up_to_the_limit() {
    let problem = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/section_v_robot2.json");
    let problem = problem.to_str().expect("utf-8");
    let (law, log) = (tmp("from-zero.json"), tmp("from-zero.csv"));
    for (args, output) in [
        (vec!["refine", "/dev/zero"], &law),
        (vec!["simulate", problem, "--timing", "/dev/zero"], &log),
    ] {
        let out = bin()
            .args(args)
            .arg("-o")
            .arg(output)
            .output()
            .expect("the binary runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        // After the problem's warnings, if any.
        assert!(
            stderr.contains("error: /dev/zero: has more than"),
            "{stderr}"
        );
        assert!(!output.exists());
    }
}

/// Points that repeat the one before them (real data has them: a logger that stood still, a
/// planner's joints) are dropped with a warning that counts them, at the top level and in
/// the pieces of a composite path, and the law is that of the path without them to the last
/// bit; where each point has its own time they are refused, naming the point.
#[test]
fn repeated_points_are_dropped_with_a_warning() {
    let clean = [[0.0, 0.0], [1.0, 0.2], [2.0, -0.1], [3.0, 0.3]];
    let with_repeats = [
        [0.0, 0.0],
        [1.0, 0.2],
        [1.0, 0.2],
        [2.0, -0.1],
        [2.0, -0.1],
        [2.0, -0.1],
        [3.0, 0.3],
    ];
    let problem = |points: &[[f64; 2]]| {
        json!({
            "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
            "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
            "path": {"points": points},
            "timing": {"speed": 0.3},
            "grid": 200,
        })
    };
    let parse = |v: &Value| Problem::from_json(&v.to_string()).expect("valid");
    let (a, b) = (parse(&problem(&clean)), parse(&problem(&with_repeats)));
    assert!(a.warnings.is_empty());
    assert_eq!(
        b.warnings,
        vec![Warning::RepeatedPointsDropped {
            field: "path".into(),
            count: 3
        }]
    );
    let (ra, rb) = (
        tool::refine(&a).expect("a law"),
        tool::refine(&b).expect("a law"),
    );
    assert_eq!(ra.file.t, rb.file.t);
    assert_eq!(ra.file.speed, rb.file.speed);
    // In a composite path, by the piece.
    let composite = json!({
        "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "path": {"composite": [
            {"line": {"start": [-1.0, 0.0], "end": [0.0, 0.0]}},
            {"points": with_repeats},
        ]},
        "timing": {"speed": 0.3},
    });
    assert_eq!(
        parse(&composite).warnings,
        vec![Warning::RepeatedPointsDropped {
            field: "path.composite[1]".into(),
            count: 3
        }]
    );
    // One time per point: a repeated point is refused by its index.
    let mut timed = problem(&with_repeats);
    timed["timing"] = json!({"times": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]});
    let err = Problem::from_json(&timed.to_string()).expect_err("a repeated point");
    assert_eq!(err.path, "path.points", "{err}");
}

/// Messages that say what is allowed: a grid of no segment, a point with three or one
/// coordinates, a start position with three; a byte-order mark is accepted in events files
/// as in problem files.
#[test]
fn messages_say_what_is_allowed() {
    let base: Value =
        serde_json::from_str(include_str!("data/valid_problem.json")).expect("valid json");
    let err = |v: &Value| Problem::from_json(&v.to_string()).expect_err("refused");
    let mut grid0 = base.clone();
    grid0["grid"] = json!(0);
    let e = err(&grid0);
    assert_eq!(e.path, "grid");
    assert!(e.message.contains("[1, 200000] segments"), "{e}");
    for point in [json!([0.0, 0.0, 1.0]), json!([0.0])] {
        let mut bad = base.clone();
        bad["path"] = json!({"points": [point, [1.0, 0.0]]});
        let e = err(&bad);
        assert_eq!(e.path, "path.points[0]", "{e}");
        assert!(e.message.contains("two coordinates"), "{e}");
    }
    let mut position = base.clone();
    position["start"]["position"] = json!([0.0, 0.0, 0.0]);
    assert!(err(&position).message.contains("two coordinates"));
    let events = "\u{feff}[{\"kind\": \"limits\", \"time\": 1, \"wheel_speed\": 8}]";
    assert_eq!(
        tool::read_events(events).expect("a BOM is not JSON").len(),
        1
    );
}

/// A law file checked against the problem's limits, not only its own figures: speeds raised
/// by 1.5 (times shortened to match) with the reported largest wheel speed and acceleration
/// edited to match are refused, naming the times; the file as refined is taken.
#[test]
fn an_edited_law_is_checked_against_the_problems_limits() {
    let text = include_str!("data/valid_problem.json");
    let p = Problem::from_json(text).expect("valid");
    let done = tool::refine(&p).expect("a law");
    let law = serde_json::to_value(&done.file).expect("serializes");
    let read = |v: &Value| tool::read_timing(&v.to_string(), &p, &done.geometry);
    assert!(read(&law).is_ok());
    let mut edited = law.clone();
    let scale = |v: &mut Value, k: f64| {
        for x in v.as_array_mut().expect("a list") {
            *x = json!(x.as_f64().expect("a number") * k);
        }
    };
    scale(&mut edited["speed"], 1.5);
    scale(&mut edited["t"], 1.0 / 1.5);
    for (key, k) in [
        ("duration", 1.0 / 1.5),
        ("max_wheel_speed", 1.5),
        ("max_wheel_accel", 2.25),
    ] {
        edited[key] = json!(edited[key].as_f64().expect("a number") * k);
    }
    let err = read(&edited).expect_err("above the problem's limits");
    assert_eq!(err.path, "--timing.t", "{err}");
    assert!(err.message.contains("above its limit"), "{err}");
}

// ---- Events: a fuzzer ---------------------------------------------------------------------

/// An event's field values: ordinary ones and the extremes a hostile file has.
fn event_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        40 => 0.0f64..3.0,
        1 => prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(1e-300),
            Just(1e-9),
            Just(1e6),
            Just(1e30),
            Just(f64::MAX),
            Just(-1e300),
        ],
    ]
}

fn event() -> impl Strategy<Value = Value> {
    let n = event_number;
    prop_oneof![
        6 => (n(), n(), prop::option::of(n())).prop_map(|(time, u, a)| match a {
            Some(a) => json!({"kind": "limits", "time": time, "wheel_speed": 4.0 + 4.0 * u, "wheel_accel": 10.0 * a}),
            None => json!({"kind": "limits", "time": time, "wheel_speed": 4.0 + 4.0 * u}),
        }),
        6 => (n(), n(), n(), n()).prop_map(|(time, from, len, speed)| json!(
            {"kind": "zone", "time": time, "from": 0.2 * from, "to": 0.2 * from + 0.2 * len, "speed": 0.1 * speed}
        )),
        6 => (n(), prop::option::of(n()), prop::option::of(n())).prop_map(|(time, at, wait)| {
            let mut e = json!({"kind": "stop", "time": time});
            if let Some(at) = at {
                e["at"] = json!(0.2 * at);
            }
            if let Some(wait) = wait {
                e["wait"] = json!(wait);
            }
            e
        }),
        6 => (n(), n(), n()).prop_map(|(time, dx, dy)| json!(
            {"kind": "push", "time": time, "dx": 0.01 * (dx - 1.5), "dy": 0.01 * (dy - 1.5)}
        )),
        // A field of the wrong type or a kind that does not exist.
        1 => Just(json!({"kind": "limits", "time": "soon", "wheel_speed": 5.0})),
        1 => Just(json!({"kind": "teleport", "time": 1.0})),
        1 => Just(json!({"kind": "stop"})),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random events files on the fuzz problem: each is refused before the run with its
    /// field (`--events[i]...`), or the scenario runs to an end that says why (arrived, or
    /// not, with a summary), with no internal message and a bounded cost per re-time.
    #[test]
    fn random_events_are_run_or_refused_by_name(
        mut events in prop::collection::vec(event(), 0..12),
        sorted in prop::bool::weighted(0.9),
    ) {
        // Mostly in order of time, as files are written; sometimes not.
        if sorted {
            events.sort_by(|a, b| {
                let t = |e: &Value| e["time"].as_f64().unwrap_or(0.0);
                t(a).total_cmp(&t(b))
            });
        }
        let text = Value::Array(events).to_string();
        let problem = parse(&fuzz_base()).expect("the fuzz base is valid");
        let events = match tool::read_events(&text) {
            Ok(events) => events,
            Err(e) => {
                prop_assert!(e.path.starts_with("--events"), "{e}");
                return Ok(());
            }
        };
        let geo = tool::refine(&problem).expect("the base refines").geometry;
        match tool::simulate_scenario(&problem, &geo, &events, (true, None), |_| {}) {
            Ok(run) => {
                prop_assert!(run.summary.duration.is_finite());
                // Every re-time is bounded like every re-time (1 s is far above any).
                for r in &run.retimes {
                    prop_assert!(r.seconds < 1.0, "a re-time took {} s", r.seconds);
                }
                // Arrived means within the tolerance of the end.
                if run.reason == StopReason::Arrived {
                    prop_assert!(run.summary.arrived);
                }
            }
            Err(e) => {
                // A scenario the library refuses while it runs names the events or the limit
                // of the run, and says what is wrong in words, not as an internal field.
                prop_assert!(e.path.starts_with("--events") || e.path == "--max-time", "{e}");
                prop_assert!(!e.message.contains("changes."), "internal message: {e}");
                prop_assert!(!e.message.contains("state."), "internal message: {e}");
            }
        }
    }
}

/// A push that leaves the robot beside the path's end (found by the events fuzzer): the run
/// ends there with its summary, instead of an error blamed on `start.position`.
#[test]
fn a_push_beside_the_end_ends_the_run_with_its_summary() {
    let problem = parse(&fuzz_base()).expect("valid");
    let geo = tool::refine(&problem).expect("refines").geometry;
    let text = json!([
        {"kind": "push", "time": 0.7333467041137182, "dx": -0.015, "dy": -0.015},
        {"kind": "push", "time": 2.984150174515574, "dx": 0.014750481233182261, "dy": -0.015},
    ])
    .to_string();
    let events = tool::read_events(&text).expect("valid events");
    let run = tool::simulate_scenario(&problem, &geo, &events, (true, None), |_| {})
        .expect("the run ends with a summary");
    assert!(run.summary.duration > 2.98, "{:?}", run.summary);
    assert_eq!(run.summary.arrived, run.reason == StopReason::Arrived);
}

/// A push that carries the robot farther from the path than the path is long is refused by
/// its place in the events file.
#[test]
fn a_push_too_far_is_named_by_its_place_in_the_file() {
    let problem = parse(&fuzz_base()).expect("valid");
    let geo = tool::refine(&problem).expect("refines").geometry;
    let text = json!([
        {"kind": "limits", "time": 0.2, "wheel_speed": 9.0},
        {"kind": "push", "time": 0.5, "dx": 5.0, "dy": 0.0},
    ])
    .to_string();
    let events = tool::read_events(&text).expect("valid events");
    let e = tool::simulate_scenario(&problem, &geo, &events, (true, None), |_| {})
        .expect_err("refused");
    assert_eq!(e.path, "--events[1]", "{e}");
    assert!(e.message.contains("farther than the path is long"), "{e}");
}

/// A schedule far slower than the limits need (0.005 m/s on the valid problem): the law given
/// is near it (its duration within 5 %; the Gauss-Newton QPs alone stall far from it), solved,
/// and within the acceleration limit.
#[test]
fn a_very_slow_schedule_gets_a_law_near_it() {
    let v = with(
        with(valid(), &["objective"], json!("minimal_warp")),
        &["timing"],
        json!({"speed": 0.005}),
    );
    let p = parse(&v).expect("valid");
    let done = tool::refine(&p).expect("a law");
    let desired = p.path.length() / 0.005;
    assert!(
        (done.file.duration - desired).abs() < 0.05 * desired,
        "{} s against the desired {desired} s",
        done.file.duration
    );
    assert_eq!(done.file.status, SolveStatus::Solved);
    assert!(done.file.max_wheel_accel.is_some_and(|a| a <= 40.0));
}

/// A word where a value belongs (an unquoted string) is named by its field, with what a
/// value looks like.
#[test]
fn an_unquoted_word_is_named_with_what_a_value_is() {
    let text = valid().to_string();
    let text = match text.find("\"objective\"") {
        Some(_) => text.replace(
            "\"objective\":\"time_optimal\"",
            "\"objective\":time_optimal",
        ),
        None => format!("{},\"objective\":time_optimal}}", &text[..text.len() - 1]),
    };
    let e = Problem::from_json(&text).expect_err("not JSON");
    assert_eq!(e.path, "objective", "{e}");
    assert!(e.message.contains("double quotes"), "{e}");
}

/// A file that ends or breaks inside an object names the object, never `controller.?`.
#[test]
fn a_file_that_breaks_inside_an_object_names_the_object() {
    let head =
        r#"{"robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63}, "controller": {"#;
    for (text, field, what) in [
        (head.to_string(), "controller", "the file ends"),
        (
            format!("{head}\"eta\": "),
            "controller.eta",
            "the file ends",
        ),
        (
            format!("{head}\"eta\": 0.3,}}}}"),
            "controller",
            "trailing comma",
        ),
    ] {
        let e = Problem::from_json(&text).expect_err("broken");
        assert_eq!(e.path, field, "{text}: {e}");
        assert!(e.message.contains(what), "{text}: {e}");
    }
}
