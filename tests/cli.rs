//! The command-line tool as a user runs it: shipped examples, malformed files, and a
//! fuzz-style property test of parse + refine.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use diffdrive_refine::{
    front::Problem,
    geometry::ClosedLoopGeometry,
    refine::{Grid, Objective, RefineSettings, Refiner},
    timing::TimingLaw,
};
use proptest::prelude::*;
use serde_json::{json, Value};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_diffdrive-refine"))
}

fn examples() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data"))
            .expect("examples/data exists")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
    files.sort();
    files
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ddr-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

#[test]
fn shipped_examples_refine_check_and_simulate() {
    let files = examples();
    assert!(files.len() >= 4, "{files:?}");
    for file in files {
        let f = file.to_str().expect("utf-8 path");
        let problem: Value =
            serde_json::from_str(&std::fs::read_to_string(&file).expect("readable")).expect("json");
        let um = problem["limits"]["wheel_speed"].as_f64().expect("limit");
        let am = problem["limits"]["wheel_accel"].as_f64();

        let out = run(&["check", f]);
        if problem.get("timing").is_some() {
            assert!(
                out.status.success(),
                "{f}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let v: Value = serde_json::from_slice(&out.stdout).expect("check prints JSON");
            assert!(
                v["heading_aware"]["max_wheel_speed"].as_f64().is_some(),
                "{f}"
            );
        } else {
            // check tests the desired trajectory: without a schedule there is none.
            assert_eq!(out.status.code(), Some(2), "{f}");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.starts_with("error: timing: missing"), "{f}: {err}");
        }

        let refined = tmp(&format!(
            "{}.refined.json",
            file.file_stem().and_then(|s| s.to_str()).unwrap_or("x")
        ));
        let csv = refined.with_extension("csv");
        let svg = refined.with_extension("svg");
        let out = run(&[
            "refine",
            f,
            "-o",
            refined.to_str().expect("utf-8"),
            "--csv",
            csv.to_str().expect("utf-8"),
            "--plot",
            svg.to_str().expect("utf-8"),
        ]);
        assert!(
            out.status.success(),
            "{f}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&refined).expect("written"))
            .expect("json");
        for key in [
            "status",
            "objective",
            "duration",
            "s",
            "t",
            "speed",
            "max_wheel_speed",
            "max_wheel_accel",
            "solve_seconds",
            "warnings",
        ] {
            assert!(r.get(key).is_some(), "{f}: {key} missing");
        }
        let n = r["s"].as_array().expect("s").len();
        assert!(
            n >= 2
                && r["t"].as_array().expect("t").len() == n
                && r["speed"].as_array().expect("speed").len() == n
        );
        assert!(r["max_wheel_speed"].as_f64().expect("number") <= um, "{f}");
        match am {
            Some(am) => assert!(r["max_wheel_accel"].as_f64().expect("number") <= am, "{f}"),
            None => assert!(r["max_wheel_accel"].is_null(), "{f}"),
        }
        assert!(std::fs::read_to_string(&csv)
            .expect("csv")
            .starts_with("s,sigma,t,speed\n"));
        assert!(std::fs::read_to_string(&svg)
            .expect("svg")
            .starts_with("<svg"));

        let log = refined.with_extension("log.csv");
        let out = run(&[
            "simulate",
            f,
            "--timing",
            refined.to_str().expect("utf-8"),
            "-o",
            log.to_str().expect("utf-8"),
        ]);
        assert!(
            out.status.success(),
            "{f}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&log).expect("log written");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("time,X,Y,beta,uL,uR,gamma,lateral_error,s")
        );
        for line in lines {
            let cols: Vec<f64> = line
                .split(',')
                .map(|c| c.parse().expect("number"))
                .collect();
            assert_eq!(cols.len(), 9);
            assert!(
                cols[4].abs() <= um * (1.0 + 1e-12) && cols[5].abs() <= um * (1.0 + 1e-12),
                "{f}: {line}"
            );
        }
    }
}

/// The problem the malformed-file tests mutate (the Python bindings' tests mutate it too).
fn valid() -> Value {
    serde_json::from_str(include_str!("data/valid_problem.json")).expect("a valid problem file")
}

fn set(v: &mut Value, path: &[&str], new: Value) {
    let mut cur = v;
    for (i, key) in path.iter().enumerate() {
        if i + 1 == path.len() {
            cur[*key] = new;
            return;
        }
        cur = &mut cur[*key];
    }
}

/// Runs `refine` on `text` and checks the failure contract: status 2, one line naming
/// `field`, no panic, no output file.
fn assert_rejected(name: &str, text: &str, field: &str) {
    let file = tmp(&format!("bad-{name}.json"));
    std::fs::write(&file, text).expect("write");
    let out_file = tmp(&format!("bad-{name}.out.json"));
    let out = run(&[
        "refine",
        file.to_str().expect("utf-8"),
        "-o",
        out_file.to_str().expect("utf-8"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{name}: {stderr}");
    assert!(
        stderr.contains(field),
        "{name}: expected {field} in: {stderr}"
    );
    assert!(
        !stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"),
        "{name}: {stderr}"
    );
    assert!(!out_file.exists(), "{name}: left an output file");
}

#[test]
fn malformed_files_are_rejected_with_the_field_named() {
    let with = |path: &[&str], new: Value| {
        let mut v = valid();
        set(&mut v, path, new);
        v.to_string()
    };
    let mut missing = valid();
    missing["robot"]
        .as_object_mut()
        .expect("object")
        .remove("phi");
    let mut unknown = valid();
    unknown["robot"]["colour"] = json!("red");
    let nan = valid().to_string().replace("0.63", "NaN");
    let inf = valid().to_string().replace("0.0346", "1e999");
    let cases: Vec<(&str, String, &str)> = vec![
        ("unknown_field", unknown.to_string(), "robot"),
        (
            "wrong_type",
            with(&["limits", "wheel_speed"], json!("fast")),
            "limits.wheel_speed",
        ),
        ("missing_field", missing.to_string(), "robot"),
        ("nan", nan, "robot.phi"),
        ("infinite", inf, "robot.wheel_radius"),
        (
            "negative_length",
            with(&["robot", "com_distance"], json!(-0.05)),
            "robot.com_distance",
        ),
        (
            "zero_radius",
            with(&["robot", "wheel_radius"], json!(0.0)),
            "robot.wheel_radius",
        ),
        (
            "zero_limit",
            with(&["limits", "wheel_speed"], json!(0.0)),
            "limits.wheel_speed",
        ),
        (
            "negative_accel",
            with(&["limits", "wheel_accel"], json!(-1.0)),
            "limits.wheel_accel",
        ),
        (
            "phi_range",
            with(&["robot", "phi"], json!(1.7)),
            "robot.phi",
        ),
        (
            "one_point",
            with(&["path"], json!({"points": [[0.0, 0.0]]})),
            "path.points",
        ),
        (
            // Repeated points are dropped: one point is left.
            "all_points_repeated",
            with(
                &["path"],
                json!({"points": [[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]}),
            ),
            "path.points",
        ),
        (
            "zero_length_line",
            with(
                &["path"],
                json!({"line": {"start": [1.0, 1.0], "end": [1.0, 1.0]}}),
            ),
            "path.line",
        ),
        (
            "negative_arc_radius",
            with(
                &["path"],
                json!({"arc": {"centre": [0.0, 0.0], "radius": -1.0, "start_angle": 0.0, "sweep": 1.0}}),
            ),
            "path.arc.radius",
        ),
        (
            "times_not_increasing",
            with(&["timing"], json!({"times": [0.0, 1.0, 1.0, 2.0]})),
            "timing.times",
        ),
        (
            "times_count",
            with(&["timing"], json!({"times": [0.0, 1.0]})),
            "timing.times",
        ),
        (
            "zero_speed",
            with(&["timing"], json!({"speed": 0.0})),
            "timing.speed",
        ),
        (
            "bad_switching",
            with(&["controller", "switching"], json!({"boundary_layer": 0.0})),
            "controller.switching",
        ),
        (
            "bad_eta",
            with(&["controller", "eta"], json!(2.0)),
            "controller.eta",
        ),
        (
            "bad_objective",
            with(&["objective"], json!("fastest")),
            "objective",
        ),
        (
            "bad_spacing",
            with(&["spacing"], json!("logarithmic")),
            "spacing",
        ),
        (
            "composite_gap",
            with(
                &["path"],
                json!({"composite": [
            {"line": {"start": [0.0, 0.0], "end": [1.0, 0.0]}},
            {"line": {"start": [1.5, 0.0], "end": [2.0, 0.0]}}]}),
            ),
            "path.composite[1]",
        ),
        (
            "margin",
            with(&["limits", "margin"], json!(1.5)),
            "limits.margin",
        ),
        (
            "infeasible_start_speed",
            with(&["boundary"], json!({"start_speed": 5.0})),
            "boundary.start_speed: 5 m/s cannot be met: the largest admissible is",
        ),
        (
            "not_json",
            "{\"robot\": ".to_string(),
            "robot: the file ends before this is complete (EOF",
        ),
        ("not_an_object", "[1, 2]".to_string(), "(file)"),
    ];
    for (name, text, field) in &cases {
        assert_rejected(name, text, field);
    }
}

#[test]
fn help_and_version() {
    let out = run(&["--version"]);
    assert!(
        out.status.success()
            && String::from_utf8_lossy(&out.stdout).contains(env!("CARGO_PKG_VERSION"))
    );
    for sub in ["check", "refine", "simulate"] {
        let out = run(&[sub, "--help"]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains("Example"),
            "{sub}: {text}"
        );
    }
}

/// Arbitrary JSON values, a few levels deep.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        common::nasty()
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        any::<i64>().prop_map(|x| json!(x)),
        "[a-z_]{0,12}".prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec(("[a-z_]{1,12}", inner), 0..6)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// Every place in a JSON value, as a list of keys and indices.
fn places(v: &Value, here: Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(here.clone());
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let mut p = here.clone();
                p.push(k.clone());
                places(x, p, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let mut p = here.clone();
                p.push(i.to_string());
                places(x, p, out);
            }
        }
        _ => {}
    }
}

fn replace_at(v: &mut Value, place: &[String], new: Value) {
    let mut cur = v;
    for key in place {
        cur = match cur {
            Value::Object(m) => match m.get_mut(key) {
                Some(x) => x,
                None => return,
            },
            Value::Array(a) => match key.parse::<usize>().ok().and_then(|i| a.get_mut(i)) {
                Some(x) => x,
                None => return,
            },
            _ => return,
        };
    }
    *cur = new;
}

/// Parse and, when it parses, refine on a small grid: must return, never panic.
fn parse_and_refine(text: &str) {
    if let Ok(p) = Problem::from_json(text) {
        if let Ok(geo) = ClosedLoopGeometry::new(p.robot, p.path.clone(), p.start, p.steering) {
            let settings = RefineSettings {
                grid: Grid::Uniform(p.grid.min(50)),
                boundary: p.boundary,
                ..RefineSettings::default()
            };
            if let Ok(r) = Refiner::new(&geo, p.limits, settings) {
                let warp = p.desired.as_deref().map(Objective::MinimalWarp);
                for objective in std::iter::once(Objective::TimeOptimal).chain(warp) {
                    // A law that moves in finite time along strictly increasing node times,
                    // or an error that says what it is.
                    match r.solve(objective) {
                        Ok(law) => {
                            let t = law.timing.node_times();
                            assert!(t.windows(2).all(|w| w[1] > w[0]), "{text}");
                            assert!(law.timing.duration().is_finite(), "{text}");
                        }
                        Err(e) => assert!(!e.to_string().trim().is_empty(), "{text}"),
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_json_never_panics(v in any_json()) {
        // A problem only from an object with every required key; else an error that says what.
        match Problem::from_json(&v.to_string()) {
            Ok(_) => prop_assert!(["robot", "limits", "path", "timing"]
                .iter()
                .all(|k| v.get(k).is_some()), "{v}"),
            Err(e) => prop_assert!(!e.message.trim().is_empty(), "{v}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn mutated_problems_never_panic(pick in any::<prop::sample::Index>(), new in any_json()) {
        let mut v = valid();
        // Keep the robot drivable in reasonable time: a faster path through the pipeline.
        let mut all = vec![];
        places(&v, vec![], &mut all);
        let place = pick.get(&all).clone();
        replace_at(&mut v, &place, new);
        parse_and_refine(&v.to_string());
    }
}

#[test]
fn simulate_with_events_retimes_and_reports_each_retime() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let problem = root.join("examples/data/section_v_robot2.json");
    let events = root.join("examples/events/section_v_robot2.json");
    let log = tmp("events-log.csv");
    let (p, e, l) = (
        problem.to_str().expect("utf-8"),
        events.to_str().expect("utf-8"),
        log.to_str().expect("utf-8"),
    );
    let out = run(&["simulate", p, "--events", e, "-o", l]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let line: Value = serde_json::from_slice(&out.stdout).expect("a JSON summary");
    assert_eq!(line["stop"], "arrived");
    assert_eq!(line["min_gamma"], 1.0);
    let retimes = line["retimes"].as_array().expect("retimes");
    // Five events, two of them stops with a wait (each followed by a start from rest), and
    // a push that moves the robot off its curve: spliced and re-timed.
    assert_eq!(retimes.len(), 7, "{retimes:?}");
    let push = retimes
        .iter()
        .find(|r| !r["spliced"].is_null())
        .expect("a splice");
    assert!(push["spliced"]["nodes"].as_u64().is_some_and(|n| n > 0));
    assert_eq!(push["event"], 4);
    assert!(retimes
        .iter()
        .all(|r| r["seconds"].as_f64().is_some_and(|s| s > 0.0)));
    assert_eq!(retimes[1]["limits"]["wheel_speed"], 7.0);
    // Without re-timing only limit changes are allowed, and gamma acts.
    let limits_only = tmp("limits-only.json");
    std::fs::write(
        &limits_only,
        r#"[{"kind": "limits", "time": 10.0, "wheel_speed": 7.0}]"#,
    )
    .expect("write");
    let lo = limits_only.to_str().expect("utf-8");
    let out = run(&["simulate", p, "--events", lo, "--no-retime", "-o", l]);
    assert_eq!(out.status.code(), Some(0));
    let line: Value = serde_json::from_slice(&out.stdout).expect("a JSON summary");
    assert!(
        line["min_gamma"].as_f64().is_some_and(|g| g < 1.0),
        "{line}"
    );
    let out = run(&["simulate", p, "--events", e, "--no-retime", "-o", l]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("events"));
    // A bad event names its field; --events and --timing do not go together.
    let bad = tmp("bad-events.json");
    std::fs::write(
        &bad,
        r#"[{"kind": "limits", "time": 1.0, "wheel_speed": -3}]"#,
    )
    .expect("write");
    let out = run(&[
        "simulate",
        p,
        "--events",
        bad.to_str().expect("utf-8"),
        "-o",
        l,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr.contains("--events.wheel_speed"), "{stderr}");
    let out = run(&["simulate", p, "--events", e, "--timing", e, "-o", l]);
    assert_eq!(out.status.code(), Some(2));
}

/// `simulate` of the problem `v` (written as `name`.json) held `wait` s at `time` and without
/// events: each run's JSON summary, after checking that it arrived with gamma 1.
fn held_and_unheld(v: &Value, name: &str, (time, wait): (f64, f64)) -> [Value; 2] {
    let problem = tmp(&format!("{name}.json"));
    std::fs::write(&problem, v.to_string()).expect("write");
    let hold = tmp(&format!("{name}-hold.json"));
    let events = serde_json::json!([{"kind": "stop", "time": time, "wait": wait}]);
    std::fs::write(&hold, events.to_string()).expect("write");
    let nothing = tmp(&format!("{name}-nothing.json"));
    std::fs::write(&nothing, "[]").expect("write");
    let log = tmp(&format!("{name}-log.csv"));
    [&hold, &nothing].map(|events| {
        let out = run(&[
            "simulate",
            problem.to_str().expect("utf-8"),
            "--events",
            events.to_str().expect("utf-8"),
            "-o",
            log.to_str().expect("utf-8"),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{stderr}");
        let line: Value = serde_json::from_slice(&out.stdout).expect("a JSON summary");
        assert_eq!(line["stop"], "arrived");
        assert_eq!(line["min_gamma"], 1.0);
        line
    })
}

/// The arrival times of two `simulate` summaries, held and not, within 20 ms of each other.
fn arrive_together([held, unheld]: &[Value; 2]) {
    let (a, b) = (
        held["duration"].as_f64().expect("duration"),
        unheld["duration"].as_f64().expect("duration"),
    );
    assert!((a - b).abs() <= 0.02, "held {a} against {b}");
}

/// With objective `minimal_warp` the events re-time to the schedule: held 2 s, the robot
/// catches up and arrives when the run without the hold does (within 20 ms), every re-time
/// solved; an objective no re-timer keeps (the flying lap) is refused by name.
#[test]
fn simulate_with_events_keeps_the_schedule_of_a_minimal_warp() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text =
        std::fs::read_to_string(root.join("examples/data/section_v_robot2.json")).expect("read");
    let mut v: Value = serde_json::from_str(&text).expect("JSON");
    v["objective"] = Value::from("minimal_warp");
    v["timing"] = serde_json::json!({"speed": 0.2});
    let runs = held_and_unheld(&v, "warp-events", (15.0, 2.0));
    for line in &runs {
        let retimes = line["retimes"].as_array().expect("retimes");
        assert!(
            retimes.iter().all(|r| r["status"] == "solved"),
            "{retimes:?}"
        );
    }
    arrive_together(&runs);
    let hold = tmp("flying-lap-hold.json");
    std::fs::write(&hold, r#"[{"kind": "stop", "time": 15.0, "wait": 2.0}]"#).expect("write");
    let l = tmp("flying-lap-log.csv");
    let l = l.to_str().expect("utf-8");
    let lap = root.join("examples/data/lab_track.json");
    let out = run(&[
        "simulate",
        lap.to_str().expect("utf-8"),
        "--events",
        hold.to_str().expect("utf-8"),
        "-o",
        l,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("objective") && stderr.contains("flying_lap"),
        "{stderr}"
    );
}

/// The 56 m lab track on a schedule (0.4 m/s, near the wheels' limit in its turns), held 2 s
/// at 40 s, with either switching law: the re-time after the hold catches up with the
/// schedule and the robot arrives when it would have without the hold (within 20 ms), the
/// wheels within their limit. With the boundary layer, where the interior point stopped
/// short, the Gauss-Newton QPs had settled 0.61 s behind the schedule for the rest of the
/// track (wheels at 8.3 of 20 rad/s) and called it solved.
#[test]
fn a_held_robot_on_the_lab_track_rejoins_its_schedule() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("examples/data/lab_track.json")).expect("read");
    let mut v: Value = serde_json::from_str(&text).expect("JSON");
    v["objective"] = Value::from("minimal_warp");
    v["timing"] = serde_json::json!({"speed": 0.4});
    let csv = root.join("examples/data/lab_track.csv");
    v["path"]["csv"] = Value::from(csv.to_str().expect("utf-8"));
    for (name, switching) in [
        ("sign", serde_json::json!("sign")),
        ("layer", serde_json::json!({"boundary_layer": 0.01})),
    ] {
        v["controller"] = serde_json::json!({ "switching": switching });
        let runs = held_and_unheld(&v, &format!("lab-schedule-{name}"), (40.0, 2.0));
        for line in &runs {
            assert!(line["max_wheel_speed"].as_f64().expect("a speed") <= 20.0);
        }
        arrive_together(&runs);
    }
}

/// A run of a refined law whose applied wheel speeds change faster than the acceleration
/// limit says so on stderr: with the sign law (its switching), naming the boundary layer that
/// keeps it; with the boundary layer the same problem's law keeps the limit and says nothing.
#[test]
fn an_acceleration_over_the_limit_in_closed_loop_is_a_warning() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text =
        std::fs::read_to_string(root.join("examples/data/section_v_robot2.json")).expect("read");
    let mut v: Value = serde_json::from_str(&text).expect("JSON");
    let log = tmp("accel-log.csv");
    let l = log.to_str().expect("utf-8");
    for layer in [false, true] {
        if layer {
            v["controller"]["switching"] = serde_json::json!({"boundary_layer": 0.01});
        }
        let problem = tmp(&format!("accel-{layer}.json"));
        std::fs::write(&problem, v.to_string()).expect("write");
        let law = tmp(&format!("accel-law-{layer}.json"));
        let (p, w) = (
            problem.to_str().expect("utf-8"),
            law.to_str().expect("utf-8"),
        );
        assert_eq!(run(&["refine", p, "-o", w]).status.code(), Some(0));
        let out = run(&["simulate", p, "--timing", w, "-o", l]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{stderr}");
        let line: Value = serde_json::from_slice(&out.stdout).expect("a JSON summary");
        let peak = line["max_wheel_accel"].as_f64().expect("a number");
        let warned = stderr.contains("over wheel_accel 40");
        assert_eq!(warned, peak > 40.0, "peak {peak}: {stderr}");
        assert_eq!(warned, !layer, "peak {peak}: {stderr}");
        if warned {
            assert!(stderr.contains("boundary_layer"), "{stderr}");
        }
    }
}

/// Every warning goes to stderr as well as into the law, and a run that does not arrive says
/// why there (besides exit 3 and the summary's `stop`).
#[test]
fn warnings_and_non_arrival_are_printed_on_stderr() {
    let mut p = valid();
    // Facing along the path: the robot turns round, which the user is told.
    p["start"] = json!({"heading": 1.0});
    let file = tmp("warned.json");
    std::fs::write(&file, p.to_string()).expect("write");
    let f = file.to_str().expect("utf-8");
    let law = tmp("warned.law.json");
    let out = run(&["refine", f, "-o", law.to_str().expect("utf-8")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: start.heading: at 1 rad the robot faces within pi/2"),
        "{stderr}"
    );
    let log = tmp("warned.csv");
    let out = run(&[
        "simulate",
        f,
        "--max-time",
        "0.5",
        "-o",
        log.to_str().expect("utf-8"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("warning: start.heading"), "{stderr}");
    assert!(
        stderr.contains("not arrived: the time limit of 0.5 s passed"),
        "{stderr}"
    );
    // The steady start has nothing to warn about.
    p["start"] = json!({});
    std::fs::write(&file, p.to_string()).expect("write");
    let out = run(&["refine", f, "-o", law.to_str().expect("utf-8")]);
    assert!(out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
}

/// `simulate --plot` adds a panel of gamma where gamma acts (the desired law, faster than the
/// wheels allow), and none for a refined law, which needs none; the scaled wheel speeds
/// never round above the limit.
#[test]
fn simulation_plots_show_gamma_where_it_acts() {
    let file = tmp("plotted.json");
    std::fs::write(&file, valid().to_string()).expect("write");
    let f = file.to_str().expect("utf-8");
    let (law, log, svg) = (
        tmp("plotted.law.json"),
        tmp("plotted.csv"),
        tmp("plotted.svg"),
    );
    let s = |p: &PathBuf| p.to_str().expect("utf-8").to_string();
    for timed in [false, true] {
        let mut args = vec!["simulate".to_string(), f.to_string(), "-o".into(), s(&log)];
        args.extend(["--plot".into(), s(&svg)]);
        if timed {
            let out = run(&["refine", f, "-o", &s(&law)]);
            assert!(out.status.success());
            args.extend(["--timing".into(), s(&law)]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = run(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value = serde_json::from_slice(&out.stdout).expect("a summary");
        assert!(summary["max_wheel_speed"].as_f64().expect("a number") <= 10.0);
        let gamma = summary["min_gamma"].as_f64().expect("a number");
        let drawn = std::fs::read_to_string(&svg).expect("a plot");
        assert_eq!(gamma < 1.0, !timed, "{summary}");
        assert_eq!(drawn.contains("Online speed scaling gamma"), gamma < 1.0);
    }
}

/// A robot by its dimensions in the problem file is the robot of the paper's (L, phi) that
/// they give: the same law to the last bit.
#[test]
fn a_robot_by_its_dimensions_refines_as_its_l_and_phi() {
    let (w, a) = (0.08_f64, 0.03_f64);
    let mut sized = valid();
    sized["robot"] = json!({"wheel_radius": 0.0346, "track_width": w, "point_ahead": a});
    let mut paper = valid();
    paper["robot"] = json!({
        "wheel_radius": 0.0346,
        "com_distance": (w / 2.0).hypot(a),
        "phi": a.atan2(w / 2.0),
    });
    let law = |v: &Value| {
        let p = Problem::from_json(&v.to_string()).expect("a valid problem");
        diffdrive_refine::front::tool::refine(&p)
            .expect("refined")
            .file
            .t
    };
    assert_eq!(law(&sized), law(&paper));
}

/// `simulate --every k` writes the first tick and every k-th after it, the same rows as the
/// full log's, and the same summary; 0 is refused by name.
#[test]
fn simulate_every_keeps_every_kth_tick() {
    let problem = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/figure_eight.json");
    let problem = problem.to_str().expect("utf-8 path");
    let (full, strided) = (tmp("every_1.csv"), tmp("every_7.csv"));
    let a = run(&["simulate", problem, "-o", full.to_str().expect("utf-8")]);
    let b = run(&[
        "simulate",
        problem,
        "-o",
        strided.to_str().expect("utf-8"),
        "--every",
        "7",
    ]);
    assert!(a.status.success() && b.status.success(), "{a:?} {b:?}");
    let read = |p: &PathBuf| std::fs::read_to_string(p).expect("log written");
    let (full_text, strided_text) = (read(&full), read(&strided));
    let full_lines: Vec<&str> = full_text.lines().collect();
    let strided_lines: Vec<&str> = strided_text.lines().collect();
    assert_eq!(full_lines[0], strided_lines[0], "the header");
    let every_seventh: Vec<&str> = full_lines[1..].iter().step_by(7).copied().collect();
    assert_eq!(&strided_lines[1..], &every_seventh[..]);
    assert!(
        strided_lines.len() * 6 < full_lines.len(),
        "{} rows",
        strided_lines.len()
    );
    // The summary (on stdout when the log goes to a file) is the same run's.
    assert_eq!(a.stdout, b.stdout);
    let zero = run(&[
        "simulate",
        problem,
        "-o",
        strided.to_str().expect("utf-8"),
        "--every",
        "0",
    ]);
    assert_eq!(zero.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&zero.stderr).contains("--every"),
        "{zero:?}"
    );
}

/// The README's tour: a CSV track's flying lap written out for a wheel controller, as CSV
/// and as a ROS JointTrajectory; a trajectory file of another kind, a rate of 0 and one
/// joint name are refused by their option; `schema` prints the schema of the shipped files.
#[test]
fn a_csv_track_is_refined_and_written_out_for_a_wheel_controller() {
    let track = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/lab_track.json");
    let track = track.to_str().expect("utf-8");
    let (law, csv, yaml) = (tmp("lap.json"), tmp("lap.csv"), tmp("lap.yaml"));
    let s = |p: &PathBuf| p.to_str().expect("utf-8").to_string();
    let out = run(&["refine", track, "-o", &s(&law), "--trajectory", &s(&csv)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(&law).expect("law")).expect("json");
    assert_eq!(file["objective"], "flying_lap");
    let speeds = file["speed"].as_array().expect("speeds");
    assert_eq!(speeds[0], speeds[speeds.len() - 1]);
    let duration = file["duration"].as_f64().expect("duration");
    let text = std::fs::read_to_string(&csv).expect("trajectory");
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows[0], "t,s,x,y,heading,v,omega,u_left,u_right");
    // One row per control period (1 ms), and the end.
    assert_eq!(rows.len() - 1, (duration / 1e-3).ceil() as usize + 1);
    let last: Vec<f64> = rows[rows.len() - 1]
        .split(',')
        .map(|v| v.parse().expect("number"))
        .collect();
    assert_eq!(last[0], duration);
    let out = run(&[
        "refine",
        track,
        "-o",
        &s(&law),
        "--trajectory",
        &s(&yaml),
        "--rate",
        "20",
        "--joints",
        "wl,wr",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let msg: diffdrive_refine::front::trajectory::JointTrajectory =
        serde_saphyr::from_str_with_options(
            &std::fs::read_to_string(&yaml).expect("yaml"),
            diffdrive_refine::front::path_files::yaml_options(),
        )
        .expect("a JointTrajectory");
    assert_eq!(msg.joint_names, ["wl", "wr"]);
    assert_eq!(msg.points.len(), (duration * 20.0).ceil() as usize + 1);
    for (args, option) in [
        (vec!["--trajectory", "lap.txt"], "--trajectory"),
        (vec!["--trajectory", "lap2.csv", "--rate", "0"], "--rate"),
    ] {
        let mut all = vec!["refine", track, "-o", law.to_str().expect("utf-8")];
        let dir = tmp("");
        let paths: Vec<String> = args
            .iter()
            .map(|a| {
                if a.contains('.') && !a.starts_with('-') {
                    s(&dir.join(a))
                } else {
                    a.to_string()
                }
            })
            .collect();
        all.extend(paths.iter().map(String::as_str));
        let out = run(&all);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.starts_with(&format!("error: {option}")),
            "{args:?}: {err}"
        );
    }
    let out = run(&[
        "refine",
        track,
        "--trajectory",
        &s(&yaml),
        "--joints",
        "only",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--joints"));
    let out = run(&["schema"]);
    assert!(out.status.success());
    let schema: Value = serde_json::from_slice(&out.stdout).expect("a JSON schema");
    assert_eq!(schema["title"], "diffdrive-refine problem");
    for file in examples() {
        let problem: Value =
            serde_json::from_str(&std::fs::read_to_string(&file).expect("readable")).expect("json");
        assert_keys_in_schema(
            &problem,
            &schema["properties"],
            &schema,
            &file.display().to_string(),
        );
    }
}

/// Every key of `v` is a property of the schema at `props` (following `$ref`s and the
/// nullable `anyOf`s), recursively through objects.
fn assert_keys_in_schema(v: &Value, props: &Value, schema: &Value, at: &str) {
    let Some(obj) = v.as_object() else { return };
    for (key, value) in obj {
        let sub = props
            .get(key)
            .unwrap_or_else(|| panic!("{at}: `{key}` is not in the schema"));
        if let Some(inner) = resolve(sub, schema).get("properties") {
            assert_keys_in_schema(value, inner, schema, &format!("{at}.{key}"));
        }
    }
}

/// A schema node with its `$ref`s and nullable `anyOf`s followed.
fn resolve<'a>(mut node: &'a Value, schema: &'a Value) -> &'a Value {
    loop {
        if let Some(r) = node.get("$ref").and_then(Value::as_str) {
            node = &schema["$defs"][r.rsplit('/').next().expect("a name")];
        } else if let Some(any) = node.get("anyOf").and_then(Value::as_array) {
            match any.iter().find(|n| n.get("type") != Some(&json!("null"))) {
                Some(n) => node = n,
                None => return node,
            }
        } else {
            return node;
        }
    }
}
