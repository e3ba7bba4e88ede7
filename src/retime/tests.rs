//! The re-timers against fresh solves and their own invariants.

use std::sync::Arc;

use nalgebra::Vector2;

use super::engine::Span;
use super::retimer::{loop_at, Piece};
use super::*;
use crate::geometry::ClosedLoopGeometry;
use crate::path::{CircularArc, Line, Path};
use crate::refine::chain::Chain;
use crate::refine::convex::time_optimal_socp;
use crate::refine::timing::RefinedTiming;
use crate::refine::Refiner;
use crate::refine::{Grid, Limits, RefineSettings};
use crate::robot::Robot;
use crate::steering::{Pose, SteeringSettings};

/// From a state at a grid node under lowered limits, the re-time equals the SOCP on the
/// stages a fresh refiner builds for those limits (an independent discretisation: the
/// re-timer rescales the old one), from the same state to rest.
#[test]
fn lowered_limits_from_a_moving_state_equal_the_socp_of_a_fresh_problem() {
    let line: Arc<dyn Path> =
        Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0)).expect("valid"));
    let arc: Arc<dyn Path> =
        Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 1.0, 0.0, 3.0).expect("valid"));
    let starts = [
        (line, Pose::new(0.0, 0.0, 1.5).expect("valid")),
        (arc, Pose::new(1.05, 0.0, 2.0).expect("valid")),
    ];
    let mut compared = 0;
    for (path, start) in starts {
        let robot = Robot::table_i();
        let geo = ClosedLoopGeometry::new(robot, path, start, SteeringSettings::default())
            .expect("reaches the end");
        let settings = RefineSettings {
            grid: Grid::Uniform(300),
            ..RefineSettings::default()
        };
        let limits = Limits::new(10.0).with_accel(40.0);
        let refiner = Refiner::new(&geo, limits, settings.clone()).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let law = retimer.original().timing.clone();
        let (sigma, v) = (law.nodes().to_vec(), law.node_speeds());
        for (j, um, am) in [(40, 7.0, 30.0), (150, 9.0, 20.0), (220, 10.0, 40.0)] {
            let state = RetimeState::new(sigma[j], (v[j] * 0.9).min(1.0));
            let change = [LimitChange {
                from: sigma[j],
                wheel_speed: um,
                wheel_accel: Some(am),
            }];
            let changes = Changes::default().with_limits(&change);
            let r = retimer.retime(state, &changes).expect("feasible");
            let (duration, limits_from) = (r.duration(), r.limits_from);
            // The re-timer keeps the rows sampled for the problem's limit: at a lowered
            // one they are those of a controller whose period is longer by 10 / um (the
            // same wheel step), conservative for the controller that runs.
            let same_step = RefineSettings {
                period: settings.period * 10.0 / um,
                ..settings.clone()
            };
            let fresh =
                Refiner::new(&geo, Limits::new(um).with_accel(am), same_step).expect("valid");
            let stages = &fresh.stages_unscaled()[j..];
            let x0 = state.speed * state.speed;
            // The SOCP does not read the pass's rows.
            let chain = Chain {
                stages,
                leans: &[],
                sigma: &sigma[j..],
                accel: Some(am * (1.0 - limits.margin)),
                ends: (Some(x0), Some(0.0)),
            };
            let Ok((b, _)) = time_optimal_socp(chain) else {
                // Too fast for the lowered limits here: the re-time moved them.
                assert!(limits_from.is_some_and(|p| p.at > sigma[j]));
                continue;
            };
            let t = RefinedTiming::from_squared_speeds(sigma[j..].to_vec(), &b);
            use crate::timing::TimingLaw;
            let gap = (duration - t.duration()) / t.duration();
            assert!(gap.abs() < 1e-9, "node {j}: gap {gap:e}");
            // A state over the new speed bound where it is meets it from the next node.
            let over = x0 > stages[0].b_max * (1.0 + 1e-12);
            assert_eq!(limits_from.map(|p| p.at), over.then_some(sigma[j + 1]));
            compared += 1;
        }
    }
    assert!(compared >= 4, "{compared}");
}

/// The earliest node from which the robot meets changes it cannot meet at once, found by
/// galloping with probes that reuse the sets after the probe, equals a scan that solves
/// the whole problem again for each node: limits that drop and rise again, and a zone.
#[test]
fn moved_changes_start_where_a_full_scan_says() {
    use crate::timing::TimingLaw;
    let path: Arc<dyn Path> =
        Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 1.0, 0.0, 3.0).expect("valid"));
    let start = Pose::new(1.05, 0.0, 2.0).expect("valid");
    let geo = ClosedLoopGeometry::new(Robot::table_i(), path, start, SteeringSettings::default())
        .expect("reaches the end");
    let settings = RefineSettings {
        grid: Grid::Uniform(400),
        ..RefineSettings::default()
    };
    let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), settings).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    let law = retimer.original().timing.clone();
    let mut moved = 0;
    for f in [0.2, 0.45, 0.6] {
        let here = f * geo.travel();
        let state = RetimeState::new(here, law.speed_at(here));
        let drops = [
            LimitChange {
                from: here,
                wheel_speed: 6.0,
                wheel_accel: Some(30.0),
            },
            LimitChange {
                from: here + 0.3,
                wheel_speed: 9.0,
                wheel_accel: None,
            },
        ];
        let zone = [SpeedZone {
            from: here + 0.05,
            to: here + 0.5,
            speed: 0.3,
        }];
        let changes = Changes {
            limits: &drops,
            zones: &zone,
            stop: None,
        };
        let r = retimer.retime(state, &changes).expect("feasible");
        let at = r.limits_from.map(|p| p.at);
        let x0 = state.speed * state.speed;
        let first = retimer.core.start.first;
        let last = retimer.core.cache.sigma.len() - 1;
        let span = Span {
            first,
            last,
            end: 0.0,
        };
        let scan = (first..=last)
            .find(|&p| {
                let shift = if p == first {
                    here
                } else {
                    retimer.core.cache.sigma[p]
                };
                retimer.core.feasible(span, x0, &changes, shift)
            })
            .map(|p| retimer.core.cache.sigma[p]);
        match at {
            Some(a) => {
                moved += 1;
                assert_eq!(Some(a), scan, "at {f}");
            }
            None => assert_eq!(scan, Some(here), "at {f}"),
        }
    }
    assert!(moved >= 2, "{moved}");
}

/// Many pushes cost the pieces ahead of the robot, not every one since the start: after a
/// push every 0.1 m along a 4 m line, at most the pieces from the grid node before the last
/// push are kept, and samples and re-times ahead are those of a re-timer that kept them all
/// (the loop, to the last bit; the law's duration too).
#[test]
fn pieces_behind_the_robot_are_dropped_with_their_shift_kept() {
    let path: Arc<dyn Path> =
        Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0)).expect("valid"));
    let robot = Robot::table_i();
    let start = Pose::new(0.0, 0.0, std::f64::consts::PI).expect("valid");
    let geo = ClosedLoopGeometry::new(robot, path.clone(), start, SteeringSettings::default())
        .expect("reaches the end");
    let settings = RefineSettings {
        grid: Grid::Uniform(400),
        ..RefineSettings::default()
    };
    let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), settings).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    for k in 1..=30 {
        let travel = 0.1 * k as f64;
        let at = retimer.sample(travel);
        let side = if k % 2 == 0 { 0.02 } else { -0.02 };
        let pose = Pose::new(at.point.x, at.point.y + side, at.heading).expect("a pose");
        let kept: Vec<Piece> = retimer.pieces.clone();
        let behind = retimer.behind;
        retimer.splice(&path, travel, pose).expect("a splice");
        assert!(
            retimer.pieces.len() <= 2,
            "{k}: {} pieces",
            retimer.pieces.len()
        );
        // The loop ahead is what the pieces before this push, all of them, give.
        let mut all = kept;
        all.retain(|p| p.from < travel);
        if let Some(last) = all.last_mut() {
            last.to = last.to.min(travel);
        }
        all.extend(retimer.pieces.iter().filter(|p| p.from >= travel).cloned());
        for j in 0..=20 {
            let x = travel + 0.05 * j as f64;
            let a = loop_at(&retimer.pieces, retimer.behind, &geo, retimer.rule, x);
            let b = loop_at(&all, behind, &geo, retimer.rule, x);
            assert_eq!(
                (a.origin, a.s_from, a.piece),
                (b.origin, b.s_from, b.piece),
                "{k} {x}"
            );
        }
    }
    assert!(retimer.behind.is_some());
    let state = RetimeState::new(3.05, 0.2);
    let r = retimer.retime(state, &Changes::default()).expect("a law");
    assert!(r.duration().is_finite() && r.duration() > 0.0);
}
