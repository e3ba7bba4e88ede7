//! A re-time allocates nothing once the re-timer is built (where no heading transient ahead
//! needs an exact window), and a refiner rebuilt for a new path of the same size allocates
//! nothing; counted by allocation-counter's allocator.

use std::sync::Arc;

use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    refine::SolveStatus,
    retime::{LimitChange, SpeedZone},
};

#[test]
fn a_retime_allocates_nothing() {
    let points: Vec<[f64; 2]> = (0..=200)
        .map(|i| {
            let x = 0.05 * i as f64;
            [x, 0.4 * (0.7 * x).sin()]
        })
        .collect();
    let path: Arc<dyn Path> = Arc::new(Spline::new(&points).expect("distinct points"));
    let f = path.frame(0.0);
    let steering = SteeringSettings::default();
    let start = ClosedLoopGeometry::condition_start(
        path.as_ref(),
        Pose::new(f.point.x, f.point.y, f.tangent_angle).expect("valid"),
        &steering,
    )
    .expect("a steady heading");
    let geo = ClosedLoopGeometry::new(Robot::table_i(), path, start, steering).expect("reaches");
    let settings = RefineSettings {
        grid: Grid::Uniform(1000),
        ..RefineSettings::default()
    };
    let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), settings).expect("ok");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    let law = retimer.original().timing.clone();
    let lowered = [LimitChange {
        from: 3.0,
        wheel_speed: 7.0,
        wheel_accel: Some(30.0),
    }];
    let zone = [SpeedZone {
        from: 5.0,
        to: 6.0,
        speed: 0.1,
    }];
    let cases = [
        Changes::default(),
        Changes::default().with_limits(&lowered),
        Changes::default().with_zones(&zone),
        Changes::default().with_stop(4.0),
        Changes::default().with_stop(2.9).with_limits(&lowered),
    ];
    // The counter counts (the law handed to a follower allocates, outside the hot path).
    let state = RetimeState::new(1.0, law.speed_at(1.0));
    let counted = allocation_counter::measure(|| {
        let r = retimer.retime(state, &Changes::default()).ok();
        std::hint::black_box(r.map(|r| r.to_timing()));
    });
    assert!(counted.count_total >= 1);
    // The first re-times grow the buffers to the problem's size.
    for c in &cases {
        let state = RetimeState::new(1.0, law.speed_at(1.0));
        retimer.retime(state, c).expect("feasible");
    }
    // Before the limit change, so that the robot (on the original law) is not already over it.
    for here in [1.0, 2.85, 2.5, 0.3, 2.97] {
        let state = RetimeState::new(here, law.speed_at(here));
        for c in &cases {
            let mut status = None;
            let info = allocation_counter::measure(|| {
                status = retimer.retime(state, c).ok().map(|r| r.solver.status);
            });
            assert_eq!(
                status,
                Some(SolveStatus::Exact),
                "feasible, and no window here"
            );
            assert_eq!(info.count_total, 0, "{c:?} from {here}");
        }
    }
}

/// A spline through `points` sampled from `f` on [0, 10], from 0.2 rad off its direction at
/// the start (as a robot placed on a path faces), its closed loop under the default steering.
fn loop_along(f: impl Fn(f64) -> f64) -> ClosedLoopGeometry {
    let points: Vec<[f64; 2]> = (0..=400)
        .map(|i| {
            let x = 0.025 * i as f64;
            [x, f(x)]
        })
        .collect();
    let path: Arc<dyn Path> = Arc::new(Spline::new(&points).expect("distinct points"));
    let frame = path.frame(0.0);
    let start = Pose::new(frame.point.x, frame.point.y, frame.tangent_angle + 0.2).expect("valid");
    ClosedLoopGeometry::new(Robot::table_i(), path, start, SteeringSettings::default())
        .expect("reaches the end")
}

#[test]
fn a_refiner_rebuilt_for_a_new_path_of_the_same_size_allocates_nothing() {
    let limits = Limits::new(10.0).with_accel(40.0);
    let first = loop_along(|x| 0.4 * (0.7 * x).sin());
    let others = [
        loop_along(|x| 0.6 * (0.5 * x).cos() - 0.6),
        loop_along(|x| 0.05 * x * x),
    ];
    for grid in [Grid::Graded(1000), Grid::Uniform(1000)] {
        let settings = RefineSettings {
            grid: grid.clone(),
            ..RefineSettings::default()
        };
        let mut refiner = Refiner::new(&first, limits, settings.clone()).expect("valid");
        for geo in &others {
            // Built afresh first: the loop computes what a graded grid is graded by once, at
            // the first graded grid on it, and keeps it (the loop's, not the refiner's).
            let fresh = Refiner::new(geo, limits, settings.clone()).expect("valid");
            // The same grid size on a new path: every buffer has room already.
            let mut rebuilt = None;
            let counted = allocation_counter::measure(|| {
                rebuilt = Some(refiner.rebuild(geo, limits, settings.clone()));
            });
            let Some(Ok(next)) = rebuilt else {
                panic!("rebuilt on {grid:?}");
            };
            // Cloning the settings allocates nothing either (no grid nodes of the caller's).
            assert_eq!(counted.count_total, 0, "{grid:?}");
            // The same discretisation as the refiner built afresh, to the bit.
            assert_eq!(next.nodes(), fresh.nodes());
            let (a, b) = (
                next.solve(Objective::TimeOptimal).expect("feasible"),
                fresh.solve(Objective::TimeOptimal).expect("feasible"),
            );
            assert_eq!(a.timing.node_speeds(), b.timing.node_speeds());
            assert_eq!(a.report.max_wheel_speed, b.report.max_wheel_speed);
            refiner = next
                .rebuild(&first, limits, settings.clone())
                .expect("valid");
        }
    }
}
