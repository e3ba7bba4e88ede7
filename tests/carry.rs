//! Cooperative load carrying: poles (eq. 26), two-rotation plans, eq. (28).

use std::f64::consts::{FRAC_PI_2, PI};

use diffdrive_refine::front::paper::*;
use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    carry::{pole, rod_length_error, two_rotation_plans, velocity_ratio, RodPose},
    refine::{SharedSettings, MAX_SHARED_SEGMENTS},
    robot::rotation,
    sim::shared_gamma,
};
use nalgebra::Vector2;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

fn rod(a: Vector2<f64>, b: Vector2<f64>) -> RodPose {
    RodPose {
        first: a,
        second: b,
    }
}

#[test]
fn poles_of_hand_checked_displacements() {
    // Quarter turn about the first end.
    let p = pole(rod(v(0.0, 0.0), v(1.0, 0.0)), rod(v(0.0, 0.0), v(0.0, 1.0))).expect("rotation");
    assert!((p.pole - v(0.0, 0.0)).norm() < 1e-12 && (p.angle - FRAC_PI_2).abs() < 1e-12);
    // Half turn about the origin.
    let p = pole(
        rod(v(1.0, 0.0), v(2.0, 0.0)),
        rod(v(-1.0, 0.0), v(-2.0, 0.0)),
    )
    .expect("rotation");
    assert!((p.pole - v(0.0, 0.0)).norm() < 1e-12 && (p.angle.abs() - PI).abs() < 1e-12);
    // Quarter turn plus a shift: solved by hand, (I - R) P = X1' - R X1 gives P = (0, 1).
    let start = rod(v(0.0, 0.0), v(1.0, 0.0));
    let end = rod(v(1.0, 1.0), v(1.0, 2.0));
    let p = pole(start, end).expect("rotation");
    assert!((p.pole - v(0.0, 1.0)).norm() < 1e-12, "{:?}", p.pole);
    // The rotation about the pole maps the start pose onto the end pose.
    let moved = start.rotated(p.pole, p.angle);
    assert!((moved.first - end.first).norm() < 1e-12 && (moved.second - end.second).norm() < 1e-12);
}

#[test]
fn printed_sign_of_phi_12_rotates_the_wrong_way() {
    // Eq. (26) as printed: phi_12 = initial angle - final angle, with the same R().
    let start = rod(v(0.0, 0.0), v(1.0, 0.0));
    let end = rod(v(1.0, 1.0), v(1.0, 2.0));
    let phi12 = start.angle() - end.angle();
    let r = rotation(phi12);
    let m = nalgebra::Matrix2::identity() - r;
    let printed = m.try_inverse().expect("invertible") * (end.first - r * start.first);
    let moved = start.rotated(printed, phi12);
    assert!(
        (moved.second - end.second).norm() > 0.5,
        "the printed convention should fail here"
    );
}

#[test]
fn pole_rejects_translations_and_stretches() {
    let start = rod(v(0.0, 0.0), v(1.0, 0.0));
    assert!(
        pole(start, rod(v(3.0, 1.0), v(4.0, 1.0))).is_err(),
        "pure translation"
    );
    assert!(
        pole(start, rod(v(0.0, 0.0), v(0.0, 2.0))).is_err(),
        "length changes"
    );
    assert!(pole(start, rod(v(f64::NAN, 0.0), v(0.0, 1.0))).is_err());
}

#[test]
fn section_v_plans_reach_the_target_both_ways() {
    let target = v(-7.4, 2.9);
    let (p1, p2) = (v(1.0, -2.0), v(-3.5, 3.0));
    let plans = two_rotation_plans(section_v_start(), target, p1, p2).expect("circles meet");
    assert!(
        (plans[0].switch_point() - plans[1].switch_point()).norm() > 0.1,
        "two distinct solutions"
    );
    let c0 = section_v_start().centre();
    for plan in &plans {
        let sw = plan.switch_point();
        // On both circles: about P1 through the start centre, about P2 through the target.
        assert!(((sw - p1).norm() - (c0 - p1).norm()).abs() < 1e-12);
        assert!(((sw - p2).norm() - (target - p2).norm()).abs() < 1e-12);
        assert!((plan.rods[2].centre() - target).norm() < 1e-12);
        for r in &plan.rods {
            assert!((r.length() - 1.0).abs() < 1e-12, "rigid");
        }
        // Robot paths start at the robots and end at the final rod ends.
        for i in 0..2 {
            let path = plan.robot_path(i).expect("valid");
            let (a, b) = if i == 0 {
                (plan.rods[0].first, plan.rods[2].first)
            } else {
                (plan.rods[0].second, plan.rods[2].second)
            };
            assert!((path.point(0.0) - a).norm() < 1e-12);
            assert!((path.point(path.length()) - b).norm() < 1e-9);
        }
        // Rigid speeds: same angular rate per rotation, the faster robot at 0.35.
        let laws = plan.speed_laws(0.35).expect("valid");
        let radii = plan.radii();
        for k in 0..2 {
            let s0 = if k == 0 {
                0.0
            } else {
                radii[0][0] * plan.rotations[0].angle.abs()
            };
            let s1 = if k == 0 {
                0.0
            } else {
                radii[0][1] * plan.rotations[0].angle.abs()
            };
            let (v0, v1) = (laws[0].speed_at(s0 + 1e-6), laws[1].speed_at(s1 + 1e-6));
            assert!((v0.max(v1) - 0.35).abs() < 1e-12);
            assert!((v1 / v0 - radii[k][1] / radii[k][0]).abs() < 1e-12);
        }
        assert!(
            (laws[0].duration() - laws[1].duration()).abs() < 1e-9,
            "both finish together"
        );
    }
}

#[test]
fn eq_28_for_a_pure_rotation_is_the_ratio_of_radii() {
    let pole_p = v(1.0, -2.0);
    let (x1, x2) = (v(2.0, 1.0), v(3.0, 1.0));
    // Directions of motion for a counter-clockwise rotation: perpendicular to the radius.
    let dir = |x: Vector2<f64>| {
        let e = x - pole_p;
        e.y.atan2(e.x) + FRAC_PI_2
    };
    let ratio = velocity_ratio(x1, x2, dir(x1), dir(x2)).expect("defined");
    assert!((ratio - (x2 - pole_p).norm() / (x1 - pole_p).norm()).abs() < 1e-12);
    // Degenerate: both moving perpendicular to the rod.
    assert!(velocity_ratio(x1, x2, FRAC_PI_2, FRAC_PI_2).is_none());
    assert!((rod_length_error(x1, x2, 1.0)).abs() < 1e-15);
}

#[test]
fn shared_gamma_takes_the_smallest() {
    let mut cmds = [Command::default(); 2];
    cmds[0].unscaled = WheelSpeeds {
        left: 10.0,
        right: 12.0,
    };
    cmds[0].set_gamma(0.5);
    cmds[1].unscaled = WheelSpeeds {
        left: 4.0,
        right: 4.0,
    };
    cmds[1].set_gamma(1.0);
    shared_gamma(&mut cmds);
    assert_eq!(cmds[1].gamma, 0.5);
    assert_eq!(
        cmds[1].u,
        WheelSpeeds {
            left: 2.0,
            right: 2.0
        }
    );
}

/// The shared warp's settings are checked by one rule before any work: the segments within
/// [1, MAX_SHARED_SEGMENTS] by name (none was reported as too few members), and the
/// refiner's rules for the rest.
#[test]
fn shared_settings_are_validated_by_name() {
    let ok = SharedSettings::default();
    assert!(ok.validate().is_ok());
    for segments in [0, MAX_SHARED_SEGMENTS + 1, 1_000_000] {
        let bad = SharedSettings {
            segments,
            ..SharedSettings::default()
        };
        let err = bad.validate().expect_err("out of range");
        assert_eq!(err.field(), Some("segments"), "{err}");
    }
    let edge = SharedSettings {
        segments: MAX_SHARED_SEGMENTS,
        ..SharedSettings::default()
    };
    assert!(edge.validate().is_ok());
    let period = SharedSettings {
        period: -1.0,
        ..SharedSettings::default()
    };
    assert_eq!(
        period.validate().expect_err("negative").field(),
        Some("period")
    );
}
