//! The 1001-point spline path (12 m), the 50 m track and the starts users have, and how far
//! two heading profiles are apart, for the examples, the refine bench and the tests (each
//! includes this file with `#[path]`).

#![allow(dead_code)]

use diffdrive_refine::{geometry::ClosedLoopGeometry, path::Path, steering::Pose};

/// How far a heading profile `g` is from a `reference` one, every millimetre of their common
/// travel: the largest heading difference (rad) and the largest relative difference of the
/// wheel speed per unit speed.
pub fn profile_gaps(g: &ClosedLoopGeometry, reference: &ClosedLoopGeometry) -> (f64, f64) {
    let travel = reference.travel().min(g.travel());
    let samples = (travel / 1e-3) as usize;
    let (mut d_beta, mut d_rate) = (0.0f64, 0.0f64);
    for k in 0..=samples {
        let sigma = travel * k as f64 / samples as f64;
        let (a, b) = (g.sample(sigma), reference.sample(sigma));
        d_beta = d_beta.max((a.heading - b.heading).abs());
        let (ra, rb) = (
            g.wheel_path(&a).max_rate(),
            reference.wheel_path(&b).max_rate(),
        );
        d_rate = d_rate.max((ra / rb - 1.0).abs());
    }
    (d_beta, d_rate)
}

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

/// A 50 m race-track-like centre line through 1001 points, as a survey gives it: a closed
/// loop of ten random harmonics (fixed seed), resampled by arc length, with 2 mm of noise at
/// each point (kinks between consecutive segments), open at the last point.
pub fn track_50m() -> Vec<[f64; 2]> {
    let mut state: u64 = 20_261_218;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let harmonics: Vec<(f64, f64, f64)> = (2..12)
        .map(|k| {
            let k = k as f64;
            (
                (k),
                (uniform() - 0.5) * 0.5 / k.powf(1.2),
                uniform() * std::f64::consts::TAU,
            )
        })
        .collect();
    let m = 4000;
    let raw: Vec<[f64; 2]> = (0..=m)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / m as f64;
            let r = 1.0
                + harmonics
                    .iter()
                    .map(|(k, c, p)| c * (k * a + p).cos())
                    .sum::<f64>();
            [1.6 * r * a.cos(), r * a.sin()]
        })
        .collect();
    let mut cum = vec![0.0];
    for w in raw.windows(2) {
        cum.push(cum[cum.len() - 1] + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
    }
    // 0.97 of the loop, so that the track does not end where it starts.
    let scale = 50.0 / (0.97 * cum[m]);
    let mut j = 0;
    (0..=1000)
        .map(|i| {
            let s = 0.97 * cum[m] * i as f64 / 1000.0;
            while j < m - 1 && cum[j + 1] < s {
                j += 1;
            }
            let f = (s - cum[j]) / (cum[j + 1] - cum[j]);
            let x = raw[j][0] + f * (raw[j + 1][0] - raw[j][0]);
            let y = raw[j][1] + f * (raw[j + 1][1] - raw[j][1]);
            [
                scale * x + 0.004 * (uniform() - 0.5),
                scale * y + 0.004 * (uniform() - 0.5),
            ]
        })
        .collect()
}
