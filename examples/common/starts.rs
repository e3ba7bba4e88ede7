//! The 1001-point spline path (12 m) and the starts users have, for the examples and the
//! refine bench (each includes this file with `#[path]`).

#![allow(dead_code)]

use diffdrive_refine::{Path, Pose};

/// A 12 m S-curve through 1001 points, as a planner gives them.
pub fn points_1001() -> Vec<[f64; 2]> {
    (0..=1000)
        .map(|i| {
            let u = i as f64 / 1000.0;
            [12.0 * u, (3.0 * std::f64::consts::PI * u).sin()]
        })
        .collect()
}

/// Start poses at the beginning of `path`: `steady` (on the path in the controller's steady
/// heading), `facing_along` (0.2 rad off the path's direction), `facing_across` and
/// `off_path` (0.3 m to the left, facing along).
pub fn user_starts(path: &dyn Path) -> Vec<(&'static str, Pose)> {
    let f = path.frame(0.0);
    let at = |offset: f64, heading: f64| Pose {
        x: f.point.x + offset * f.normal().x,
        y: f.point.y + offset * f.normal().y,
        heading,
    };
    let along = f.tangent_angle;
    vec![
        ("steady", at(0.0, along + std::f64::consts::PI)),
        ("facing_along", at(0.0, along + 0.2)),
        (
            "facing_across",
            at(0.0, along + std::f64::consts::FRAC_PI_2),
        ),
        ("off_path", at(0.3, along + 0.2)),
    ]
}
