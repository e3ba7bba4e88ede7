//! The robot model: Table I figures, eq. (1) as printed, singular values and directions
//! against a numeric SVD.

mod common;

use common::{heading, rel, robot};
use diffdrive_refine::robot::{Robot, WheelSpeeds};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

/// Singular values by faer's SVD, largest first: an independent numeric computation.
fn numeric_singular_values(m: &Matrix2<f64>) -> [f64; 2] {
    let f = faer::Mat::<f64>::from_fn(2, 2, |i, j| m[(i, j)]);
    let mut s = f.singular_values().expect("2x2 SVD converges");
    s.sort_by(|a, b| b.total_cmp(a));
    [s[0], s[1]]
}

/// Eq. (1)/(4) exactly as printed, with d = 2 L cos(phi).
fn b_as_printed(robot: &Robot, beta: f64) -> [[f64; 2]; 3] {
    let (r, l, phi) = (robot.wheel_radius(), robot.com_distance(), robot.phi());
    let d = 2.0 * l * phi.cos();
    [
        [
            r * l * (beta + phi).cos() / d,
            r * beta.cos() - r * l * (beta + phi).cos() / d,
        ],
        [
            r * beta.sin() - r * l * (beta - phi).sin() / d,
            r * l * (beta - phi).sin() / d,
        ],
        [-r / d, r / d],
    ]
}

#[test]
fn table_i_figures() {
    let robot = Robot::table_i();
    let sv = robot.singular_values();
    assert!((sv.max - 0.0244659).abs() < 1e-7, "sigma_max = {}", sv.max);
    assert!((sv.min - 0.0178384).abs() < 1e-7, "sigma_min = {}", sv.min);
    assert!((robot.wheel_separation() - 0.0808).abs() < 5e-5);
    assert_eq!(Robot::new(0.0346, 0.05, 0.63), Ok(robot));
}

#[test]
fn phi_zero_is_rejected_with_the_reason() {
    let err = Robot::new(0.0346, 0.05, 0.0).expect_err("phi = 0 is singular");
    let msg = err.to_string();
    assert!(
        msg.starts_with("phi: must lie in (0, pi/2), got 0"),
        "{msg}"
    );
    assert!(msg.contains("singular"), "{msg}");
    let err = Robot::new(0.0346, 0.05, 1.7).expect_err("phi > pi/2");
    assert_eq!(err.to_string(), "phi: must lie in (0, pi/2), got 1.7");
    assert!(Robot::new(-1.0, 0.05, 0.6).is_err());
    assert!(Robot::new(0.03, 0.0, 0.6).is_err());
    assert!(Robot::new(f64::NAN, 0.05, 0.6).is_err());
}

#[test]
fn steady_backward_drive_needs_v_over_r() {
    // Driving straight (either way) is the cheapest motion: |u| = v / r on both wheels.
    let robot = Robot::table_i();
    let u = robot.wheel_speeds(0.0, Vector2::new(-0.35, 0.0));
    assert!((u.left + 0.35 / 0.0346).abs() < 1e-12 && (u.right - u.left).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn analytic_singular_values_match_numeric_svd(robot in robot(), beta in heading()) {
        let sv = robot.singular_values();
        let [smax, smin] = numeric_singular_values(&robot.b_v(beta));
        prop_assert!(rel(sv.max, smax) < 1e-12, "{} vs {}", sv.max, smax);
        prop_assert!(rel(sv.min, smin) < 1e-12, "{} vs {}", sv.min, smin);
        // Eq. (10) as printed.
        let phi = robot.phi();
        let r = robot.wheel_radius();
        let plus = r * (1.0 + (2.0 * phi).cos()).sqrt() / (2.0 * phi.cos());
        let minus = r * (1.0 - (2.0 * phi).cos()).sqrt() / (2.0 * phi.cos());
        prop_assert!(rel(sv.max, plus.max(minus)) < 1e-12);
        prop_assert!(rel(sv.min, plus.min(minus)) < 1e-12);
    }

    #[test]
    fn b_v_times_inverse_is_identity(robot in robot(), beta in heading()) {
        let p = robot.b_v(beta) * robot.b_v_inv(beta);
        let q = robot.b_v_inv(beta) * robot.b_v(beta);
        for e in [p - Matrix2::identity(), q - Matrix2::identity()] {
            // b_v has entries ~ r and its inverse ~ 1/(r tan phi): scale the tolerance by the condition.
            let cond = robot.singular_values().max / robot.singular_values().min;
            prop_assert!(e.amax() < 1e-14 * cond.max(1.0) * 10.0, "{e}");
        }
    }

    #[test]
    fn b_matches_eq_1_as_printed(robot in robot(), beta in heading()) {
        let b = robot.b(beta);
        let printed = b_as_printed(&robot, beta);
        for (i, row) in printed.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                prop_assert!((b[(i, j)] - v).abs() < 1e-12 * (1.0 + v.abs()), "B[{i}][{j}]");
            }
        }
    }

    #[test]
    fn singular_directions_map_as_claimed(robot in robot(), beta in heading()) {
        let sv = robot.singular_values();
        let dirs = robot.singular_directions(beta);
        let bv = robot.b_v(beta);
        let e_max = bv * dirs.input_max - dirs.output_max * sv.max;
        let e_min = bv * dirs.input_min - dirs.output_min * sv.min;
        prop_assert!(e_max.norm() < 1e-13 && e_min.norm() < 1e-13);
        prop_assert!((dirs.output_max.dot(&dirs.output_min)).abs() < 1e-14);
        prop_assert!((dirs.input_max.norm() - 1.0).abs() < 1e-14);
        // For phi < 45 deg the largest gain is along the heading (Lemma 1); above, across it.
        let heading_dir = Vector2::new(beta.cos(), beta.sin());
        let along = dirs.output_max.dot(&heading_dir).abs();
        if robot.phi() < std::f64::consts::FRAC_PI_4 {
            prop_assert!((along - 1.0).abs() < 1e-12);
        } else {
            prop_assert!(along < 1e-12);
        }
    }

    #[test]
    fn wheel_speeds_invert_velocity(robot in robot(), beta in heading(),
                                    ul in -30.0f64..30.0, ur in -30.0f64..30.0) {
        let u = WheelSpeeds { left: ul, right: ur };
        let (v, beta_dot) = robot.velocity(beta, u);
        let back = robot.wheel_speeds(beta, v);
        prop_assert!((back.left - ul).abs() < 1e-9 && (back.right - ur).abs() < 1e-9);
        let b = robot.b(beta);
        prop_assert!((b[(2, 0)] * ul + b[(2, 1)] * ur - beta_dot).abs() < 1e-12);
    }
}

/// A robot by its dimensions: the controlled point `a` ahead of the axle's midpoint, the
/// wheels `w` apart. Checked against the geometry itself: the point's distance to each
/// wheel's contact is L, and the angle between that line and the axle (from the dot product)
/// is phi.
#[test]
fn a_robot_from_its_dimensions_matches_its_geometry() {
    for (r, w, a) in [(0.0346, 0.08, 0.03), (0.1, 0.5, 0.01), (0.02, 0.02, 0.2)] {
        let robot = Robot::from_dimensions(r, w, a).expect("valid");
        let point = nalgebra::Vector2::new(a, 0.0);
        let wheels = [
            nalgebra::Vector2::new(0.0, w / 2.0),
            nalgebra::Vector2::new(0.0, -w / 2.0),
        ];
        for wheel in wheels {
            let to_wheel = wheel - point;
            assert!((to_wheel.norm() - robot.com_distance()).abs() < 1e-15);
            let axle = (wheels[0] - wheels[1]).normalize();
            let angle = (to_wheel.normalize().dot(&axle)).abs().acos();
            assert!(
                (angle - robot.phi()).abs() < 1e-12,
                "{angle} {}",
                robot.phi()
            );
        }
        assert_eq!(robot.wheel_radius(), r);
    }
    for (w, a, field) in [
        (0.0, 0.03, "track_width"),
        (0.08, -0.01, "point_ahead"),
        (f64::NAN, 0.03, "track_width"),
    ] {
        let err = Robot::from_dimensions(0.03, w, a).expect_err("invalid");
        assert_eq!(err.field(), Some(field), "{err}");
    }
}
