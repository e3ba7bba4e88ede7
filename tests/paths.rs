//! Paths: closed-form lengths, numeric arc lengths on curves of known length, projections.

mod common;

use std::f64::consts::{PI, TAU};
use std::sync::Arc;

use diffdrive_refine::{
    error::Error,
    path::{CircularArc, Composite, GraphPath, Line, Parametric, Path, Spline},
};
use nalgebra::Vector2;
use proptest::prelude::*;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

/// The closest point by brute force on a fine grid: an independent reference.
fn brute_force_distance(path: &dyn Path, p: Vector2<f64>) -> f64 {
    let n = 200_000;
    (0..=n)
        .map(|k| (p - path.point(path.length() * k as f64 / n as f64)).norm())
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn closed_form_lengths() {
    let line = Line::new(v(1.0, 2.0), v(4.0, 6.0)).expect("valid");
    assert!((line.length() - 5.0).abs() < 1e-12);
    let circle = CircularArc::new(v(0.3, -1.0), 1.7, 0.4, TAU).expect("valid");
    assert!((circle.length() - TAU * 1.7).abs() < 1e-12);
    let arc = CircularArc::new(v(0.0, 0.0), 2.5, 1.0, -0.8).expect("valid");
    assert!((arc.length() - 2.0).abs() < 1e-12);
    assert!(
        (arc.curvature(1.0) + 0.4).abs() < 1e-12,
        "clockwise arc turns right"
    );
    // The end of the arc is where the sweep says.
    let end = arc.point(arc.length());
    assert!((end - 2.5 * v(0.2f64.cos(), 0.2f64.sin())).norm() < 1e-12);
}

#[test]
fn parametric_arc_length_on_known_curves() {
    // Circle of radius 1.3 with a non-uniform parameterisation.
    let c = Parametric::new(
        |t| 1.3 * (t * t).cos(),
        |t| 1.3 * (t * t).sin(),
        0.0,
        TAU.sqrt(),
    )
    .expect("valid");
    assert!(common::rel(c.length(), 1.3 * TAU) < 1e-9, "{}", c.length());
    // Cycloid arch: length 8 a.
    let a = 0.7;
    let cy = Parametric::new(
        move |t| a * (t - t.sin()),
        move |t| a * (1.0 - t.cos()),
        0.0,
        TAU,
    )
    .expect("valid");
    assert!(common::rel(cy.length(), 8.0 * a) < 1e-9, "{}", cy.length());
    // Parabola y = x^2 on [0, 1]: (2 sqrt5 + asinh 2) / 4.
    let g = GraphPath::new(|x| x * x, 0.0, 1.0).expect("valid");
    let exact = (2.0 * 5f64.sqrt() + 2f64.asinh()) / 4.0;
    assert!(common::rel(g.length(), exact) < 1e-9, "{}", g.length());
    // Curvature of the circle, and of the parabola at its vertex (2).
    assert!((c.curvature(1.0) - 1.0 / 1.3).abs() < 1e-7);
    assert!((g.curvature(0.0) - 2.0).abs() < 1e-6);
}

#[test]
fn spline_arc_length_on_known_curves() {
    // Unevenly spaced collinear points: the natural spline is the segment itself.
    let pts = [[0.0, 0.0], [0.3, 0.4], [1.5, 2.0], [1.8, 2.4], [3.0, 4.0]];
    let s = Spline::new(&pts).expect("valid");
    assert!(common::rel(s.length(), 5.0) < 1e-12, "{}", s.length());
    // Arc length against a fine polyline of the same spline (Richardson-free reference).
    let wavy =
        Spline::new(&[[0.0, 0.0], [1.0, 1.0], [2.0, -0.5], [3.0, 0.3], [4.0, 0.0]]).expect("valid");
    let n = 400_000;
    let mut poly = 0.0;
    let mut prev = wavy.point(0.0);
    for k in 1..=n {
        let p = wavy.point(wavy.length() * k as f64 / n as f64);
        poly += (p - prev).norm();
        prev = p;
    }
    // The polyline's error is O(kappa^2 h^3) per chord: far below 1e-9 here.
    assert!(
        common::rel(wavy.length(), poly) < 1e-9,
        "{} vs {}",
        wavy.length(),
        poly
    );
    // Points are interpolated.
    let knots = wavy.knot_arc_lengths();
    assert!((wavy.point(knots[2]) - v(2.0, -0.5)).norm() < 1e-10);
}

#[test]
fn arc_length_parameterisation_has_unit_speed() {
    let wavy = Spline::new(&[[0.0, 0.0], [1.0, 1.0], [2.0, -0.5], [3.0, 0.3]]).expect("valid");
    let h = 1e-5;
    for k in 1..50 {
        let s = wavy.length() * k as f64 / 50.0;
        let speed = (wavy.point(s + h) - wavy.point(s - h)).norm() / (2.0 * h);
        assert!((speed - 1.0).abs() < 1e-8, "speed {speed} at {s}");
        let heading = (wavy.point(s + h) - wavy.point(s - h)).normalize();
        assert!((heading - wavy.tangent(s)).norm() < 1e-8);
        let turn = diffdrive_refine::path::wrap_angle(
            wavy.tangent_angle(s + h) - wavy.tangent_angle(s - h),
        );
        assert!((turn / (2.0 * h) - wavy.curvature(s)).abs() < 1e-5);
    }
}

#[test]
fn bad_input_is_an_error() {
    assert!(matches!(
        Spline::new(&[[0.0, 0.0]]),
        Err(Error::TooFewPoints { .. })
    ));
    assert!(matches!(
        Spline::new(&[[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]]),
        Err(Error::RepeatedPoint { index: 1, .. })
    ));
    assert!(matches!(
        Spline::new(&[[0.0, f64::NAN], [1.0, 1.0]]),
        Err(Error::NotFinite { .. })
    ));
    assert!(matches!(
        Line::new(v(1.0, 1.0), v(1.0, 1.0)),
        Err(Error::ZeroLength { .. })
    ));
    assert!(CircularArc::new(v(0.0, 0.0), 1.0, 0.0, 0.0).is_err());
    assert!(CircularArc::new(v(0.0, 0.0), -1.0, 0.0, 1.0).is_err());
    assert!(
        Parametric::new(|t| t, |t| t.ln(), -1.0, 1.0).is_err(),
        "NaN inside the domain"
    );
    assert!(
        Parametric::new(|_| 1.0, |_| 2.0, 0.0, 1.0).is_err(),
        "zero length"
    );
    assert!(
        Parametric::new(|t| t, |t| t, 1.0, 1.0).is_err(),
        "empty domain"
    );
}

#[test]
fn projection_offset_sign_on_both_sides() {
    let paths: Vec<Box<dyn Path>> = vec![
        Box::new(Line::new(v(0.0, 0.0), v(2.0, 1.0)).expect("valid")),
        Box::new(CircularArc::new(v(0.0, 0.0), 1.0, 0.0, PI).expect("valid")),
        Box::new(CircularArc::new(v(0.0, 0.0), 1.0, 0.0, -PI).expect("valid")),
        Box::new(Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, -0.5]]).expect("valid")),
        Box::new(GraphPath::new(|x| (2.0 * x).sin(), 0.0, 3.0).expect("valid")),
    ];
    for path in &paths {
        for k in 1..10 {
            let s = path.length() * k as f64 / 10.0;
            let f = path.frame(s);
            for side in [1.0, -1.0] {
                let d = 0.05 * side;
                let p = f.point + f.normal() * d;
                let pr = path.project(p, None);
                assert!(
                    (pr.offset - d).abs() < 1e-9,
                    "{path:?} at {s}: {} vs {d}",
                    pr.offset
                );
                assert!((pr.s - s).abs() < 1e-7, "{path:?}: s {} vs {s}", pr.s);
                let hinted = path.project(p, Some(s + 0.01));
                assert!((hinted.s - s).abs() < 1e-7);
            }
        }
    }
}

#[test]
fn graph_offset_sign_agrees_with_eq_16() {
    let g = GraphPath::new(|x| 0.3 * x * x - x, -1.0, 2.0).expect("valid");
    for (x, y) in [(0.0, 0.5), (0.5, -1.0), (1.5, 0.0), (-0.5, 0.2)] {
        let pr = g.project(v(x, y), None);
        assert_eq!(
            pr.offset.signum(),
            g.g_sigma(x, y).signum(),
            "at ({x}, {y})"
        );
    }
}

#[test]
fn hint_keeps_a_figure_eight_on_its_branch() {
    // Lemniscate of Gerono: crosses itself at the origin.
    let c = Parametric::new(|t| t.sin(), |t| t.sin() * t.cos(), 0.0, TAU).expect("valid");
    let s_first = c.project(v(0.0, 0.0), Some(0.0)).s;
    let s_second = c.project(v(0.0, 0.0), Some(c.length() * 0.5)).s;
    assert!(s_first < 1e-9, "{s_first}");
    assert!((s_second - 0.5 * c.length()).abs() < 1e-6, "{s_second}");
}

#[test]
fn composite_continuity_and_kinks() {
    let a = Line::new(v(0.0, 0.0), v(1.0, 0.0)).expect("valid");
    let b = CircularArc::new(v(1.0, 1.0), 1.0, -PI / 2.0, PI / 2.0).expect("valid");
    let c = Line::new(v(2.0, 1.0), v(2.0, 3.0)).expect("valid");
    let d = Line::new(v(2.0, 3.0), v(0.0, 3.0)).expect("valid");
    let path = Composite::new(vec![Box::new(a), Box::new(b), Box::new(c), Box::new(d)])
        .expect("continuous");
    assert!((path.length() - (1.0 + PI / 2.0 + 2.0 + 2.0)).abs() < 1e-12);
    // Smooth line-arc-line joints, one left-hand corner.
    assert_eq!(path.kinks().len(), 1);
    assert_eq!(path.kinks()[0].index, 2);
    assert!((path.kinks()[0].angle - PI / 2.0).abs() < 1e-12);
    assert!(
        (path.point(1.0 + PI / 4.0) - v(1.0 + 0.5f64.sqrt(), 1.0 - 0.5f64.sqrt())).norm() < 1e-12
    );
    let gap = Line::new(v(2.0, 3.1), v(0.0, 3.0)).expect("valid");
    let err = Composite::new(vec![Box::new(c), Box::new(gap)]).expect_err("gap");
    assert!(
        matches!(err, Error::Discontinuous { index: 0, .. }),
        "{err}"
    );
    assert!(Composite::new(vec![]).is_err());
    // Projection onto the chain.
    let pr = path.project(v(1.5, -0.2), None);
    assert!((pr.s - 1.0).abs() < 0.5 && pr.offset < 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn projection_matches_brute_force(pts in common::smooth_points(3..8), u in 0.0f64..1.0,
                                      off in -0.3f64..0.3, along in -0.2f64..0.2) {
        let path = Spline::new(&pts).expect("distinct points");
        let f = path.frame(u * path.length());
        let p = f.point + f.normal() * off + f.tangent() * along;
        let pr = path.project(p, None);
        let d = (p - pr.point).norm();
        let reference = brute_force_distance(&path, p);
        prop_assert!(d <= reference + 1e-9, "projection {d} vs brute force {reference}");
        prop_assert!(pr.offset.abs() <= d + 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The warm-started projection (Newton in the curve's own parameter, as the control loop
    /// and the geometry call it) against independent evaluations: the closest point of the
    /// brute-force search, the frame at the arc length it returns (found by inverting the
    /// arc length, another code path), and the first-order condition of a closest point.
    #[test]
    fn hinted_projection_is_a_closest_point(pts in common::smooth_points(3..8),
                                            u in 0.0f64..1.0, off in -0.2f64..0.2,
                                            along in -0.05f64..0.05, a in 0.5f64..2.0,
                                            b in 0.5f64..2.0) {
        let spline = Spline::new(&pts).expect("distinct points");
        // An ellipse arc at non-uniform parameter speed: the closure-based curve.
        let ellipse = Parametric::new(move |t: f64| a * (t * t).cos(),
                                      move |t: f64| b * (t * t).sin(), 0.2, 1.5)
            .expect("valid");
        for path in [&spline as &dyn Path, &ellipse] {
            let s0 = u * path.length();
            let f = path.frame(s0);
            let p = f.point + f.normal() * off + f.tangent() * along;
            let pr = path.project(p, Some(s0 + along));
            let at = path.frame(pr.s);
            prop_assert!((at.point - pr.point).norm() < 1e-9, "point {:?} vs {:?}", at.point, pr.point);
            prop_assert!(diffdrive_refine::path::wrap_angle(at.tangent_angle - pr.tangent_angle).abs() < 1e-9);
            prop_assert!((at.curvature - pr.curvature).abs() < 1e-6 * (1.0 + at.curvature.abs()));
            prop_assert!((pr.offset - (p - at.point).dot(&at.normal())).abs() < 1e-9);
            let e = p - pr.point;
            let inside = pr.s > 1e-9 && pr.s < path.length() - 1e-9;
            if inside {
                prop_assert!(e.dot(&at.tangent()).abs() < 1e-9, "not stationary: {}", e.dot(&at.tangent()));
            }
            let reference = brute_force_distance(path, p);
            prop_assert!(e.norm() <= reference + 1e-9, "{} vs brute force {reference}", e.norm());
            // Beyond either end the projection is the end itself, exactly: callers detect the
            // end of the path by s = length.
            let len = path.length();
            // Newton approaches from inside: just beyond the end (yet well above rounding of
            // the coordinates), its last steps are at rounding level when they reach the end.
            for (s_end, outwards) in [(0.0, -1.0), (len, 1.0)] {
                let f = path.frame(s_end);
                for beyond in [1e-13, 1e-12, 1e-9, along.abs().max(1e-6)] {
                    let q = f.point + f.tangent() * (outwards * beyond * (1.0 + len))
                        + f.normal() * (1e-3 * off);
                    for depth in [1e-6, 1e-3, 0.05] {
                        let pr = path.project(q, Some(s_end - outwards * depth));
                        prop_assert_eq!(pr.s, s_end, "beyond by {}, hint {} inside", beyond, depth);
                    }
                }
            }
        }
    }
}

/// A cusp is where the path turns back on itself: points that go out and back along one line
/// (found where the spline's x is largest, by a dense sampling), a joint of lines that turns
/// by pi; not a sharp turn that still goes round (points off the line, a 170-degree joint),
/// nor a smooth path.
#[test]
fn cusps_are_where_the_path_turns_back_on_itself() {
    let back = Spline::new(&[[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]).expect("valid");
    let cusps = back.cusps();
    assert_eq!(cusps.len(), 1, "{cusps:?}");
    let len = back.length();
    let (mut far, mut at) = (f64::NEG_INFINITY, 0.0);
    for k in 0..=200_000 {
        let s = len * k as f64 / 200_000.0;
        if back.point(s).x > far {
            (far, at) = (back.point(s).x, s);
        }
    }
    assert!((cusps[0] - at).abs() < 1e-4, "{} against {at}", cusps[0]);
    // The tip itself: at least as far as any sample (x falls off linearly in s there).
    let tip = back.point(cusps[0]).x;
    assert!(
        tip >= far - 1e-12 && tip - far < 1e-4,
        "{tip} against {far}"
    );
    let there_and_back = Spline::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]).expect("valid");
    assert_eq!(there_and_back.cusps().len(), 1);
    assert!((there_and_back.cusps()[0] - 1.0).abs() < 1e-9);
    let round = Spline::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.1]]).expect("valid");
    assert!(round.cusps().is_empty(), "{:?}", round.cusps());
    let wavy: Vec<[f64; 2]> = (0..=300)
        .map(|i| [0.02 * i as f64, (0.1 * i as f64).sin()])
        .collect();
    assert!(Spline::new(&wavy).expect("valid").cusps().is_empty());

    let joint = |end: Vector2<f64>| {
        Composite::new(vec![
            Box::new(Line::new(v(0.0, 0.0), v(1.0, 0.0)).expect("valid")),
            Box::new(Line::new(v(1.0, 0.0), end).expect("valid")),
        ])
        .expect("joined")
    };
    assert_eq!(joint(v(0.0, 0.0)).cusps(), vec![1.0]);
    let a = 170f64.to_radians();
    assert!(joint(v(1.0 + a.cos(), a.sin())).cusps().is_empty());
}

/// A path that goes out and back to where the robot starts is refused for its cusp, not for
/// a start that projects onto the path's end (where the reversal brings it back).
#[test]
fn an_out_and_back_path_is_refused_for_its_cusp() {
    use diffdrive_refine::geometry::ClosedLoopGeometry;
    use diffdrive_refine::robot::Robot;
    use diffdrive_refine::steering::{Pose, SteeringSettings};
    let back: Arc<dyn Path> = Arc::new(
        Composite::new(vec![
            Box::new(Line::new(v(0.0, 0.0), v(1.0, 0.0)).expect("valid")),
            Box::new(Line::new(v(1.0, 0.0), v(0.0, 0.0)).expect("valid")),
        ])
        .expect("joined"),
    );
    for start in [Pose::new(0.0, 0.02, 3.0), Pose::new(0.3, 0.02, 3.0)] {
        let start = start.expect("a pose");
        let err = ClosedLoopGeometry::new(
            Robot::table_i(),
            back.clone(),
            start,
            SteeringSettings::default(),
        )
        .expect_err("a cusp");
        assert!(
            matches!(err, Error::Cusp { s, .. } if (s - 1.0).abs() < 1e-12),
            "{err}"
        );
        assert_eq!(err.field(), Some("path"));
    }
}
