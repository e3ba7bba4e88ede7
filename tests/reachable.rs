//! The exact reachable set (the rhombus) and the bounds of Theorems I and II.

mod common;

use common::{heading, robot, wheel_limit};
use diffdrive_refine::robot::{ReachableSet, Robot, SpeedBound};
use nalgebra::Vector2;
use proptest::prelude::*;

fn dir(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

#[test]
fn table_i_bounds() {
    let robot = Robot::table_i();
    let at20 = ReachableSet::new(robot, 20.0).expect("valid");
    let at10 = ReachableSet::new(robot, 10.0).expect("valid");
    assert!((at20.bound(SpeedBound::TheoremII) - 0.35677).abs() < 5e-6);
    assert!((at10.bound(SpeedBound::TheoremI) - 0.346).abs() < 5e-4);
    assert!((at20.bound(SpeedBound::TightDisc) - 0.40769).abs() < 5e-6);
}

#[test]
fn bad_limits_are_errors() {
    for um in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(ReachableSet::new(Robot::table_i(), um).is_err(), "{um}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn below_tight_disc_is_admissible_everywhere(robot in robot(), um in wheel_limit(),
            beta in heading(), theta in heading(), frac in 0.0f64..1.0) {
        let set = ReachableSet::new(robot, um).expect("valid");
        let v = set.bound(SpeedBound::TightDisc) * frac * (1.0 - 1e-12);
        prop_assert!(set.is_admissible(beta, dir(theta) * v));
        // Theorem II is weaker than the tight disc.
        prop_assert!(set.bound(SpeedBound::TheoremII) <= set.bound(SpeedBound::TightDisc) * (1.0 + 1e-15));
    }

    #[test]
    fn above_theorem_i_is_admissible_nowhere(robot in robot(), um in wheel_limit(),
            beta in heading(), theta in heading(), frac in 1.0f64..3.0) {
        let set = ReachableSet::new(robot, um).expect("valid");
        let v = set.bound(SpeedBound::TheoremI) * frac * (1.0 + 1e-9);
        prop_assert!(!set.is_admissible(beta, dir(theta) * v));
    }

    #[test]
    fn both_bounds_are_tight(robot in robot(), um in wheel_limit(), beta in heading()) {
        let set = ReachableSet::new(robot, um).expect("valid");
        // The Theorem I speed is reached in the best direction...
        let best = robot.singular_directions(beta).output_max;
        prop_assert!(set.is_admissible(beta, best * set.bound(SpeedBound::TheoremI) * (1.0 - 1e-12)));
        // ...and the tight disc touches the rhombus: slightly above it, some direction fails.
        let lo = (0..3600).map(|k| set.max_speed(beta, k as f64 * std::f64::consts::TAU / 3600.0))
            .fold(f64::INFINITY, f64::min);
        prop_assert!(lo <= set.bound(SpeedBound::TightDisc) * (1.0 + 1e-5));
    }

    #[test]
    fn max_speed_agrees_with_bisection(robot in robot(), um in wheel_limit(),
            beta in heading(), theta in heading()) {
        let set = ReachableSet::new(robot, um).expect("valid");
        let (mut lo, mut hi) = (0.0, 10.0 * set.bound(SpeedBound::TheoremI));
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if set.is_admissible(beta, dir(theta) * mid) { lo = mid } else { hi = mid }
        }
        let v = set.max_speed(beta, theta);
        prop_assert!((v - lo).abs() <= 1e-12 * v, "{v} vs {lo}");
    }
}
