//! The guarantee on what runs: a law `refine` returns without a warning, followed by
//! `simulate` (the sampled Theorem III loop: zero-order hold at the problem's control period,
//! the sign law switching per tick, or the boundary layer), needs no online scaling (gamma = 1
//! at every tick), keeps every wheel within the limit and arrives within 1 cm, on long noisy
//! polylines with kinks, square corners, near-reversals and loops, for robots down to phi =
//! 0.005 rad and L = 1 mm; where `refine` does not give it (a turn round after a
//! near-reversal; with the boundary layer phi below 0.05 rad or a start turning round within
//! a relaxation length below 1 mm) it says so with a `NotCertified` warning.

use diffdrive_refine::{
    front::{tool, Problem},
    sim::StopReason,
    warning::Warning,
};
use proptest::prelude::*;
use serde_json::{json, Value};

/// Refines `problem` with the defaults (as `refine` does), writes and reads the law back
/// (as `simulate --timing` does) and simulates it.
fn refine_and_simulate(
    problem: &Value,
) -> Option<(
    tool::RefinedFile,
    diffdrive_refine::sim::SimSummary,
    StopReason,
)> {
    let (file, run) = refine_then_simulate(problem, |_| true)?;
    let (summary, reason) = run.expect("simulated");
    Some((file, summary, reason))
}

/// As [`refine_and_simulate`], simulating only a law that `wanted` accepts.
fn refine_then_simulate(
    problem: &Value,
    wanted: impl Fn(&tool::RefinedFile) -> bool,
) -> Option<(
    tool::RefinedFile,
    Option<(diffdrive_refine::sim::SimSummary, StopReason)>,
)> {
    let p = Problem::from_json(&problem.to_string()).expect("a valid problem");
    let done = match tool::refine(&p) {
        Ok(done) => done,
        // A period too long for the robot is refused by name with the longest that works:
        // that period must then give the guarantee.
        Err(e) if e.path == "controller.period" => {
            let longest: f64 = e
                .message
                .rsplit("works here is ")
                .next()
                .and_then(|t| t.trim_end_matches(" s").parse().ok())
                .unwrap_or_else(|| panic!("no longest period in {e}"));
            let asked = problem["controller"]["period"].as_f64().expect("a period");
            assert!(longest < asked, "{e}");
            let mut retry = problem.clone();
            retry["controller"]["period"] = json!(0.9 * longest);
            return refine_then_simulate(&retry, wanted);
        }
        // `strict` that does not settle returns no law, and says so: the guarantee is about
        // the laws `refine` returns.
        Err(e) if e.path == "strict" && e.message.starts_with("after ") => return None,
        Err(e) => panic!("refined: {e}"),
    };
    if !wanted(&done.file) {
        return Some((done.file, None));
    }
    let text = serde_json::to_string(&done.file).expect("serialises");
    let law = tool::read_timing(&text, &p, &done.geometry).expect("its own law reads back");
    let run = tool::simulate(
        &p,
        &done.geometry,
        Some(law),
        tool::TimeLimit::cli(None),
        |_| {},
    )
    .expect("runs");
    Some((done.file, Some(run)))
}

/// What `refine` gave.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// A law, with the guarantee checked.
    Certified,
    /// A law with a warning that says where the sampled loop is not certified.
    Uncertified,
    /// No law (`strict` did not settle).
    NoLaw,
}

/// The guarantee for the law `refine` returns, if it returns one without saying where it is
/// not certified; `true` when it did.
fn assert_guarantee(problem: &Value, what: &str) -> bool {
    guarantee(problem, what) == Outcome::Certified
}

fn guarantee(problem: &Value, what: &str) -> Outcome {
    let uncertified = |f: &tool::RefinedFile| {
        f.warnings
            .iter()
            .any(|w| matches!(w, Warning::NotCertified { .. }))
    };
    // A law that says where it is not certified is not simulated: the guarantee is not given.
    let Some((file, run)) = refine_then_simulate(problem, |f| !uncertified(f)) else {
        return Outcome::NoLaw;
    };
    let Some((sim, reason)) = run else {
        return Outcome::Uncertified;
    };
    let warned: Vec<_> = file
        .warnings
        .iter()
        // What the start does is no warning about the law.
        .filter(|w| {
            !matches!(
                w,
                Warning::StartHeadingMoved { .. } | Warning::StartTurnsRound { .. }
            )
        })
        .collect();
    let um = problem["limits"]["wheel_speed"].as_f64().expect("a limit");
    assert!(warned.is_empty(), "{what}: warnings {warned:?}");
    assert_eq!(sim.min_gamma, 1.0, "{what}: gamma acted ({sim:?})");
    assert!(
        sim.max_wheel_speed <= um,
        "{what}: {} > {um} ({sim:?})",
        sim.max_wheel_speed
    );
    assert_eq!(reason, StopReason::Arrived, "{what}: {sim:?}");
    assert!(sim.distance_to_end < 0.01, "{what}: {sim:?}");
    Outcome::Certified
}

fn problem(points: &[[f64; 2]], robot: (f64, f64, f64), switching: Value, period: f64) -> Value {
    let h = (points[1][1] - points[0][1]).atan2(points[1][0] - points[0][0]);
    json!({
        "robot": {"wheel_radius": robot.0, "com_distance": robot.1, "phi": robot.2},
        "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
        "start": {"heading": h},
        "controller": {"eta": 0.3, "switching": switching, "period": period},
        "path": {"points": points},
        "timing": {"speed": 0.3},
    })
}

/// The follower corrects its progress from the projection: a 100 m line followed by distance
/// travelled ends at the end (the odometer alone ended 4 cm short with the sign law).
#[test]
fn a_100_m_line_is_followed_to_its_end() {
    let pts: Vec<[f64; 2]> = (0..=1000).map(|i| [0.1 * i as f64, 0.0]).collect();
    let p = problem(&pts, (0.0346, 0.05, 0.63), json!("sign"), 1e-3);
    let (_, sim, reason) = refine_and_simulate(&p).expect("a law");
    assert_eq!(reason, StopReason::Arrived, "{sim:?}");
    assert!(sim.distance_to_end < 1e-3, "{sim:?}");
    assert_eq!(sim.min_gamma, 1.0, "{sim:?}");
}

/// Close to the axle (phi = 0.05) the sign law's per-tick heading swing asks about 2 % more of
/// the wheels than the sliding curve: the law is certified for the sampled loop, so gamma
/// stays at 1 (it fell to 0.982 with the curve's bounds alone).
#[test]
fn a_kinked_polyline_close_to_the_axle_needs_no_scaling() {
    let pts: Vec<[f64; 2]> = (0..=100)
        .map(|i| {
            let x = 0.1 * i as f64;
            // A kink every metre.
            [x, 0.3 * x.sin() + if i % 10 < 5 { 0.0 } else { 0.01 }]
        })
        .collect();
    let p = problem(&pts, (0.0346, 0.05, 0.05), json!("sign"), 1e-3);
    assert!(assert_guarantee(&p, "phi 0.05"), "no law");
}

/// A boundary-layer robot whose heading relaxes within 0.23 mm: at 1.8 ms a tick would relax
/// it about three times over (the sampled loop oscillates; gamma fell to 0.59). The period is
/// refused by name with the longest that works, and that one needs no scaling (the law also
/// says it is not certified so close to the axle, phi = 0.0218: gamma stays 1 here, measured).
#[test]
fn a_period_too_long_is_refused_with_one_that_works() {
    let pts: Vec<[f64; 2]> = (0..=300)
        .map(|i| [0.02 * i as f64, 0.2 * (0.02 * i as f64).sin()])
        .collect();
    let bl = json!({"boundary_layer": 0.0133});
    let p = problem(&pts, (0.0433, 0.0105, 0.0218), bl.clone(), 1.8e-3);
    let parsed = Problem::from_json(&p.to_string()).expect("a valid problem");
    let Err(err) = tool::refine(&parsed) else {
        panic!("1.8 ms was accepted");
    };
    assert_eq!(err.path, "controller.period", "{err}");
    assert!(err.message.contains("longest period that works"), "{err}");
    // `refine_and_simulate` retries at 0.9 of the longest period named.
    let (file, sim, reason) = refine_and_simulate(&p).expect("a law");
    assert!(file.warnings.iter().any(|w| matches!(
        w,
        Warning::NotCertified {
            reason: diffdrive_refine::warning::Uncertified::CloseToAxle,
            ..
        }
    )));
    assert_eq!(sim.min_gamma, 1.0, "{sim:?}");
    assert_eq!(reason, StopReason::Arrived, "{sim:?}");
}

/// A closed square loop whose start lies 5 cm up its closing leg: the start's projection
/// searches from the path's start, not the whole loop (which found the closing leg and gave a
/// 5 cm law, "arrived"), so the law and the robot go round the whole loop.
#[test]
fn a_loop_is_followed_round_from_a_start_on_its_closing_leg() {
    let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
    for switching in [json!("sign"), json!({"boundary_layer": 0.01})] {
        let mut p = problem(&pts, (0.0346, 0.05, 0.63), switching.clone(), 1e-3);
        p["start"]["position"] = json!([0.0, 0.05]);
        p["grid"] = json!(400);
        let what = format!("square loop, {switching}");
        assert!(assert_guarantee(&p, &what), "no law");
        let (file, sim, _) = refine_and_simulate(&p).expect("a law");
        let length = diffdrive_refine::path::Spline::new(&pts)
            .map(|s| diffdrive_refine::path::Path::length(&s));
        let length = length.expect("a spline");
        assert!(
            file.s[0] < 0.01,
            "{what}: the law starts at s = {}",
            file.s[0]
        );
        assert!((file.s[file.s.len() - 1] - length).abs() < 1e-9, "{what}");
        // Round the loop at most at r Um: at least length / (r Um) seconds.
        assert!(sim.duration > length / (0.0346 * 10.0), "{what}: {sim:?}");
    }
}

/// Paths that come back near themselves are followed from where the robot is, never
/// jumping to the other branch: out and back round a hairpin 0.3 m wide, and a figure
/// eight through its crossing.
#[test]
fn out_and_back_paths_and_figure_eights_are_followed_to_the_end() {
    let mut hairpin: Vec<[f64; 2]> = (0..=100).map(|i| [0.05 * i as f64, 0.0]).collect();
    hairpin.extend((1..20).map(|i| {
        let a = std::f64::consts::PI * i as f64 / 20.0;
        [5.0 + 0.15 * a.sin(), 0.15 - 0.15 * a.cos()]
    }));
    hairpin.extend((0..=100).map(|i| [5.0 - 0.05 * i as f64, 0.3]));
    let eight: Vec<[f64; 2]> = (0..=400)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / 400.0;
            [1.5 * a.sin(), 1.5 * a.sin() * a.cos()]
        })
        .collect();
    for (pts, name) in [(&hairpin, "hairpin"), (&eight, "figure eight")] {
        for switching in [json!("sign"), json!({"boundary_layer": 0.01})] {
            let p = problem(pts, (0.0346, 0.05, 0.63), switching.clone(), 1e-3);
            assert!(
                assert_guarantee(&p, &format!("{name}, {switching}")),
                "no law"
            );
        }
    }
}

/// Points that go out and back along one line make a cusp: refused by name with its place,
/// where the follower used to chatter at the tip and stop 0.48 m from the end.
#[test]
fn a_cusp_is_refused_with_its_place() {
    let p = problem(
        &[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]],
        (0.0346, 0.05, 0.63),
        json!("sign"),
        1e-3,
    );
    let parsed = Problem::from_json(&p.to_string()).expect("a valid problem");
    let Err(err) = tool::refine(&parsed) else {
        panic!("the U-turn was refined");
    };
    assert_eq!(err.path, "path", "{err}");
    assert!(err.message.contains("s = 1 m, (1, 0)"), "{err}");
}

/// Omitted, `start.heading` is the steady heading: the path's direction at its start plus
/// pi (here the direction of a straight first stretch), with no warning and the guarantee.
/// Facing within pi/2 of the path's direction the robot turns round first, and is warned.
#[test]
fn the_start_heading_defaults_to_the_steady_one() {
    let pts: Vec<[f64; 2]> = (0..=200)
        .map(|i| {
            let t = 0.02 * i as f64;
            let bend = if t > 1.0 {
                0.3 * (t - 1.0).powi(2)
            } else {
                0.0
            };
            [0.6 * t - 0.8 * bend, 0.8 * t + 0.6 * bend]
        })
        .collect();
    let along = 0.8f64.atan2(0.6);
    for switching in [json!("sign"), json!({"boundary_layer": 0.01})] {
        let mut p = problem(&pts, (0.0346, 0.05, 0.63), switching.clone(), 1e-3);
        p["start"] = json!({});
        let parsed = Problem::from_json(&p.to_string()).expect("a valid problem");
        let steady = along - std::f64::consts::PI;
        assert!(
            (parsed.start.heading - steady).abs() < 1e-9,
            "{}",
            parsed.start.heading
        );
        assert!(parsed.warnings.is_empty(), "{:?}", parsed.warnings);
        assert!(
            assert_guarantee(&p, &format!("steady start, {switching}")),
            "no law"
        );
        for (offset, turns) in [
            (0.5, true),
            (-1.5, true),
            (2.0, false),
            (std::f64::consts::PI, false),
        ] {
            p["start"] = json!({"heading": along + offset});
            let parsed = Problem::from_json(&p.to_string()).expect("a valid problem");
            let warned = parsed
                .warnings
                .iter()
                .any(|w| matches!(w, Warning::StartTurnsRound { .. }));
            assert_eq!(
                warned, turns,
                "heading along + {offset}: {:?}",
                parsed.warnings
            );
        }
    }
}

/// A noisy polyline of `length` m with `n` points: a wandering heading, kinks, a small loop
/// and, with `corner`, a square corner, with `reversal`, a near-reversal.
fn polyline(seed: u64, length: f64, n: usize, corner: bool, reversal: bool) -> Vec<[f64; 2]> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let step = length / (n - 1) as f64;
    let (mut x, mut y, mut h) = (0.0, 0.0, 0.0);
    let mut turn = 0.0;
    let mut pts = vec![[x, y]];
    for i in 1..n {
        turn = 0.9 * turn + 0.1 * (uniform() - 0.5) * 2.0 / (step * 40.0).max(1.0);
        h += turn * step.min(1.0);
        let f = i as f64 / n as f64;
        if corner && (f - 0.3).abs() < 0.5 / n as f64 {
            h += std::f64::consts::FRAC_PI_2; // a square corner
        }
        if reversal && (f - 0.6).abs() < 0.5 / n as f64 {
            h += 3.0; // a near-reversal (172 degrees)
        }
        if (0.8..0.85).contains(&f) {
            h += 2.0 * std::f64::consts::PI * step / (0.05 * length); // a loop
        }
        let jitter = (uniform() - 0.5) * 0.02 * step;
        x += step * h.cos() + jitter;
        y += step * h.sin() - jitter;
        pts.push([x, y]);
    }
    pts
}

/// Cases in CI; `PROPTEST_CASES` or `cargo test --release --test sampled_loop -- --ignored`
/// for the long run.
fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(cases);
    // No regression file: a case is a large problem; its seed is in the failure message.
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// The robots, paths, periods and switching laws the guarantee covers. A path is 50-200 m
/// long, shortened for a slow robot so that a run is at most about 10^6 ticks (a robot of
/// phi = 0.005 moves at about 6 mm/s: 200 m would be 33,000 s).
fn case() -> impl Strategy<Value = (Value, String, bool)> {
    (
        any::<u64>(),
        50.0..200.0f64,
        500usize..3000,
        (0.02..0.1f64, prop_oneof![0.001..0.005f64, 0.005..0.1f64], prop_oneof![0.005..0.05f64, 0.05..0.8f64]),
        prop_oneof![Just(json!("sign")), (0.002..0.02f64).prop_map(|e| json!({"boundary_layer": e}))],
        0.5e-3..5e-3f64,
    )
        .prop_map(|(seed, length, n, robot, switching, period)| {
            // At the limit the robot moves at most r Um (|cos eta| + k sin eta)^-1 m/s while
            // the sign law slides, r Um with the boundary layer on the path.
            let k = 1.0 / robot.2.tan();
            let v = match switching.is_string() {
                true => robot.0 * 10.0 / (0.3f64.cos() + k * 0.3f64.sin()),
                false => robot.0 * 10.0,
            };
            // Where the robot turns round at a near-reversal `refine` says the law is not
            // certified: one sign-law path in two has one. With the boundary layer three
            // cases in four lie where its certificate holds (no near-reversal, phi of at
            // least 0.1, a relaxation length L sin phi of at least 1 mm), and the fourth
            // anywhere, with a near-reversal one time in two: there `refine` must say where
            // the law is not certified, or give the guarantee.
            let reversal = if switching.is_string() { seed % 2 == 0 } else { seed % 8 == 0 };
            // A square corner on one path in two.
            let corner = seed % 16 < 8;
            let robot = match switching.is_string() || seed % 4 == 0 {
                true => robot,
                false => {
                    let phi = robot.2.max(diffdrive_refine::geometry::CERTIFIED_MIN_PHI);
                    let relax = diffdrive_refine::geometry::CERTIFIED_MIN_RELAXATION;
                    (robot.0, robot.1.max(relax / phi.sin()), phi)
                }
            };
            // A period the refiner would refuse (`a_period_too_long_is_refused_with_one_that_works`)
            // is drawn down to one it takes: a tick relaxing the heading by at most half its
            // error (MAX_TICK_RELAXATION) where it runs at v.
            let period = period.min(0.09 * robot.1 * robot.2.sin() / v);
            let length = length.min(v * period * 3e5);
            let n = n.min((length / (0.5 * robot.1 * robot.2.sin())) as usize).max(50);
            let pts = polyline(seed, length, n, corner, reversal);
            let what = format!("seed {seed}, {length:.1} m, {n} points, robot {robot:?}, {switching}, period {period}");
            // Where the certificate holds: away from a near-reversal, with the sign law, and
            // with the boundary layer for phi of at least 0.1 rad and a start that turns the
            // robot round within a relaxation length of at least 1 mm.
            let certified = !reversal
                && (switching.is_string()
                    || (robot.2 >= diffdrive_refine::geometry::CERTIFIED_MIN_PHI
                        && robot.1 * robot.2.sin() >= diffdrive_refine::geometry::CERTIFIED_MIN_RELAXATION));
            (problem(&pts, robot, switching, period), what, certified)
        })
}

/// The guarantee where `refine` gives it, and `refine` saying where it does not: never
/// where the certificate is known to hold.
fn check(p: &Value, what: &str, certified: bool) {
    let outcome = guarantee(p, what);
    if certified {
        assert_ne!(outcome, Outcome::Uncertified, "{what}");
    }
}

proptest! {
    #![proptest_config(config(3))]
    #[test]
    fn refined_laws_need_no_scaling_and_arrive_on_long_paths((p, what, certified) in case()) {
        check(&p, &what, certified);
    }
}

proptest! {
    #![proptest_config(config(64))]
    #[test]
    #[ignore = "the long run: cargo test --release --test sampled_loop -- --ignored"]
    fn refined_laws_need_no_scaling_and_arrive_on_long_paths_long_run((p, what, certified) in case()) {
        check(&p, &what, certified);
    }
}
