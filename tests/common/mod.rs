//! Shared proptest strategies for the domain types.
#![allow(dead_code)]

use diffdrive_refine::Robot;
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
