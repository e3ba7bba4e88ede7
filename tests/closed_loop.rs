//! The closed-loop geometry, the Theorem III controller and the exact simulator.

mod common;

use std::sync::Arc;

use common::{practical_robot, smooth_points};
use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    geometry::GeometryOptions,
    path::{wrap_angle, Frame, Projection},
    robot::SpeedBound,
    sim::hold,
    steering::Switching,
    timing::{ConstantSpeed, SpeedLaw, SpeedSource},
};
use nalgebra::Vector2;
use proptest::prelude::*;

fn line(len: f64) -> Arc<dyn Path> {
    Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(len, 0.0)).expect("valid"))
}

fn constant(v: f64, len: f64, source: SpeedSource) -> SpeedLaw {
    SpeedLaw::new(Arc::new(ConstantSpeed::new(v, len).expect("valid")), source)
}

/// Fine RK4 on eq. (1) with constant wheel speeds: the reference for the exact hold.
fn rk4_hold(robot: &Robot, pose: &Pose, u: WheelSpeeds, dt: f64, steps: usize) -> Pose {
    let f = |q: [f64; 3]| {
        let (v, w) = robot.velocity(q[2], u);
        [v.x, v.y, w]
    };
    let h = dt / steps as f64;
    let mut q = [pose.x, pose.y, pose.heading];
    for _ in 0..steps {
        let k1 = f(q);
        let k2 = f([
            q[0] + 0.5 * h * k1[0],
            q[1] + 0.5 * h * k1[1],
            q[2] + 0.5 * h * k1[2],
        ]);
        let k3 = f([
            q[0] + 0.5 * h * k2[0],
            q[1] + 0.5 * h * k2[1],
            q[2] + 0.5 * h * k2[2],
        ]);
        let k4 = f([q[0] + h * k3[0], q[1] + h * k3[1], q[2] + h * k3[2]]);
        for i in 0..3 {
            q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    Pose {
        x: q[0],
        y: q[1],
        heading: q[2],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn exact_hold_matches_fine_rk4(robot in common::robot(), h in common::heading(),
                                   ul in -40.0f64..40.0, ur in -40.0f64..40.0,
                                   same in any::<bool>(), dt in 1e-4f64..0.5) {
        // Include the straight-line case uL = uR, where the arc formula must not cancel.
        let u = WheelSpeeds { left: ul, right: if same { ul } else { ur } };
        let p0 = Pose { x: 0.3, y: -0.2, heading: h };
        // At most a few turns per hold, so that the RK4 reference itself is accurate.
        let omega = robot.velocity(h, u).1.abs();
        let dt = if omega * dt > 20.0 { 20.0 / omega } else { dt };
        let exact = hold(&robot, &p0, u, dt);
        let fine = rk4_hold(&robot, &p0, u, dt, 4000);
        let scale = 1.0 + (ul.abs() + ur.abs()) * robot.wheel_radius() * dt;
        prop_assert!((exact.x - fine.x).abs() < 1e-10 * scale, "{exact:?} vs {fine:?}");
        prop_assert!((exact.y - fine.y).abs() < 1e-10 * scale);
        prop_assert!((exact.heading - fine.heading).abs() < 1e-10 * scale);
    }
}

#[test]
fn geometry_converges_as_the_step_halves() {
    let robot = Robot::table_i();
    let path: Arc<dyn Path> = Arc::new(
        Spline::new(&[[0.0, 0.0], [1.0, 0.6], [2.0, 0.2], [3.0, 0.9], [4.0, 0.5]]).expect("valid"),
    );
    for switching in [Switching::Sign, Switching::BoundaryLayer(0.02)] {
        let steering = SteeringSettings {
            eta: 0.4,
            switching,
        };
        let start = Pose::new(0.1, -0.15, 2.0).expect("valid");
        let geo = |h: f64| {
            let opts = GeometryOptions {
                max_step: Some(h),
                ..GeometryOptions::default()
            };
            ClosedLoopGeometry::compute(robot, path.clone(), start, steering, opts)
                .expect("reaches the end")
        };
        let (coarse, fine) = (geo(2e-3), geo(1e-3));
        let mut worst: f64 = 0.0;
        for k in 0..=2000 {
            let sigma = coarse.travel().min(fine.travel()) * k as f64 / 2000.0;
            worst = worst.max((coarse.sample(sigma).heading - fine.sample(sigma).heading).abs());
        }
        assert!(
            worst < 1e-6,
            "{switching:?}: heading changes by {worst} rad when the step halves"
        );
        assert!((coarse.travel() - fine.travel()).abs() < 1e-6);
    }
}

#[test]
fn adaptive_steps_match_a_fine_fixed_step() {
    let robot = Robot::table_i();
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]).expect("valid"));
    // A transient start: the heading turns by about 3 rad before it settles.
    let start = Pose::new(0.0, -0.05, 0.0).expect("valid");
    for switching in [Switching::Sign, Switching::BoundaryLayer(0.01)] {
        let steering = SteeringSettings {
            eta: 0.3,
            switching,
        };
        // Fixed steps of 0.2 mm, a local error far below any tolerance used here.
        let fixed = GeometryOptions {
            max_step: Some(2e-4),
            tolerance: 1e-15,
            ..GeometryOptions::default()
        };
        let reference =
            ClosedLoopGeometry::compute(robot, path.clone(), start, steering, fixed).expect("ok");
        // The default tolerance (1e-6) and a tight one (1e-8): the heading's error stays within
        // a few times the local tolerance over the whole transient.
        let default = GeometryOptions::default().tolerance;
        for (tolerance, heading_bound, travel_bound) in [(default, 1e-5, 1e-7), (1e-8, 1e-6, 1e-8)]
        {
            let options = GeometryOptions {
                tolerance,
                ..GeometryOptions::default()
            };
            let adaptive =
                ClosedLoopGeometry::compute(robot, path.clone(), start, steering, options)
                    .expect("reaches");
            let mut worst: f64 = 0.0;
            for k in 0..=20_000 {
                let sigma = adaptive.travel().min(reference.travel()) * k as f64 / 20_000.0;
                worst = worst
                    .max((adaptive.sample(sigma).heading - reference.sample(sigma).heading).abs());
            }
            assert!(
                worst < heading_bound,
                "{switching:?} {tolerance}: {worst} rad"
            );
            assert!((adaptive.travel() - reference.travel()).abs() < travel_bound);
            assert!(
                adaptive.node_count() * 10 < reference.node_count(),
                "{} vs {}",
                adaptive.node_count(),
                reference.node_count()
            );
        }
    }
    let bad = GeometryOptions {
        tolerance: 0.0,
        ..GeometryOptions::default()
    };
    let steering = SteeringSettings::default();
    assert!(ClosedLoopGeometry::compute(robot, path, start, steering, bad).is_err());
}

/// A spline seen through its arc length only: no [`Path::native`], so the geometry slides
/// in arc-length steps.
#[derive(Debug)]
struct ByArcLength(Spline);

impl Path for ByArcLength {
    fn length(&self) -> f64 {
        self.0.length()
    }
    fn frame(&self, s: f64) -> Frame {
        self.0.frame(s)
    }
    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        self.0.project(p, hint)
    }
}

/// Points 2 to 8 cm apart with a few millimetres of noise on a wavy line, as a survey gives
/// them: a curvature that changes within every piece.
fn noisy_points() -> impl Strategy<Value = Vec<[f64; 2]>> {
    (
        prop::collection::vec(-1.0f64..1.0, 60..240),
        0.02f64..0.08,
        0.0f64..0.004,
        0.1f64..2.0,
    )
        .prop_map(|(noise, step, size, wave)| {
            noise
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let x = step * i as f64;
                    [x, 0.3 * (wave * x).sin() + size * n]
                })
                .collect()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Sliding in the spline's own parameter (no arc-length inversion) integrates the same
    /// equation as sliding in arc-length steps: at a tight tolerance the two headings agree
    /// along the whole path, and so do the travels; at the default tolerance both stay near it.
    #[test]
    fn sliding_in_the_splines_parameter_matches_arc_length_steps(
        points in noisy_points(), robot in practical_robot(), turn in -0.3f64..0.3,
    ) {
        let native: Arc<dyn Path> = Arc::new(Spline::new(&points).expect("distinct points"));
        let plain: Arc<dyn Path> = Arc::new(ByArcLength(Spline::new(&points).expect("distinct")));
        prop_assert!(native.native().is_some() && plain.native().is_none());
        let f = native.frame(0.0);
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + std::f64::consts::PI + turn)
            .expect("finite");
        let steering = SteeringSettings::default();
        let tight = GeometryOptions { tolerance: 1e-11, ..GeometryOptions::default() };
        let geo = |path: &Arc<dyn Path>, options| {
            ClosedLoopGeometry::compute(robot, path.clone(), start, steering, options)
                .expect("reaches the end")
        };
        let (a, b) = (geo(&native, tight), geo(&plain, tight));
        let (c, d) = (geo(&native, GeometryOptions::default()), geo(&plain, GeometryOptions::default()));
        prop_assert!((a.travel() - b.travel()).abs() < 1e-9 * a.travel());
        let (mut tight_gap, mut default_gap, mut plain_gap) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..=4000 {
            let sigma = a.travel().min(b.travel()).min(c.travel()) * k as f64 / 4000.0;
            tight_gap = tight_gap.max((a.sample(sigma).heading - b.sample(sigma).heading).abs());
            let reference = b.sample(sigma).heading;
            default_gap = default_gap.max((c.sample(sigma).heading - reference).abs());
            plain_gap = plain_gap.max((d.sample(sigma).heading - reference).abs());
        }
        prop_assert!(tight_gap < 1e-7, "{tight_gap} rad at 1e-11");
        prop_assert!(default_gap < 1e-4, "{default_gap} rad at the default tolerance ({plain_gap} by arc length)");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// `travel_at` inverts the projection's arc length along the loop: against a bisection
    /// on `sample` written here, from starts facing along the path and turned off it, both
    /// switching laws, at arc lengths all along the path (the first distance reaching each).
    #[test]
    fn travel_at_is_the_first_distance_at_an_arc_length(
        points in noisy_points(), robot in practical_robot(), turn in -0.6f64..0.6,
        layer in any::<bool>(),
    ) {
        let path: Arc<dyn Path> = Arc::new(Spline::new(&points).expect("distinct points"));
        let f = path.frame(0.0);
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + std::f64::consts::PI + turn)
            .expect("finite");
        let switching = if layer { Switching::BoundaryLayer(0.01) } else { Switching::Sign };
        let steering = SteeringSettings { switching, ..SteeringSettings::default() };
        let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches");
        let end = geo.sample(geo.travel()).s;
        for k in 1..200 {
            let s = end * k as f64 / 200.0;
            let Some((x, rate)) = geo.travel_at(s) else { continue };
            // The bisection: the least distance whose arc length is at least s.
            let (mut lo, mut hi) = (0.0, geo.travel());
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if geo.sample(mid).s < s { lo = mid } else { hi = mid }
            }
            let smp = geo.sample(x);
            prop_assert!((smp.s - s).abs() <= 1e-12 * (1.0 + s), "s {} against {}", smp.s, s);
            prop_assert!((x - hi).abs() <= 1e-9 * (1.0 + hi), "travel {} against {}", x, hi);
            prop_assert!((rate * smp.s_rate - 1.0).abs() <= 1e-12);
        }
    }
}

#[test]
fn projection_rate_at_the_path_start() {
    // Started exactly on the start of a line, heading back along it (the steady heading), the
    // projection moves with the robot at once; started behind the start it waits until the
    // robot reaches the start's normal line.
    let robot = Robot::table_i();
    let path = line(2.0);
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.01),
    };
    let on = Pose::new(0.0, 0.0, std::f64::consts::PI).expect("valid");
    let geo = ClosedLoopGeometry::new(robot, path.clone(), on, steering).expect("reaches");
    assert!((geo.sample(0.0).s_rate - 1.0).abs() < 1e-12);
    let behind = Pose::new(-0.1, 0.0, std::f64::consts::PI).expect("valid");
    let geo = ClosedLoopGeometry::new(robot, path, behind, steering).expect("reaches");
    assert_eq!(geo.sample(0.0).s_rate, 0.0);
    assert!((geo.sample(0.05).s - 0.0).abs() < 1e-12);
    assert!(geo.sample(0.15).s > 0.0);
}

/// Largest gap between the simulated heading and the geometry's at the same odometer reading.
fn max_heading_gap(geo: &ClosedLoopGeometry, log: &SimLog, period: f64) -> f64 {
    let mut travel = 0.0;
    let mut worst: f64 = 0.0;
    for r in &log.records {
        let g = geo.sample(travel);
        if travel < geo.travel() {
            worst = worst.max(wrap_angle(g.heading - r.pose.heading).abs());
        }
        travel += r.command.gamma * r.command.speed * period;
    }
    worst
}

#[test]
fn heading_profile_is_the_same_slow_or_fast() {
    // Timing independence checked by simulation: two speeds, one geometry.
    let robot = Robot::table_i();
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.3]]).expect("valid"));
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.02),
    };
    let start = Pose::new(0.0, 0.1, 1.0).expect("valid");
    let geo =
        ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
    let mut gaps = vec![];
    for v in [0.05, 0.4] {
        let law = constant(v, 10.0, SpeedSource::Travel);
        let mut f = PathFollower::new(robot, path.clone(), steering, law, None).expect("valid");
        // The zero-order hold adds an O(v dt) lag, so both runs hold for 20 micrometres of travel.
        let period = 2e-5 / v;
        let settings = SimSettings {
            period,
            ..SimSettings::default()
        };
        let (log, reason) = simulate(&mut f, start, &settings).expect("valid");
        assert_eq!(reason, StopReason::Arrived);
        gaps.push(max_heading_gap(&geo, &log, period));
    }
    // Eight times faster, the same curve: both runs match the timing-free geometry.
    assert!(gaps.iter().all(|&g| g < 5e-4), "heading gaps {gaps:?}");
}

#[test]
fn heading_aware_check_predicts_the_simulated_peak() {
    let robot = Robot::table_i();
    let path = line(3.0);
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.01),
    };
    let start = Pose::new(0.0, 0.2, 0.5).expect("valid");
    let geo =
        ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
    let law = constant(0.3, 3.0, SpeedSource::Travel);
    let set = ReachableSet::new(robot, 20.0).expect("valid");
    let verdict = geo.check(&law, &set);
    let mut f = PathFollower::new(robot, path, steering, law, None).expect("valid");
    let (log, _) = simulate(&mut f, start, &SimSettings::default()).expect("valid");
    let simulated = log
        .records
        .iter()
        .map(|r| r.command.u.max_abs())
        .fold(0.0, f64::max);
    assert!(
        (verdict.max_wheel_speed - simulated).abs() < 0.01 * simulated,
        "predicted {} vs simulated {simulated}",
        verdict.max_wheel_speed
    );
    assert_eq!(verdict.admissible, simulated <= 20.0);
}

#[test]
fn sign_law_slides_and_chatters() {
    let robot = Robot::table_i();
    let start = Pose::new(0.0, 0.05, 0.0).expect("valid");
    let geo = ClosedLoopGeometry::new(robot, line(2.0), start, SteeringSettings::default())
        .expect("reaches");
    let end = geo.sample(geo.travel());
    assert!(end.sliding && end.offset == 0.0);
    // Reaching takes G0 / sin(eta) of travel; sliding progresses at cos(eta).
    let eta: f64 = 0.3;
    let reach = 0.05 / eta.sin();
    let expected = reach + (2.0 - reach * eta.cos()) / eta.cos();
    assert!(
        (geo.travel() - expected).abs() < 1e-6,
        "{} vs {expected}",
        geo.travel()
    );
    assert_eq!(geo.wheel_path(&end).count, 2);
}

#[test]
fn wheel_path_derivative_matches_finite_differences() {
    let robot = Robot::table_i();
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.3]]).expect("valid"));
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.05),
    };
    let geo = ClosedLoopGeometry::new(
        robot,
        path,
        Pose::new(0.0, 0.1, 2.5).expect("valid"),
        steering,
    )
    .expect("reaches");
    let h = 1e-5;
    for k in 1..40 {
        let sigma = geo.travel() * k as f64 / 40.0;
        let (a, b) = (geo.sample(sigma - h), geo.sample(sigma + h));
        let (qa, qb) = (geo.wheel_path(&a).first[0], geo.wheel_path(&b).first[0]);
        let q2 = geo.wheel_path(&geo.sample(sigma)).second[0];
        let fd = (
            (qb.left - qa.left) / (2.0 * h),
            (qb.right - qa.right) / (2.0 * h),
        );
        let tol = 1e-3 * (1.0 + fd.0.abs() + fd.1.abs());
        assert!(
            (fd.0 - q2.left).abs() < tol && (fd.1 - q2.right).abs() < tol,
            "at {sigma}: {fd:?} vs {q2:?}"
        );
    }
}

#[test]
fn controller_and_simulator_reject_bad_settings() {
    let robot = Robot::table_i();
    let law = constant(0.3, 1.0, SpeedSource::Time);
    let bad_eta = SteeringSettings {
        eta: 1.6,
        ..SteeringSettings::default()
    };
    assert!(PathFollower::new(robot, line(1.0), bad_eta, law.clone(), None).is_err());
    let bad_layer = SteeringSettings {
        switching: Switching::BoundaryLayer(0.0),
        ..SteeringSettings::default()
    };
    assert!(PathFollower::new(robot, line(1.0), bad_layer, law.clone(), None).is_err());
    assert!(PathFollower::new(
        robot,
        line(1.0),
        SteeringSettings::default(),
        law.clone(),
        Some(-1.0)
    )
    .is_err());
    let mut f =
        PathFollower::new(robot, line(1.0), SteeringSettings::default(), law, None).expect("valid");
    let bad = SimSettings {
        period: 0.0,
        ..SimSettings::default()
    };
    assert!(simulate(&mut f, Pose::default(), &bad).is_err());
    let nan = Pose {
        x: f64::NAN,
        ..Pose::default()
    };
    assert!(simulate(&mut f, nan, &SimSettings::default()).is_err());
}

fn band(switching: Switching, v: f64) -> f64 {
    match switching {
        // One tick moves the CoM by v dt; chattering keeps |G| within a few of those.
        Switching::Sign => 3.0 * v * 1e-3,
        Switching::BoundaryLayer(eps) => eps,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn commands_stay_admissible_and_the_path_is_tracked(
        robot in practical_robot(), pts in smooth_points(3..6), heading in -3.2f64..3.2,
        offset in -0.2f64..0.2, speed_frac in 0.2f64..3.0, um in 5.0f64..30.0,
        layer in any::<bool>(), eta in 0.2f64..0.8,
    ) {
        let path: Arc<dyn Path> = Arc::new(Spline::new(&pts).expect("distinct points"));
        let f0 = path.frame(0.0);
        let p0 = f0.point + f0.normal() * offset;
        let start = Pose::new(p0.x, p0.y, heading).expect("finite");
        let set = ReachableSet::new(robot, um).expect("valid");
        let switching = if layer { Switching::BoundaryLayer(0.01) } else { Switching::Sign };
        let steering = SteeringSettings { eta, switching };
        // Below the tight disc: no scaling needed, ever.
        let slow = set.bound(SpeedBound::TightDisc) * speed_frac.min(1.0) * 0.999;
        // Time for the whole path at the slower of the two laws, with room for the approach.
        let max_time = 60.0 + 3.0 * path.length() / slow;
        let settings = SimSettings { max_time, ..SimSettings::default() };
        let law = constant(slow, path.length(), SpeedSource::PathArcLength);
        let mut f = PathFollower::new(robot, path.clone(), steering, law, None).expect("valid");
        let (log, _) = simulate(&mut f, start, &settings).expect("valid");
        for r in &log.records {
            prop_assert!(r.command.u.max_abs() <= um, "unscaled {} > {um}", r.command.u.max_abs());
        }

        // Any speed, gamma on: never above the limit; the lateral error enters the band and stays.
        let fast = set.bound(SpeedBound::TheoremI) * speed_frac;
        let law = constant(fast, path.length(), SpeedSource::PathArcLength);
        let mut f = PathFollower::new(robot, path.clone(), steering, law, Some(um)).expect("valid");
        let (log, reason) = simulate(&mut f, start, &settings).expect("valid");
        prop_assert_eq!(reason, StopReason::Arrived);
        let mut inside = false;
        for r in &log.records {
            prop_assert!(r.command.u.max_abs() <= um * (1.0 + 1e-12));
            let b = band(switching, fast);
            if r.command.offset.abs() <= b {
                inside = true;
            } else {
                prop_assert!(!inside, "left the band: |G| = {} > {b} at t = {}", r.command.offset.abs(), r.t);
            }
        }
        prop_assert!(inside, "never reached the band");
    }
}

#[path = "../examples/common/starts.rs"]
mod starts;

/// The heading profile at the default tolerance against one at 1e-11, every millimetre of
/// travel, on the long noisy track (50 m, 1001 points: a curvature that changes within every
/// piece) and the 12 m path of 1001 points, from the steady start and facing along: the
/// heading within 3.4e-6 rad and the wheel speed per unit speed within 1.8e-6 relative.
#[test]
fn the_heading_profile_keeps_its_accuracy_on_long_noisy_paths() {
    let robot = Robot::table_i();
    let steering = SteeringSettings::default();
    for points in [starts::track_50m(), starts::points_1001()] {
        let path: Arc<dyn Path> = Arc::new(Spline::new(&points).expect("distinct points"));
        for (name, start) in starts::user_starts(path.as_ref()) {
            if name == "facing_across" || name == "off_path" {
                continue;
            }
            let geo = |tolerance| {
                let options = GeometryOptions {
                    tolerance,
                    ..GeometryOptions::default()
                };
                ClosedLoopGeometry::compute(robot, path.clone(), start, steering, options)
                    .expect("reaches the end")
            };
            let (g, reference) = (geo(GeometryOptions::default().tolerance), geo(1e-11));
            let (d_beta, d_rate) = starts::profile_gaps(&g, &reference);
            let len = path.length();
            assert!(
                d_beta < 3.4e-6,
                "{len} m, {name}: heading off by {d_beta} rad"
            );
            assert!(
                d_rate < 1.8e-6,
                "{len} m, {name}: wheel rate off by {d_rate}"
            );
        }
    }
}
