//! Time-warp refinement: optimality, the two time-optimal solvers against each other, the
//! dense-resampling guarantees and the closed-loop guarantee.

mod common;

use std::sync::Arc;

use common::{heading_amplification, practical_robot, smooth_points};
use diffdrive_refine::front::paper::*;
use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    carry::{max_rod_error, plan_paths},
    compatibility::SufficientBound,
    front::tool,
    front::Problem,
    refine::{
        shared_time_optimal, Boundary, SharedMember, SharedSettings, SolveStatus,
        TimeOptimalSolver, DEFAULT_MARGIN, ROUNDING_EXCESS,
    },
    sim::simulate_fleet,
    steering::Switching,
    timing::{ConstantSpeed, SampledTiming, SpeedLaw, SpeedSource},
};
use nalgebra::Vector2;
use proptest::prelude::*;

fn spline(pts: &[[f64; 2]]) -> Arc<dyn Path> {
    Arc::new(Spline::new(pts).expect("distinct points"))
}

fn geometry(
    robot: Robot,
    path: Arc<dyn Path>,
    start: Pose,
    switching: Switching,
) -> ClosedLoopGeometry {
    let steering = SteeringSettings {
        eta: 0.3,
        switching,
    };
    ClosedLoopGeometry::new(robot, path, start, steering).expect("reaches the end")
}

fn test_paths() -> Vec<(Arc<dyn Path>, Pose)> {
    vec![
        (
            Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.0)).expect("valid"))
                as Arc<dyn Path>,
            Pose::new(0.0, 0.1, 2.0).expect("valid"),
        ),
        (
            spline(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]),
            Pose::new(0.0, -0.05, 0.0).expect("valid"),
        ),
        (
            Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 0.8, 0.0, 3.0).expect("valid")),
            Pose::new(0.8, 0.0, std::f64::consts::PI).expect("valid"),
        ),
    ]
}

fn settings(n: usize) -> RefineSettings {
    RefineSettings {
        grid: Grid::Uniform(n),
        ..RefineSettings::default()
    }
}

#[test]
fn velocity_only_duration_is_the_integral_of_ds_over_vmax() {
    let robot = Robot::table_i();
    for (path, start) in test_paths() {
        let geo = geometry(robot, path, start, Switching::BoundaryLayer(0.01));
        let limits = Limits::new(10.0);
        // Reference: the integral by a fine midpoint rule, independent of the refiner's grid.
        let um = 10.0 * (1.0 - limits.margin);
        let m = 400_000;
        let h = geo.travel() / m as f64;
        let integral: f64 = (0..m)
            .map(|k| {
                let smp = geo.sample((k as f64 + 0.5) * h);
                h * geo.wheel_path(&smp).max_rate() / um
            })
            .sum();
        let mut errors = vec![];
        for n in [1000, 4000] {
            let r = Refiner::new(&geo, limits, settings(n))
                .expect("valid")
                .solve(Objective::TimeOptimal)
                .expect("feasible");
            errors.push((r.report.duration - integral) / integral);
        }
        // Never faster than the limits allow, and converging with the grid.
        assert!(errors.iter().all(|&e| e >= -1e-9), "{errors:?}");
        assert!(errors[1] < 2e-3 && errors[1] < errors[0], "{errors:?}");
    }
}

/// The test paths again, each started on the path in the steady heading (tangent + pi).
fn steady_starts() -> Vec<(Arc<dyn Path>, Pose)> {
    test_paths()
        .into_iter()
        .map(|(path, _)| {
            let f = path.frame(0.0);
            let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + std::f64::consts::PI)
                .expect("finite");
            (path, start)
        })
        .collect()
}

fn reach_and_socp(geo: &ClosedLoopGeometry) -> (Refined, Refined) {
    let limits = Limits::new(10.0).with_accel(40.0);
    let reach = Refiner::new(geo, limits, settings(1000))
        .expect("valid")
        .solve(Objective::TimeOptimal)
        .expect("feasible");
    let socp_settings = RefineSettings {
        solver: TimeOptimalSolver::Socp,
        ..settings(1000)
    };
    let socp = Refiner::new(geo, limits, socp_settings)
        .expect("valid")
        .solve(Objective::TimeOptimal)
        .expect("feasible");
    assert!(matches!(
        socp.report.solver.status,
        SolveStatus::Solved | SolveStatus::AlmostSolved
    ));
    (reach, socp)
}

#[test]
fn reachability_pass_agrees_with_the_socp() {
    let robot = Robot::table_i();
    for switching in [Switching::Sign, Switching::BoundaryLayer(0.01)] {
        for (path, start) in steady_starts() {
            let (reach, socp) = reach_and_socp(&geometry(robot, path, start, switching));
            // From a steady start no wheel nearly stops: the pass certifies itself.
            assert_eq!(reach.report.solver.status, SolveStatus::Exact);
            let rel = (reach.report.duration - socp.report.duration).abs() / socp.report.duration;
            assert!(
                rel < 1e-6,
                "{switching:?}: reach {} vs socp {} ({rel:e})",
                reach.report.duration,
                socp.report.duration
            );
        }
    }
}

#[test]
fn reachability_pass_is_exact_through_heading_transients() {
    // Where a wheel nearly stops in a transient, a decreasing bound can decide the greedy
    // choice; the pass then solves a small window around it exactly (status Solved) and
    // splices it in. Either way the duration is the SOCP's on the same grid.
    let robot = Robot::table_i();
    let (mut certified, mut windowed) = (0, 0);
    for switching in [Switching::Sign, Switching::BoundaryLayer(0.01)] {
        for (path, start) in test_paths() {
            let (reach, socp) = reach_and_socp(&geometry(robot, path, start, switching));
            let gap = (reach.report.duration - socp.report.duration) / socp.report.duration;
            assert!(gap.abs() < 1e-9, "{switching:?}: gap {gap:e}");
            // The windows do not fall back to the whole problem.
            assert!(
                reach.report.warnings.is_empty(),
                "{:?}",
                reach.report.warnings
            );
            if reach.report.solver.status == SolveStatus::Exact {
                certified += 1;
            } else {
                windowed += 1;
                assert!(
                    reach.report.solver.iterations < socp.report.solver.iterations * 3,
                    "windows cost {} iterations, the whole SOCP {}",
                    reach.report.solver.iterations,
                    socp.report.solver.iterations
                );
            }
        }
    }
    // Both branches are exercised by these starts.
    assert!(certified > 0 && windowed > 0, "{certified} / {windowed}");
}

#[test]
fn every_constraint_holds_on_the_output() {
    let robot = Robot::table_i();
    for (path, start) in test_paths() {
        let geo = geometry(robot, path, start, Switching::BoundaryLayer(0.01));
        let limits = Limits::new(12.0).with_accel(30.0);
        let r = Refiner::new(&geo, limits, settings(1000))
            .expect("valid")
            .solve(Objective::TimeOptimal)
            .expect("feasible");
        let law = &r.timing;
        let v = law.node_speeds();
        assert_eq!(v[0], 0.0, "starts at rest");
        assert!(v[v.len() - 1] < 1e-12, "ends at rest");
        // Independent check on a grid 20 times finer than the nodes, from the geometry.
        let k = 20_000;
        let mut worst = (0.0f64, 0.0f64);
        for j in 0..k {
            let sigma = geo.travel() * (j as f64 + 0.5) / k as f64;
            let t = law.time_at(sigma);
            let speed = law.speed(t);
            let acc = (law.speed(t + 1e-7) - law.speed((t - 1e-7).max(0.0)))
                / (t + 1e-7 - (t - 1e-7).max(0.0));
            let wp = geo.wheel_path(&geo.sample(sigma));
            for d in 0..wp.count {
                for (q1, q2) in [
                    (wp.first[d].left, wp.second[d].left),
                    (wp.first[d].right, wp.second[d].right),
                ] {
                    worst.0 = worst.0.max((q1 * speed).abs());
                    worst.1 = worst.1.max((q1 * acc + q2 * speed * speed).abs());
                }
            }
        }
        assert!(worst.0 <= 12.0, "wheel speed {}", worst.0);
        assert!(worst.1 <= 30.0 * 1.001, "wheel acceleration {}", worst.1);
        assert!(r.report.max_wheel_speed <= 12.0 && r.report.speed_excess == 0.0);
    }
}

#[test]
fn optimality_under_speed_limits() {
    let robot = Robot::table_i();
    for (path, start) in test_paths() {
        let geo = geometry(robot, path.clone(), start, Switching::Sign);
        let r = Refiner::new(&geo, Limits::new(10.0), settings(1000)).expect("valid");
        let desired = ConstantSpeed::new(0.35, path.length()).expect("valid");
        let d: &dyn TimingLaw = &desired;
        let fastest = r.solve(Objective::TimeOptimal).expect("feasible");
        let warp = r.solve(Objective::MinimalWarp(d)).expect("feasible");
        let online = r.solve(Objective::OnlineGamma(d)).expect("feasible");
        let paper = r
            .solve(Objective::GlobalRescale(d, SufficientBound::TheoremII))
            .expect("feasible");
        let tight = r
            .solve(Objective::GlobalRescale(d, SufficientBound::TightDisc))
            .expect("feasible");
        for other in [&warp, &online, &paper, &tight] {
            assert!(
                fastest.report.duration <= other.report.duration * (1.0 + 1e-12),
                "{:?}",
                other.objective
            );
            assert!(
                other.report.max_wheel_speed <= 10.0,
                "{:?}",
                other.objective
            );
        }
        let dev = |x: &Refined| x.report.schedule_deviation.expect("has a schedule").rms;
        assert!(
            dev(&warp) <= dev(&online) * (1.0 + 1e-9) + 1e-9,
            "{} vs {}",
            dev(&warp),
            dev(&online)
        );
        assert!(dev(&warp) <= dev(&paper) * (1.0 + 1e-9) + 1e-9);
        assert!(dev(&warp) <= dev(&tight) * (1.0 + 1e-9) + 1e-9);
        assert!(tight.report.duration <= paper.report.duration);
    }
}

#[test]
fn minimal_warp_keeps_an_admissible_schedule() {
    let robot = Robot::table_i();
    // Started on the path, so that the desired schedule can be met from the first moment.
    for (path, start) in steady_starts() {
        let geo = geometry(robot, path.clone(), start, Switching::BoundaryLayer(0.01));
        let r = Refiner::new(&geo, Limits::new(20.0), settings(1000)).expect("valid");
        // Slow enough to be admissible everywhere (well inside the tight disc).
        let desired = ConstantSpeed::new(0.1, path.length()).expect("valid");
        let warp = r.solve(Objective::MinimalWarp(&desired)).expect("feasible");
        let dev = warp.report.schedule_deviation.expect("schedule");
        assert!(
            dev.max < 1e-9 * times_end(&warp),
            "{dev:?} of {} s",
            times_end(&warp)
        );
        // Too fast a schedule: never faster than the limits.
        let fast = ConstantSpeed::new(1.0, path.length()).expect("valid");
        let warp = r.solve(Objective::MinimalWarp(&fast)).expect("feasible");
        assert!(warp.report.max_wheel_speed <= 20.0 * (1.0 - DEFAULT_MARGIN) * (1.0 + 1e-9));
    }
}

/// A law's duration: what a node-time deviation is measured against.
fn times_end(r: &Refined) -> f64 {
    r.report.duration
}

/// The minimal-warp objective: the sum of squared node-time differences.
fn deviation_of(times: &[f64], desired: &[f64]) -> f64 {
    times
        .iter()
        .zip(desired)
        .map(|(a, b)| (a - b) * (a - b))
        .sum()
}

#[test]
fn minimal_warp_solves_slow_schedules_from_rest() {
    // Slow schedules from rest on the S-curve, at 200 and 2000 segments, from the steady
    // heading and facing along the path: a law from rest must lag and then catch up, and the
    // law through the node times alone alternates between rest and twice the speed, which
    // these limits allow. The warp is solved, within the limits, with no warning, and runs
    // at the schedule's speed away from the ends: no node speed in the middle half of the
    // path more than 2 % off it (the alternating law is 100 % off at every node).
    let robot = Robot::table_i();
    let path = spline(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]);
    let f = path.frame(0.0);
    for heading in [std::f64::consts::PI, 0.2] {
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + heading).expect("valid");
        let geo = geometry(robot, path.clone(), start, Switching::BoundaryLayer(0.01));
        for n in [200, 2000] {
            let r =
                Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), settings(n)).expect("valid");
            for speed in [0.02, 0.05, 0.1] {
                let desired = ConstantSpeed::new(speed, path.length()).expect("valid");
                let warp = r.solve(Objective::MinimalWarp(&desired)).expect("feasible");
                let report = &warp.report;
                assert_eq!(report.solver.status, SolveStatus::Solved, "{report:?}");
                assert!(report.warnings.is_empty(), "{:?}", report.warnings);
                assert!(report.speed_excess < 1e-6);
                assert!(report.accel_excess.is_some_and(|e| e < 1e-6));
                let s = warp.path_arc_lengths();
                let length = path.length();
                for (k, v) in warp.timing.node_speeds().iter().enumerate() {
                    if s[k] > 0.25 * length && s[k] < 0.75 * length {
                        // The travelled distance per path arc length is near 1 here.
                        assert!(
                            (v / speed - 1.0).abs() < 0.02,
                            "n = {n}, {speed} m/s: node {k} at {v} m/s"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn minimal_warp_under_an_acceleration_limit() {
    let robot = Robot::table_i();
    let limits = Limits::new(10.0).with_accel(40.0);
    for (path, start) in steady_starts() {
        let geo = geometry(robot, path.clone(), start, Switching::BoundaryLayer(0.01));
        let r = Refiner::new(&geo, limits, settings(1000)).expect("valid");
        let fastest = r.solve(Objective::TimeOptimal).expect("feasible");
        for speed in [0.15, 0.25, 0.4] {
            let desired = ConstantSpeed::new(speed, path.length()).expect("valid");
            let warp = r.solve(Objective::MinimalWarp(&desired)).expect("feasible");
            // Within the limits on the dense resampling, at rest at both ends.
            assert!(
                warp.report.speed_excess < 1e-6
                    && warp.report.accel_excess.is_some_and(|e| e < 1e-6)
            );
            let v = warp.timing.node_speeds();
            assert!(v[0] == 0.0 && v[v.len() - 1] == 0.0);
            // Never faster than the fastest law under the same limits, to the accuracy of the
            // QPs: an AlmostSolved one holds the (margined) limits only to Clarabel's reduced
            // tolerance, and a law 3e-7 over the acceleration limit can be 2e-9 faster.
            let tol = match warp.report.solver.status {
                SolveStatus::Solved => 1e-9,
                _ => 1e-6,
            };
            assert!(
                fastest.report.duration <= warp.report.duration * (1.0 + tol),
                "{} vs {} ({:?})",
                fastest.report.duration,
                warp.report.duration,
                warp.report.solver
            );
            // Never worse than any uniformly slowed fastest law (all admissible: speeds and
            // accelerations scale by k and k^2), nor than the fastest law itself.
            let t: Vec<f64> = fastest
                .path_arc_lengths()
                .iter()
                .map(|&s| desired.time_at(s))
                .collect();
            let ours = deviation_of(warp.timing.node_times(), &t);
            let tau = fastest.timing.node_times();
            let best_slowed = (1..=400)
                .map(|j| {
                    let k = j as f64 / 400.0;
                    let slowed: Vec<f64> = tau.iter().map(|x| x / k).collect();
                    deviation_of(&slowed, &t)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                ours <= best_slowed * (1.0 + 1e-9),
                "{ours} vs {best_slowed}"
            );
            let rms = warp.report.schedule_deviation.expect("schedule").rms;
            assert!((rms * rms * t.len() as f64 - ours).abs() <= 1e-9 * (1.0 + ours));
        }
        // An admissible desired schedule (the fastest law slowed by 0.8, by path arc length)
        // comes back unchanged.
        let s = fastest.path_arc_lengths().to_vec();
        let times: Vec<f64> = fastest
            .timing
            .node_times()
            .iter()
            .map(|x| x / 0.8)
            .collect();
        let desired = SampledTiming::new(times, s).expect("increasing");
        let warp = r.solve(Objective::MinimalWarp(&desired)).expect("feasible");
        let dev = warp.report.schedule_deviation.expect("schedule");
        assert!(
            dev.max < 1e-9 * times_end(&warp),
            "{dev:?} of {} s",
            times_end(&warp)
        );
    }
}

#[test]
fn dense_excess_is_tiny_and_zero_with_strict() {
    let robot = Robot::table_i();
    let mut strict_refused = 0;
    for switching in [Switching::Sign, Switching::BoundaryLayer(0.01)] {
        for (path, start) in test_paths() {
            let geo = geometry(robot, path.clone(), start, switching);
            let limits = Limits::new(10.0).with_accel(40.0);
            let plain = Refiner::new(&geo, limits, settings(1000))
                .expect("valid")
                .solve(Objective::TimeOptimal)
                .expect("feasible");
            assert!(
                plain.report.speed_excess < 1e-6,
                "{}",
                plain.report.speed_excess
            );
            assert!(
                plain.report.accel_excess.is_some_and(|e| e < 1e-6),
                "{:?}",
                plain.report.accel_excess
            );
            let strict = RefineSettings {
                strict: true,
                ..settings(1000)
            };
            let s = Refiner::new(&geo, limits, strict.clone())
                .expect("valid")
                .solve(Objective::TimeOptimal)
                .expect("feasible");
            // Strict ends with no excess beyond rounding (one unit in the last place is not
            // an excess: it used to fail strict with margin 0).
            assert!(s.report.speed_excess <= ROUNDING_EXCESS, "{:?}", s.report);
            assert!(
                s.report.accel_excess.is_some_and(|e| e <= ROUNDING_EXCESS),
                "{:?}",
                s.report
            );
            // Bounds at the nodes only let the speed excess show between them; tightening the
            // acceleration cannot remove it, and strict says so at once.
            // (A coarse grid, so that the speed bound curves between the nodes.)
            let nodes_only = RefineSettings {
                between_nodes: false,
                grid: Grid::Uniform(40),
                ..strict.clone()
            };
            let no_margin = Limits {
                margin: 0.0,
                ..limits
            };
            let e = Refiner::new(&geo, no_margin, nodes_only)
                .expect("valid")
                .solve(Objective::TimeOptimal)
                .map(|r| r.report.speed_excess);
            match e {
                Ok(excess) => assert!(excess <= ROUNDING_EXCESS, "{excess}"),
                Err(Error::StrictNotMet { speed_excess, .. }) => {
                    assert!(speed_excess > ROUNDING_EXCESS);
                    strict_refused += 1;
                }
                Err(other) => panic!("{other}"),
            }
            // A baseline's speed jumps at the nodes: strict cannot tighten it, and says so.
            let desired = ConstantSpeed::new(0.3, path.length()).expect("valid");
            let b = Refiner::new(&geo, limits, strict)
                .expect("valid")
                .solve(Objective::OnlineGamma(&desired))
                .expect("feasible");
            assert!(b.report.accel_excess.is_some_and(|e| e > 0.0));
            assert!(
                b.report
                    .warnings
                    .iter()
                    .any(|w| matches!(w, Warning::StrictNotApplicable)),
                "{:?}",
                b.report.warnings
            );
        }
    }
    assert!(
        strict_refused > 0,
        "no speed excess between nodes was exercised"
    );
}

#[test]
fn infeasible_and_unsupported_requests_are_errors() {
    let robot = Robot::table_i();
    let (path, start) = test_paths().remove(0);
    let geo = geometry(robot, path.clone(), start, Switching::Sign);
    let too_fast = RefineSettings {
        boundary: Boundary {
            start_speed: Some(5.0),
            end_speed: None,
            ..Boundary::default()
        },
        ..settings(200)
    };
    let err = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), too_fast)
        .expect("valid")
        .solve(Objective::TimeOptimal)
        .expect_err("start speed above the limit");
    assert!(
        matches!(err, Error::BoundaryTooFast { field: "boundary.start_speed", value, largest, .. }
                 if value == 5.0 && largest > 0.1 && largest < 0.35),
        "{err}"
    );
    let end_fast = RefineSettings {
        boundary: Boundary {
            start_speed: None,
            end_speed: Some(5.0),
            ..Boundary::default()
        },
        ..settings(200)
    };
    let err = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), end_fast)
        .expect("valid")
        .solve(Objective::TimeOptimal)
        .expect_err("end speed above the limit");
    assert!(
        matches!(err, Error::BoundaryTooFast { field: "boundary.end_speed", value, largest, .. }
                 if value == 5.0 && largest > 0.1 && largest < 0.35),
        "{err}"
    );
    assert!(Refiner::new(&geo, Limits::new(-1.0), settings(200)).is_err());
    assert!(Refiner::new(
        &geo,
        Limits {
            margin: 1.0,
            ..Limits::new(1.0)
        },
        settings(200)
    )
    .is_err());
    assert!(Refiner::new(&geo, Limits::new(1.0), settings(0)).is_err());
    let bad_nodes = RefineSettings {
        grid: Grid::Nodes(vec![0.0, 1.0, 0.5, geo.travel()]),
        ..settings(1)
    };
    assert!(Refiner::new(&geo, Limits::new(1.0), bad_nodes).is_err());
}

fn max_unscaled(log: &SimLog) -> (f64, f64) {
    let g = log
        .records
        .iter()
        .map(|r| r.command.gamma)
        .fold(1.0, f64::min);
    let u = log
        .records
        .iter()
        .map(|r| r.command.unscaled.max_abs())
        .fold(0.0, f64::max);
    (g, u)
}

#[test]
fn section_v_at_um10_needs_no_online_gamma() {
    let robot = Robot::table_i();
    let plan = section_v_plan().expect("circles meet");
    let paths = plan_paths(&plan).expect("valid");
    let laws = plan.speed_laws(0.35).expect("valid");
    let starts = [
        Pose::new(2.0, 1.0, 0.0).expect("valid"),
        Pose::new(3.0, 1.0, std::f64::consts::FRAC_PI_2).expect("valid"),
    ];
    let steering = SteeringSettings::default();
    for i in 0..2 {
        // The paper's law needs gamma...
        let law = SpeedLaw::new(Arc::new(laws[i].clone()), SpeedSource::PathArcLength);
        let mut f =
            PathFollower::new(robot, paths[i].clone(), steering, law, Some(10.0)).expect("valid");
        let (log, _) = simulate(&mut f, starts[i], &SimSettings::default()).expect("valid");
        let (gamma, _) = max_unscaled(&log);
        // ...the refined ones do not, fastest or closest to the paper's schedule, with and
        // without an acceleration limit.
        let geo = ClosedLoopGeometry::new(robot, paths[i].clone(), starts[i], steering)
            .expect("reaches the end");
        let desired: &dyn TimingLaw = &laws[i];
        let limit_sets = [Limits::new(10.0), Limits::new(10.0).with_accel(40.0)];
        for (limits, objective) in limit_sets.into_iter().flat_map(|l| {
            [
                (l, Objective::TimeOptimal),
                (l, Objective::MinimalWarp(desired)),
            ]
        }) {
            let refined = Refiner::new(&geo, limits, RefineSettings::default())
                .expect("valid")
                .solve(objective)
                .expect("feasible");
            let mut f = PathFollower::new(
                robot,
                paths[i].clone(),
                steering,
                refined.speed_law(),
                Some(10.0),
            )
            .expect("valid");
            let (log, reason) =
                simulate(&mut f, starts[i], &SimSettings::default()).expect("valid");
            assert_eq!(reason, StopReason::Arrived);
            let (g, u) = max_unscaled(&log);
            assert!(
                gamma < 0.9 && g == 1.0,
                "robot {i}: online gamma {gamma}, refined gamma {g} (max |u_a| {u})"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn refined_law_drives_the_controller_without_gamma(
        robot in practical_robot(), pts in smooth_points(3..5), heading in -3.2f64..3.2,
        offset in -0.1f64..0.1, um in 5.0f64..30.0, accel in prop::option::of(20.0f64..200.0),
        layer in any::<bool>(), warp in any::<bool>(), pace in 0.3f64..1.5,
    ) {
        let path = spline(&pts);
        let f0 = path.frame(0.0);
        let p0 = f0.point + f0.normal() * offset;
        let start = Pose::new(p0.x, p0.y, heading).expect("finite");
        let switching = if layer { Switching::BoundaryLayer(0.01) } else { Switching::Sign };
        let geo = geometry(robot, path.clone(), start, switching);
        // A start whose heading balances on the unstable equilibrium (beta = theta_c) stays
        // near it along the path and amplifies every perturbation by up to e^(sigma / (L sin
        // phi)): no offline law is robust to the hold's error there, nor to a real robot's.
        // Such ill-conditioned starts are measured and left out.
        prop_assume!(heading_amplification(&geo, path.clone(), start) <= 100.0);
        let limits = Limits { wheel_accel: accel, ..Limits::new(um) };
        // The hold must be short against the heading's relaxation length L sin(phi): the sign
        // law's sampled chattering drifts the heading from the geometry's sliding average by
        // a term that grows faster than v dt / (L sin phi). At 5e-4 of it, at the fastest the
        // robot can go (Theorem I), the default margin holds; the refiner certifies that period.
        let fastest_speed = robot.wheel_radius() * um * robot.phi().tan().max(1.0);
        let period = (5e-4 * robot.axle_offset() / fastest_speed).min(1e-3);
        let refine = RefineSettings { period, ..RefineSettings::default() };
        let refiner = Refiner::new(&geo, limits, refine).expect("valid");
        let fastest = refiner.solve(Objective::TimeOptimal).expect("feasible");
        // Half the cases follow the minimal warp of a constant-speed schedule instead, from
        // well inside the limits to beyond them (pace against the fastest law's mean speed).
        let refined = if warp {
            let mean = geo.travel() / fastest.report.duration;
            let desired = ConstantSpeed::new(pace * mean, path.length()).expect("valid");
            refiner.solve(Objective::MinimalWarp(&desired)).expect("feasible")
        } else {
            fastest
        };
        // Within the simulator's 2e7 ticks (a short period and a long law may not fit).
        let duration = refined.report.duration;
        prop_assume!(1.9e7 * period > 1.5 * duration + 1.0);
        let max_time = (10.0 * duration + 1.0).min(1.9e7 * period);
        let settings = SimSettings { period, max_time, ..SimSettings::default() };
        let steering = SteeringSettings { eta: 0.3, switching };
        let mut f = PathFollower::new(robot, path, steering, refined.speed_law(), Some(um)).expect("valid");
        let (log, reason) = simulate(&mut f, start, &settings).expect("valid");
        prop_assert_eq!(reason, StopReason::Arrived);
        let (g, u) = max_unscaled(&log);
        prop_assert!(g == 1.0, "gamma {g}: max |u_a| = {u} > {um}");
    }
}

#[test]
fn shared_warp_keeps_the_rod_and_needs_no_gamma() {
    let robot = Robot::table_i();
    let plan = section_v_plan().expect("circles meet");
    let pair = SectionVPair::new(&plan, SteeringSettings::default()).expect("reaches");
    let (paths, starts, steering) = (&pair.paths, pair.starts, SteeringSettings::default());
    let members = pair.members();
    let fine = SectionVPair::shared_settings();
    let speed_only =
        shared_time_optimal(&members, plan.total_angle(), Limits::new(10.0), fine).expect("ok");
    assert!(
        speed_only.max_wheel_speed <= 10.0,
        "{}",
        speed_only.max_wheel_speed
    );
    // The carrying paths turn at the switch: with an acceleration limit the law stops there.
    let limits = Limits::new(10.0).with_accel(40.0);
    let with_accel = shared_time_optimal(&members, plan.total_angle(), limits, fine).expect("ok");
    let v = with_accel.parameter.node_speeds();
    let stops = v[1..v.len() - 1].iter().filter(|&&x| x == 0.0).count();
    assert_eq!(stops, 1, "one stop, at the switch");
    assert!(with_accel.duration > speed_only.duration);
    let accel = with_accel.max_wheel_accel.expect("limited");
    assert!(
        with_accel.max_wheel_speed <= 10.0 && accel <= 40.0 * 1.001,
        "{accel}"
    );
    // On a coarse grid the heading transient at the start varies within a segment: the dense
    // resampling shows an excess, reported; strict removes it.
    let coarse = SharedSettings {
        segments: 500,
        ..SharedSettings::default()
    };
    let plain = shared_time_optimal(&members, plan.total_angle(), limits, coarse).expect("ok");
    assert!(plain.max_wheel_accel.is_some_and(|a| a > 40.0));
    assert!(plain
        .warnings
        .iter()
        .any(|w| matches!(w, Warning::DenseExcess { .. })));
    let strict = SharedSettings {
        strict: true,
        ..coarse
    };
    let tight = shared_time_optimal(&members, plan.total_angle(), limits, strict).expect("ok");
    assert!(tight.max_wheel_accel.is_some_and(|a| a <= 40.0) && tight.rounds > 1);
    assert!(tight.duration >= plain.duration);
    // With a boundary layer robot 2 reaches the switch inside the turn, off its path: its
    // projection jumps there, which one law of the angle cannot express. An error says so.
    let layer = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.01),
    };
    let layer_geos: Vec<ClosedLoopGeometry> = (0..2)
        .map(|i| ClosedLoopGeometry::new(robot, paths[i].clone(), starts[i], layer).expect("ok"))
        .collect();
    let layer_members: Vec<SharedMember> = (0..2)
        .map(|i| SharedMember {
            geometry: &layer_geos[i],
            path_arc_length: Box::new(move |p: f64| plan.arc_length_at_angle(i, p)),
        })
        .collect();
    let err = shared_time_optimal(&layer_members, plan.total_angle(), limits, fine)
        .expect_err("the projection jumps at the switch");
    assert!(
        matches!(err, Error::Infeasible { reason, .. } if reason.contains("does not advance smoothly")),
        "{err}"
    );
    for shared in [&speed_only, &with_accel] {
        let mut followers: Vec<PathFollower> = (0..2)
            .map(|i| {
                let law = SpeedLaw::new(shared.members[i].clone(), SpeedSource::Travel);
                PathFollower::new(robot, paths[i].clone(), steering, law, Some(10.0))
                    .expect("valid")
            })
            .collect();
        let (logs, reason) = simulate_fleet(
            &mut followers,
            &starts,
            &SimSettings::default(),
            |_: &mut [Command]| {},
        )
        .expect("valid");
        assert_eq!(reason, StopReason::Arrived);
        let rod = max_rod_error(&logs[0], &logs[1], 1.0);
        let gamma = logs
            .iter()
            .flat_map(|l| &l.records)
            .map(|r| r.command.gamma)
            .fold(1.0, f64::min);
        eprintln!(
            "shared: duration {} rod {rod} gamma {gamma}",
            shared.duration
        );
        assert!(gamma == 1.0, "gamma {gamma}");
        assert!(rod < 5e-3, "rod error {rod}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The windowed reachability pass is the optimum of the discretised problem from any
    /// start: random robots and spline paths, headings all round (facing along the path,
    /// across it, in the steady heading), starts off the path, both switching laws, limits
    /// that make a wheel reverse in the transient. Its duration equals the SOCP's on the same
    /// grid to 1e-9, and with strict its law meets every limit on the dense resampling.
    #[test]
    fn windowed_pass_equals_the_socp_from_any_start(
        robot in practical_robot(), pts in smooth_points(3..6), heading in -3.2f64..3.2,
        offset in -0.1f64..0.1, um in 5.0f64..30.0, accel in 10.0f64..200.0,
        layer in any::<bool>(), graded in any::<bool>(),
    ) {
        let path = spline(&pts);
        let f0 = path.frame(0.0);
        let p0 = f0.point + f0.normal() * offset;
        let start = Pose::new(p0.x, p0.y, heading).expect("finite");
        let switching = if layer { Switching::BoundaryLayer(0.01) } else { Switching::Sign };
        let geo = geometry(robot, path, start, switching);
        let limits = Limits::new(um).with_accel(accel);
        // The default graded grid (dense in the transient, where the windows are) or a
        // uniform one.
        let grid = if graded { Grid::Graded(400) } else { Grid::Uniform(400) };
        let (reach, socp) = reach_and_socp_n(&geo, limits, grid.clone());
        let gap = (reach.report.duration - socp.report.duration) / socp.report.duration;
        prop_assert!(gap.abs() < 1e-9, "gap {gap:e}: {:?} vs {:?}", reach.report, socp.report);
        // No fallback to the whole SOCP (a dense excess between the nodes is the grid's, and
        // strict removes it below).
        prop_assert!(
            reach.report.warnings.iter().all(|w| matches!(w, Warning::DenseExcess { .. })),
            "{:?}", reach.report.warnings
        );
        let strict = RefineSettings { strict: true, grid, period: 0.0, ..RefineSettings::default() };
        let tight = Refiner::new(&geo, limits, strict)
            .expect("valid")
            .solve(Objective::TimeOptimal)
            .expect("feasible");
        prop_assert!(tight.report.speed_excess <= ROUNDING_EXCESS, "{:?}", tight.report);
        prop_assert!(tight.report.accel_excess.is_some_and(|e| e <= ROUNDING_EXCESS),
                     "{:?}", tight.report);
    }
}

/// The case the proptest above found on a graded grid: the windows' certificate accepted an
/// entry 3.6e-8 below the greedy state as met (a tolerance of 1e-7), and the spliced law was
/// 4.5e-8 slower than the SOCP's. A real robot of Table I's kind facing along a straight
/// spline, the sign law.
#[test]
fn a_window_entering_just_below_the_greedy_state_grows() {
    let robot =
        Robot::new(0.05886909763411785, 0.29679490974869943, 0.5097619532934137).expect("valid");
    let path = spline(&[
        [0.0, 0.0],
        [0.564486096877755, 0.20336038560082864],
        [1.12897219375551, 0.4067207712016573],
        [1.693458290633265, 0.610081156802486],
    ]);
    let start = Pose::new(0.0, 0.0, 0.0).expect("finite");
    let geo = geometry(robot, path, start, Switching::Sign);
    let limits = Limits::new(17.60971097281213).with_accel(10.0);
    let (reach, socp) = reach_and_socp_n(&geo, limits, Grid::Graded(400));
    let gap = (reach.report.duration - socp.report.duration) / socp.report.duration;
    assert!(gap.abs() < 1e-9, "gap {gap:e}");
}

/// Both time-optimal solvers on `geo` on `grid`.
fn reach_and_socp_n(geo: &ClosedLoopGeometry, limits: Limits, grid: Grid) -> (Refined, Refined) {
    let solve = |solver| {
        // The solvers are compared on one discretisation: the curve's rows (period 0), so that
        // a random robot too quick for a 1 ms controller is compared too.
        let s = RefineSettings {
            solver,
            grid: grid.clone(),
            period: 0.0,
            ..RefineSettings::default()
        };
        Refiner::new(geo, limits, s)
            .expect("valid")
            .solve(Objective::TimeOptimal)
            .expect("feasible")
    };
    (
        solve(TimeOptimalSolver::Reachability),
        solve(TimeOptimalSolver::Socp),
    )
}

/// The time-optimal duration at N = 1000 and 10000, with `strict` (no excess on the dense
/// resampling), against the converged optimum, on two paths from a start 0.2 rad off the
/// path's direction (a heading transient). The optimum is bounded by the exact pass on a
/// graded grid of 60000 segments and the gap to 30000 (the error that remains at 60000 is
/// below that gap for any order of convergence of at least one).
///
/// Issue 10 asks 5e-4 and 5e-5 of the default (graded) grid. Measured (`cargo run --release
/// --example convergence`): S-curve 1.1e-4 and 8e-6, the 1001-point path 7e-5 and 2e-6; on
/// uniform grids 6.6e-4 / 5.8e-5 and 4.5e-4 / 2.6e-5 (the wheel acceleration is held
/// constant on a segment, first order where the acceleration limit binds through a
/// transient), which the graded grid must beat.
#[test]
fn duration_converges_to_the_optimum() {
    let robot = Robot::table_i();
    let scurve = spline(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]);
    let pts: Vec<[f64; 2]> = (0..=1000)
        .map(|i| {
            let u = i as f64 / 1000.0;
            [12.0 * u, (3.0 * std::f64::consts::PI * u).sin()]
        })
        .collect();
    let long = spline(&pts);
    let limits = Limits::new(10.0).with_accel(40.0);
    for (path, switching) in [
        (scurve, Switching::BoundaryLayer(0.01)),
        (long, Switching::Sign),
    ] {
        let f = path.frame(0.0);
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + 0.2).expect("finite");
        let geo = geometry(robot, path, start, switching);
        let duration = |grid: Grid, strict: bool| {
            let s = RefineSettings {
                grid,
                strict,
                ..RefineSettings::default()
            };
            let r = Refiner::new(&geo, limits, s)
                .expect("valid")
                .solve(Objective::TimeOptimal)
                .expect("feasible");
            if strict {
                assert!(r.report.speed_excess <= ROUNDING_EXCESS, "{:?}", r.report);
                assert!(r.report.accel_excess.is_some_and(|e| e <= ROUNDING_EXCESS));
            }
            r.report.duration
        };
        let (fine, finer) = (
            duration(Grid::Graded(30_000), false),
            duration(Grid::Graded(60_000), false),
        );
        assert!(finer <= fine, "{finer} > {fine}");
        let remaining = fine - finer;
        for (n, target) in [(1000, 5e-4), (10_000, 5e-5)] {
            let error = |d: f64| (d - finer + remaining) / finer;
            let graded = duration(Grid::Graded(n), true);
            let uniform = duration(Grid::Uniform(n), true);
            assert!(
                error(graded) < target,
                "{switching:?} N = {n}: {:e} against {target:e} ({graded}, {fine}, {finer})",
                error(graded)
            );
            assert!(
                error(graded) < 0.5 * error(uniform),
                "{switching:?} N = {n}: graded {graded}, uniform {uniform}"
            );
            assert!(
                graded >= finer,
                "{switching:?} N = {n}: {graded} below the finest {finer}"
            );
        }
    }
}

/// An end speed no law can reach: the SOCP's infeasibility certificate becomes the exact
/// pass's error, naming the boundary speed and the largest admissible one, as with the
/// default solver.
#[test]
fn an_infeasible_socp_names_the_boundary_speed() {
    let path: Arc<dyn Path> =
        Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)).expect("a line"));
    let geo = ClosedLoopGeometry::new(
        Robot::table_i(),
        path,
        Pose::new(0.0, 0.0, 0.0).expect("finite"),
        SteeringSettings::default(),
    )
    .expect("reaches the end");
    let limits = Limits::new(10.0).with_accel(40.0);
    for solver in [TimeOptimalSolver::Reachability, TimeOptimalSolver::Socp] {
        let settings = RefineSettings {
            grid: Grid::Uniform(100),
            boundary: Boundary {
                start_speed: None,
                end_speed: Some(0.3),
                ..Boundary::default()
            },
            solver,
            ..RefineSettings::default()
        };
        let err = Refiner::new(&geo, limits, settings)
            .expect("valid")
            .solve(Objective::TimeOptimal)
            .expect_err("0.3 m/s is above what the wheels allow at the end");
        match err {
            Error::BoundaryTooFast { field, largest, .. } => {
                assert_eq!(field, "boundary.end_speed", "{solver:?}");
                assert!(largest < 0.3, "{solver:?}: {largest}");
            }
            other => panic!("{solver:?}: {other}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Between the dense samples too: the law's wheel speed per unit speed times its speed,
    /// evaluated at 60 points of every segment, stays within the margined limit, where the
    /// wheel path changes fast (robots close to the axle, sharp turns, starts facing along
    /// the path or across it, both switching laws, coarse and fine grids, graded and uniform).
    #[test]
    fn the_law_keeps_its_limit_between_the_dense_samples(
        r in 0.02f64..0.05, l in 0.03f64..0.1, phi in 0.05f64..0.4,
        turns in prop::collection::vec(-2.0f64..2.0, 3..8), step in 0.1f64..0.5,
        heading in -3.2f64..3.2, layer in any::<bool>(), graded in any::<bool>(),
        n in prop::sample::select(vec![100usize, 300, 1000]),
    ) {
        // Sharp turns: heading transients in the middle of the path, where a graded grid is
        // no denser than elsewhere.
        let pts = common::turning_points(&turns, step);
        let robot = Robot::new(r, l, phi).expect("valid");
        let path = spline(&pts);
        let f = path.frame(0.0);
        let start = Pose::new(f.point.x, f.point.y, heading).expect("finite");
        let switching = if layer { Switching::BoundaryLayer(0.01) } else { Switching::Sign };
        let steering = SteeringSettings { eta: 0.3, switching };
        let Ok(geo) = ClosedLoopGeometry::new(robot, path, start, steering) else {
            return Ok(());
        };
        let limits = Limits::new(10.0).with_accel(40.0);
        let grid = if graded { Grid::Graded(n) } else { Grid::Uniform(n) };
        let settings = RefineSettings { grid, ..RefineSettings::default() };
        let refiner = match Refiner::new(&geo, limits, settings) {
            // A transient too fast for the control period on this grid: refused by name.
            Err(Error::PeriodTooLong { .. }) => return Ok(()),
            other => other.expect("valid"),
        };
        let refined = refiner.solve(Objective::TimeOptimal).expect("feasible");
        let law = &refined.timing;
        let nodes = law.nodes();
        let margined = limits.wheel_speed * (1.0 - limits.margin);
        let mut worst: f64 = 0.0;
        for w in nodes.windows(2) {
            for j in 0..60 {
                let sigma = w[0] + (w[1] - w[0]) * (j as f64 + 0.5) / 60.0;
                let demand = law.speed_at(sigma) * geo.wheel_path(&geo.sample(sigma)).max_rate();
                worst = worst.max(demand / margined);
            }
        }
        prop_assert!(worst <= 1.0 + 1e-4, "{worst}: {} above the margined limit", worst - 1.0);
    }
}

/// A robot close to the axle (phi = 0.05, the boundary layer) on a 9.5 m polyline with square
/// corners from the sampled-loop test: its heading transients make the wheel path grow
/// several times over within a segment, where a law under the bounds at the ten dense
/// samples of each segment alone asks more than the margined limit between them
/// (BENCHMARKS.md, "The sampled loop"). Evaluated at 60 points of every segment, the law
/// stays within it at every grid, and the sampled loop that `simulate` runs keeps gamma at 1
/// and the wheels within the limit, and arrives.
#[test]
fn heading_transients_keep_the_limit_between_the_dense_samples() {
    let text = std::fs::read_to_string("tests/data/close_to_axle_transients.json").expect("data");
    for grid in [300, 320, 350, 400] {
        let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
        v["grid"] = serde_json::json!(grid);
        let p = Problem::from_json(&v.to_string()).expect("valid problem");
        let r = tool::refine(&p).expect("a law");
        let (geo, law) = (&r.geometry, &r.refined.timing);
        let (mut worst, mut at): (f64, f64) = (0.0, 0.0);
        for w in law.nodes().windows(2) {
            for j in 0..60 {
                let sigma = w[0] + (w[1] - w[0]) * (j as f64 + 0.5) / 60.0;
                let demand = law.speed_at(sigma) * geo.wheel_path(&geo.sample(sigma)).max_rate();
                if demand > worst {
                    worst = demand;
                    at = sigma;
                }
            }
        }
        let margined = p.limits.wheel_speed * (1.0 - p.limits.margin);
        let limit = tool::TimeLimit::cli(None);
        let (run, reason) =
            tool::simulate(&p, geo, Some((**law).clone()), limit, |_| {}).expect("simulated");
        assert_eq!(run.min_gamma, 1.0, "grid {grid}: {run:?}");
        assert!(
            run.max_wheel_speed <= p.limits.wheel_speed,
            "grid {grid}: {run:?}"
        );
        assert_eq!(reason, StopReason::Arrived, "grid {grid}: {run:?}");
        assert!(run.distance_to_end < 0.01, "grid {grid}: {run:?}");
        assert!(
            worst <= margined * (1.0 + 1e-6),
            "grid {grid}: {worst} > {margined} at {at}"
        );
    }
}
