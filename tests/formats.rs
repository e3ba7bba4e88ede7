//! The formats robotics users have: paths from CSV and ROS files, closed tracks and laps, a
//! problem without a schedule, trajectories out for a wheel controller.

use std::path::{Path as FsPath, PathBuf};

use diffdrive_refine::front::{tool, trajectory, Problem, ProblemError};
use diffdrive_refine::path::Path;
use diffdrive_refine::warning::Warning;

/// A fresh directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ddr-formats-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    dir
}

fn write(dir: &FsPath, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).expect("a scratch file");
}

const ROBOT: &str = r#""robot": {"wheel_radius": 0.0346, "track_width": 0.1, "point_ahead": 0.05}"#;

/// A problem around `path` (JSON), read in `dir`.
fn problem_in(dir: &FsPath, path: &str, rest: &str) -> Result<Problem, ProblemError> {
    let text = format!(
        r#"{{{ROBOT}, "limits": {{"wheel_speed": 20.0, "wheel_accel": 40.0}}, "path": {path}{rest}}}"#
    );
    Problem::from_json_in(&text, Some(dir))
}

/// A wavy open path of `n` points and a closed track of `n` points.
fn wavy(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            [12.0 * u, 1.5 * (2.0 * std::f64::consts::PI * u).sin()]
        })
        .collect()
}

fn oval(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [6.0 * a.cos() + 0.8 * (2.0 * a).sin(), 3.0 * a.sin()]
        })
        .collect()
}

fn points_json(pts: &[[f64; 2]]) -> String {
    let inner: Vec<String> = pts
        .iter()
        .map(|p| format!("[{:?}, {:?}]", p[0], p[1]))
        .collect();
    format!("[{}]", inner.join(", "))
}

/// Two problems' paths are the same to 1e-12 of their length, everywhere.
fn same_path(a: &Problem, b: &Problem) {
    let (la, lb) = (a.path.length(), b.path.length());
    assert!((la - lb).abs() <= 1e-12 * la, "lengths {la} {lb}");
    for k in 0..=997 {
        let s = la * k as f64 / 997.0;
        let d = (a.path.point(s) - b.path.point(s)).norm();
        assert!(d <= 1e-12 * la, "at {s}: {d}");
    }
}

/// A CSV (header with extra columns, comments, spaces, a BOM, a repeated point) and a ROS
/// nav_msgs/Path as `ros2 topic echo --once` prints it read to the same problem as the
/// points; the ROS path's first orientation is the start heading.
#[test]
fn csv_and_ros_paths_read_to_the_problem_of_their_points() {
    let dir = scratch("same");
    let pts = wavy(301);
    let mut csv = String::from("\u{feff}# exported by a planner\nid, y ,x,width\n");
    for (i, p) in pts.iter().enumerate() {
        csv.push_str(&format!("{i}, {:?} ,{:?},0.8\n", p[1], p[0]));
        if i == 100 {
            csv.push_str("# the planner repeats a point\n");
            csv.push_str(&format!("{i}, {:?} ,{:?},0.8\n", p[1], p[0]));
        }
    }
    write(&dir, "plan.csv", &csv);
    let yaw = 0.3f64;
    let mut yaml =
        String::from("header:\n  stamp:\n    sec: 17\n    nanosec: 5\n  frame_id: map\nposes:\n");
    for (i, p) in pts.iter().enumerate() {
        let (qz, qw) = if i == 0 {
            ((0.5 * yaw).sin(), (0.5 * yaw).cos())
        } else {
            (0.0, 1.0)
        };
        yaml.push_str(&format!(
            "- header:\n    stamp:\n      sec: 17\n      nanosec: 5\n    frame_id: map\n  pose:\n    position:\n      x: {:?}\n      y: {:?}\n      z: 0.0\n    orientation:\n      x: 0.0\n      y: 0.0\n      z: {qz:?}\n      w: {qw:?}\n",
            p[0], p[1]
        ));
    }
    yaml.push_str("---\n");
    write(&dir, "plan.yaml", &yaml);
    let timing = r#", "timing": {"speed": 0.3}"#;
    let by_points = problem_in(
        &dir,
        &format!(r#"{{"points": {}}}"#, points_json(&pts)),
        timing,
    )
    .expect("the points");
    let by_csv = problem_in(&dir, r#"{"csv": "plan.csv"}"#, timing).expect("the CSV");
    let by_ros = problem_in(&dir, r#"{"ros_path": "plan.yaml"}"#, timing).expect("the YAML");
    same_path(&by_points, &by_csv);
    same_path(&by_points, &by_ros);
    assert_eq!(by_csv.grid, by_points.grid);
    assert!(by_csv.warnings.contains(&Warning::RepeatedPointsDropped {
        field: "path".to_string(),
        count: 1
    }));
    assert!(
        (by_ros.start.heading - yaw).abs() < 1e-12,
        "{}",
        by_ros.start.heading
    );
    // start.heading, when given, wins over the orientation.
    let given = problem_in(
        &dir,
        r#"{"ros_path": "plan.yaml"}"#,
        r#", "start": {"heading": 1.0}, "timing": {"speed": 0.3}"#,
    )
    .expect("the YAML");
    assert_eq!(given.start.heading, 1.0);
    // Columns by other names, and a file found from the problem file's own directory.
    let renamed = csv.replace("id, y ,x,width", "id, north ,east,width");
    write(&dir, "renamed.csv", &renamed);
    let problem_file = dir.join("problem.json");
    std::fs::write(
        &problem_file,
        format!(
            r#"{{{ROBOT}, "limits": {{"wheel_speed": 20.0}}, "path": {{"csv": "renamed.csv", "columns": ["east", "north"]}}, "timing": {{"speed": 0.3}}}}"#
        ),
    )
    .expect("a problem file");
    let read = Problem::read(&problem_file).expect("the problem file");
    same_path(&by_points, &read);
    // The data is in the hash: the same problem over other data is another problem.
    write(&dir, "plan.csv", &csv.replace("0.8\n", "0.9\n"));
    let changed = problem_in(&dir, r#"{"csv": "plan.csv"}"#, timing).expect("the CSV");
    assert_eq!(changed.hash, by_csv.hash, "columns not read are not data");
    write(
        &dir,
        "plan.csv",
        &csv.replacen(", 0.0 ,0.0,", ", 0.001 ,0.0,", 1),
    );
    let moved = problem_in(&dir, r#"{"csv": "plan.csv"}"#, timing).expect("the CSV");
    assert_ne!(moved.hash, by_csv.hash);
}

/// Bad files are refused by the field that names them, saying what is wrong.
#[test]
fn bad_path_files_are_refused_by_field() {
    let dir = scratch("bad");
    let cases: [(&str, &str, &str, &str, &str); 9] = [
        (
            "a.csv",
            "x,z\n0,0\n1,1\n",
            r#"{"csv": "a.csv"}"#,
            "path.csv",
            "no column `y`",
        ),
        (
            "b.csv",
            "x,y\n0,0\nnan,1\n2,2\n",
            r#"{"csv": "b.csv"}"#,
            "path.csv",
            "line 3, column x",
        ),
        (
            "c.csv",
            "x,y\n0,0\nabc,1\n",
            r#"{"csv": "c.csv"}"#,
            "path.csv",
            "is not a number",
        ),
        (
            "d.csv",
            "x,y\n0,0\n",
            r#"{"csv": "d.csv"}"#,
            "path.csv",
            "holds 1 point(s)",
        ),
        ("e.csv", "", r#"{"csv": "e.csv"}"#, "path.csv", "no header"),
        (
            "f.yaml",
            "header:\n  frame_id: map\n",
            r#"{"ros_path": "f.yaml"}"#,
            "path.ros_path",
            "has no `poses`",
        ),
        (
            "g.yaml",
            "poses:\n- pose:\n    position: {x: .nan, y: 0}\n",
            r#"{"ros_path": "g.yaml"}"#,
            "path.ros_path",
            "poses[0].pose.position.x: must be a finite number",
        ),
        (
            "h.yaml",
            "poses: [",
            r#"{"ros_path": "h.yaml"}"#,
            "path.ros_path",
            "not a nav_msgs/Path",
        ),
        (
            "i.csv",
            "x,y\n0,0\n1,0\n",
            r#"{"csv": "missing.csv"}"#,
            "path.csv",
            "cannot read",
        ),
    ];
    for (file, text, path, field, message) in cases {
        write(&dir, file, text);
        let err = problem_in(&dir, path, "").expect_err(file);
        assert_eq!(err.path, field, "{file}: {err}");
        assert!(err.message.contains(message), "{file}: {err}");
    }
    let refused: [(&str, &str, &str); 7] = [
        (
            r#"{"points": [[0, 0], [1, 0]], "csv": "i.csv"}"#,
            "",
            "path",
        ),
        (r#"{}"#, "", "path"),
        (
            r#"{"line": {"start": [0, 0], "end": [1, 0]}, "closed": true}"#,
            "",
            "path.closed",
        ),
        (
            r#"{"points": [[0, 0], [1, 0], [1, 1]], "laps": 2}"#,
            "",
            "path.laps",
        ),
        (
            r#"{"points": [[0, 0], [1, 0], [1, 1]], "closed": true, "laps": 0}"#,
            "",
            "path.laps",
        ),
        (
            r#"{"points": [[0, 0], [1, 0]], "columns": ["a", "b"]}"#,
            "",
            "path.columns",
        ),
        (
            r#"{"points": [[0, 0], [1, 0], [1, 1]], "closed": true}"#,
            r#", "timing": {"times": [0, 1, 2]}"#,
            "timing.times",
        ),
    ];
    for (path, rest, field) in refused {
        let err = problem_in(&dir, path, rest).expect_err(path);
        assert_eq!(err.path, field, "{path}: {err}");
    }
}

/// The schedule is asked for only by what uses it, and named when missing; the flying lap
/// needs a closed track of one lap and sets its own boundary speeds.
#[test]
fn timing_is_needed_only_where_it_is_used() {
    let dir = scratch("timing");
    let line = r#"{"line": {"start": [0, 0], "end": [3, 0]}}"#;
    let p = problem_in(&dir, line, "").expect("time-optimal needs no schedule");
    assert!(p.desired.is_none());
    let done = tool::refine(&p).expect("a law");
    assert!(done.file.duration > 0.0);
    let err = tool::check(&p).expect_err("check tests the desired trajectory");
    assert_eq!(err.path, "timing");
    for objective in ["minimal_warp", "global_rescale", "online_gamma"] {
        let err = problem_in(&dir, line, &format!(r#", "objective": "{objective}""#))
            .expect_err(objective);
        assert_eq!(err.path, "timing", "{objective}: {err}");
        assert!(err.message.contains(objective), "{err}");
    }
    let closed = r#"{"points": [[0, 0], [4, 0], [4, 3], [0, 3]], "closed": true}"#;
    let refused = [
        (line, r#", "objective": "flying_lap""#, "objective"),
        (
            r#"{"points": [[0, 0], [4, 0], [4, 3], [0, 3]], "closed": true, "laps": 2}"#,
            r#", "objective": "flying_lap""#,
            "path.laps",
        ),
        (
            closed,
            r#", "objective": "flying_lap", "boundary": {"start_speed": 0.1}"#,
            "boundary",
        ),
    ];
    for (path, rest, field) in refused {
        let err = problem_in(&dir, path, rest).expect_err(rest);
        assert_eq!(err.path, field, "{rest}: {err}");
    }
}

/// A closed track's laps: n laps from rest take n flying laps plus what starting from rest
/// and stopping at the end cost, the same for one, two and three laps, and the flying lap
/// starts and ends at one speed within the limits.
#[test]
fn laps_take_flying_laps_plus_the_start_and_the_stop() {
    let dir = scratch("laps");
    let track = points_json(&oval(120));
    let run = |laps: usize, objective: &str| {
        let path = format!(r#"{{"points": {track}, "closed": true, "laps": {laps}}}"#);
        let p = problem_in(
            &dir,
            &path,
            &format!(r#", "objective": "{objective}", "grid": {}"#, 400 * laps),
        )
        .expect("a closed track");
        tool::refine(&p).expect("a law").file
    };
    let fly = run(1, "flying_lap");
    let speeds = (fly.speed[0], fly.speed[fly.speed.len() - 1]);
    assert!(speeds.0 > 0.1, "a flying lap is flying: {speeds:?}");
    assert!(
        (speeds.0 - speeds.1).abs() <= 1e-12 * speeds.0,
        "{speeds:?}"
    );
    assert!(fly.max_wheel_speed <= 20.0 && fly.max_wheel_accel.expect("limited") <= 40.0);
    // Without an acceleration limit the speed may jump: the flying lap is the time-optimal
    // lap, with no warning about boundary speeds.
    let path = format!(r#"{{"points": {track}, "closed": true}}"#);
    let lap = |objective: &str| {
        let text = format!(
            r#"{{{ROBOT}, "limits": {{"wheel_speed": 20.0}}, "path": {path}, "objective": "{objective}", "grid": 400}}"#
        );
        tool::refine(&Problem::from_json_in(&text, Some(&dir)).expect("a track"))
            .expect("a law")
            .file
    };
    let (free, fastest) = (lap("flying_lap"), lap("time_optimal"));
    assert_eq!(free.t, fastest.t);
    assert!(free.warnings.is_empty(), "{:?}", free.warnings);
    let t: Vec<f64> = (1..=3).map(|n| run(n, "time_optimal").duration).collect();
    let transient = t[0] - fly.duration;
    assert!(
        transient > 0.0,
        "from rest is slower: {t:?} {}",
        fly.duration
    );
    for (n, tn) in t.iter().enumerate() {
        let laps = (n + 1) as f64;
        let extra = tn - laps * fly.duration;
        assert!(
            (extra - transient).abs() <= 2e-4 * tn,
            "{laps} laps: {tn} s = {laps} x {} s + {extra} s (one lap: + {transient} s)",
            fly.duration
        );
    }
}

/// Simpson's rule of the samples `f` at spacing `h`, from sample 0 to each even sample.
fn simpson(f: &[f64], h: f64) -> Vec<f64> {
    let mut out = vec![0.0];
    for k in (2..f.len()).step_by(2) {
        let last = out[out.len() - 1];
        out.push(last + h / 3.0 * (f[k - 2] + 4.0 * f[k - 1] + f[k]));
    }
    out
}

/// The CSV and the JointTrajectory written for a law, read back and integrated through the
/// kinematic model (eq. 1), reproduce the law's path to 1e-6 m; the heading follows from
/// the wheel angles.
#[test]
fn trajectories_read_back_reproduce_the_path() {
    let dir = scratch("traj");
    let path = format!(r#"{{"points": {}}}"#, points_json(&wavy(201)));
    for rest in [
        r#", "grid": 1000"#,
        r#", "grid": 1000, "controller": {"switching": {"boundary_layer": 0.01}}, "start": {"heading": 2.0}"#,
    ] {
        let p = problem_in(&dir, &path, rest).expect("a problem");
        let done = tool::refine(&p).expect("a law");
        let rate = 1000.0;
        let traj = trajectory::sample(&p, &done.refined.timing, rate).expect("samples");
        // The CSV, parsed back.
        let text = trajectory::csv(&traj);
        let mut rows = text.lines();
        assert_eq!(rows.next(), Some("t,s,x,y,heading,v,omega,u_left,u_right"));
        let cols: Vec<Vec<f64>> = rows
            .map(|r| r.split(',').map(|v| v.parse().expect("a number")).collect())
            .collect();
        let col = |i: usize| -> Vec<f64> { cols.iter().map(|r| r[i]).collect() };
        let (t, x, y, heading, ul, ur) = (col(0), col(2), col(3), col(4), col(7), col(8));
        assert_eq!(t, traj.t);
        // Uniform spacing but for the last sample: integrate over the uniform part.
        let n = t.len() - 1;
        let uniform = if (t[n] - t[n - 1] - 1.0 / rate).abs() < 1e-12 {
            n + 1
        } else {
            n
        };
        let m = uniform - (uniform + 1) % 2;
        let (mut vx, mut vy) = (vec![], vec![]);
        for k in 0..m {
            let (v, _) = p.robot.velocity(
                heading[k],
                diffdrive_refine::robot::WheelSpeeds {
                    left: ul[k],
                    right: ur[k],
                },
            );
            vx.push(v.x);
            vy.push(v.y);
        }
        let (ix, iy) = (simpson(&vx, 1.0 / rate), simpson(&vy, 1.0 / rate));
        let mut worst = 0.0f64;
        for (j, k) in (0..m).step_by(2).enumerate() {
            let e = (x[0] + ix[j] - x[k]).hypot(y[0] + iy[j] - y[k]);
            worst = worst.max(e);
        }
        assert!(
            worst < 1e-6,
            "{rest}: the CSV's wheel speeds integrate to {worst} m off its path"
        );
        // The JointTrajectory, parsed back: its wheel angles give the heading, its speeds the
        // path.
        let yaml = trajectory::joint_trajectory_yaml(&traj, ["l", "r"]).expect("YAML");
        let msg: trajectory::JointTrajectory = serde_saphyr::from_str_with_options(
            &yaml,
            diffdrive_refine::front::path_files::yaml_options(),
        )
        .expect("it reads back");
        assert_eq!(msg.joint_names, ["l", "r"]);
        assert_eq!(msg.points.len(), t.len());
        let k_turn = p.robot.wheel_radius() / p.robot.wheel_separation();
        let mut worst_heading = 0.0f64;
        for (k, pt) in msg.points.iter().enumerate() {
            assert!((pt.time_from_start.seconds() - t[k]).abs() <= 1e-9);
            let beta = heading[0] + k_turn * (pt.positions[1] - pt.positions[0]);
            worst_heading = worst_heading.max((beta - heading[k]).abs());
            assert_eq!(pt.velocities, [ul[k], ur[k]]);
        }
        // Dead reckoning: the heading from the wheel angles, the path from the wheel speeds.
        let (mut vx, mut vy) = (vec![], vec![]);
        for pt in &msg.points[..m] {
            let beta = heading[0] + k_turn * (pt.positions[1] - pt.positions[0]);
            let (v, _) = p.robot.velocity(
                beta,
                diffdrive_refine::robot::WheelSpeeds {
                    left: pt.velocities[0],
                    right: pt.velocities[1],
                },
            );
            vx.push(v.x);
            vy.push(v.y);
        }
        let (ix, iy) = (simpson(&vx, 1.0 / rate), simpson(&vy, 1.0 / rate));
        let mut worst = 0.0f64;
        for (j, k) in (0..m).step_by(2).enumerate() {
            worst = worst.max((x[0] + ix[j] - x[k]).hypot(y[0] + iy[j] - y[k]));
        }
        assert!(
            worst_heading < 1e-7,
            "{rest}: heading from the wheel angles off by {worst_heading}"
        );
        assert!(
            worst < 1e-6,
            "{rest}: the JointTrajectory dead-reckons to {worst} m off the path"
        );
        // The accelerations are the speeds' derivative (central differences, away from the
        // law's node switches).
        let mut close = 0usize;
        for k in 1..m - 1 {
            let pts = &msg.points;
            let d = (pts[k + 1].velocities[0] - pts[k - 1].velocities[0]) * rate / 2.0;
            if (d - pts[k].accelerations[0]).abs() <= 1e-3 * (1.0 + d.abs()) {
                close += 1;
            }
        }
        assert!(
            close as f64 >= 0.95 * (m - 2) as f64,
            "{rest}: {close} of {}",
            m - 2
        );
    }
}
