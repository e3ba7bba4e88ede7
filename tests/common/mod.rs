//! Shared proptest strategies for the domain types.
#![allow(dead_code)]

use std::sync::Arc;

use diffdrive_refine::{geometry::ClosedLoopGeometry, path::Path, robot::Robot, steering::Pose};
use proptest::prelude::*;

/// Robots with phi on both sides of 45 degrees, sizes from a toy to a wheelchair.
pub fn robot() -> impl Strategy<Value = Robot> {
    (0.01f64..0.3, 0.02f64..0.6, 0.05f64..1.5)
        .prop_map(|(r, l, phi)| Robot::new(r, l, phi).expect("strategy stays in the valid range"))
}

/// Headings over several turns, so angle wrapping is exercised.
pub fn heading() -> impl Strategy<Value = f64> {
    -10.0f64..10.0
}

/// Wheel-speed limits (rad/s).
pub fn wheel_limit() -> impl Strategy<Value = f64> {
    1.0f64..50.0
}

/// Nasty numbers for constructors: specials, zero, signs, huge and tiny magnitudes.
pub fn nasty() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        -10.0f64..10.0,
        any::<f64>(),
    ]
}

/// Relative difference, safe at zero.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

/// Points from the origin, `step` apart, the heading turning by each of `turns` in turn.
pub fn turning_points(turns: &[f64], step: f64) -> Vec<[f64; 2]> {
    let mut pts = vec![[0.0, 0.0]];
    let mut angle = 0.0f64;
    for t in turns {
        angle += t;
        let last = pts[pts.len() - 1];
        pts.push([last[0] + step * angle.cos(), last[1] + step * angle.sin()]);
    }
    pts
}

/// Points marching forward with bounded turns, so the spline's curvature stays moderate.
pub fn smooth_points(count: std::ops::Range<usize>) -> impl Strategy<Value = Vec<[f64; 2]>> {
    (prop::collection::vec(-0.5f64..0.5, count), 0.6f64..1.2)
        .prop_map(|(turns, step)| turning_points(&turns, step))
}

/// Robots of practical proportions (the controller tests simulate them at 1 kHz).
pub fn practical_robot() -> impl Strategy<Value = Robot> {
    (0.02f64..0.1, 0.03f64..0.3, 0.2f64..1.3)
        .prop_map(|(r, l, phi)| Robot::new(r, l, phi).expect("strategy stays in the valid range"))
}

/// How much a start-heading error grows along the geometry: a start balanced on the heading's
/// unstable equilibrium amplifies every perturbation by up to e^(sigma / (L sin phi)), and no
/// offline law is robust there (the property tests leave such starts out).
pub fn heading_amplification(geo: &ClosedLoopGeometry, path: Arc<dyn Path>, start: Pose) -> f64 {
    let h = 1e-6;
    let moved = Pose::new(start.x, start.y, start.heading + h).expect("finite");
    let other =
        ClosedLoopGeometry::new(*geo.robot(), path, moved, *geo.steering()).expect("reaches");
    let end = geo.travel().min(other.travel());
    let sigmas: Vec<f64> = (0..=400).map(|j| end * j as f64 / 400.0).collect();
    geo.resample(&sigmas)
        .iter()
        .zip(other.resample(&sigmas))
        .map(|(a, b)| (a.heading - b.heading).abs() / h)
        .fold(0.0, f64::max)
}
