//! Random numbers (NaN, infinities, zero, negative, huge) at every public constructor:
//! each returns Ok or Err and never panics; what it returns is what its documentation says:
//! a value whose figures are finite and positive, or an error exactly when an input is out
//! of its documented range.

mod common;

use std::sync::Arc;

use common::nasty;
use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    compatibility::ScaledTiming,
    path::{GraphPath, Parametric},
    robot::SpeedBound,
    timing::{ConstantSpeed, SampledTiming},
};
use nalgebra::Vector2;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn robot_and_limits(r in nasty(), l in nasty(), phi in nasty(), um in nasty()) {
        if let Ok(robot) = Robot::new(r, l, phi) {
            prop_assert!(robot.wheel_radius() > 0.0 && robot.phi() > 0.0);
            match ReachableSet::new(robot, um) {
                Ok(set) => {
                    prop_assert!(um > 0.0 && um.is_finite());
                    let tight = set.bound(SpeedBound::TightDisc);
                    prop_assert!(tight.is_finite() && tight > 0.0, "{tight}");
                }
                Err(e) => prop_assert!(!(1e-30..=1e30).contains(&um), "{um}: {e}"),
            }
        }
    }

    #[test]
    fn lines_arcs_and_composites(a in nasty(), b in nasty(), c in nasty(), d in nasty()) {
        let line = Line::new(Vector2::new(a, b), Vector2::new(c, d));
        let arc = CircularArc::new(Vector2::new(a, b), c, d, a);
        if let (Ok(line), Ok(arc)) = (line, arc) {
            let (a_len, b_len) = (line.length(), arc.length());
            // Joined only where the arc starts at the line's end (within the tolerance).
            if let Ok(both) = Composite::new(vec![Box::new(line), Box::new(arc)]) {
                prop_assert!(((both.length() - a_len - b_len) / (a_len + b_len)).abs() < 1e-12);
            }
            match Composite::with_tolerance(vec![Box::new(line)], c) {
                Ok(one) => prop_assert_eq!(one.length(), a_len),
                Err(e) => prop_assert!(!(c > 0.0 && c.is_finite()), "{c}: {e}"),
            }
        }
    }

    #[test]
    fn splines(pts in prop::collection::vec((nasty(), nasty()), 0..6)) {
        let pts: Vec<[f64; 2]> = pts.into_iter().map(|(x, y)| [x, y]).collect();
        if let Ok(s) = Spline::new(&pts) {
            prop_assert!(s.length() > 0.0 && s.length().is_finite());
        }
    }

    #[test]
    fn timing_laws(v in nasty(), len in nasty(), t in prop::collection::vec(nasty(), 0..5),
                   s in prop::collection::vec(nasty(), 0..5)) {
        let usable = |x: f64| x > 0.0 && x.is_finite();
        match ConstantSpeed::new(v, len) {
            Ok(law) => prop_assert_eq!(law.duration(), len / v),
            Err(e) => prop_assert!(!(usable(v) && usable(len)), "{v} {len}: {e}"),
        }
        if let Ok(law) = SampledTiming::new(t, s) {
            let law: Arc<dyn TimingLaw> = Arc::new(law);
            prop_assert!(usable(law.duration()) && usable(law.total_arc_length()));
            match ScaledTiming::new(law.clone(), v) {
                Ok(fast) => prop_assert!(
                    (fast.duration() - law.duration() / v).abs() <= 1e-12 * fast.duration()
                ),
                Err(e) => prop_assert!(!usable(v), "{v}: {e}"),
            }
            if let Ok(line) = Line::new(Vector2::new(0.0, 0.0), Vector2::new(law.total_arc_length(), 0.0)) {
                // The law ends where the line does.
                prop_assert!(Trajectory::new(Arc::new(line), law).is_ok());
            }
        }
    }
}

// Each case may tabulate up to three arc lengths of wild closures: fewer cases.
proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn curves_from_closures(t0 in nasty(), t1 in nasty(), k in nasty()) {
        // A path that is built has a finite, positive length.
        if let Ok(p) = Parametric::new(move |t| k * t, |t| t.sin(), t0, t1) {
            prop_assert!(p.length() > 0.0 && p.length().is_finite(), "{}", p.length());
        }
        if let Ok(p) = GraphPath::new(move |x| k * x * x, t0, t1) {
            prop_assert!(p.length() > 0.0 && p.length().is_finite(), "{}", p.length());
        }
        if let Ok(tr) = Trajectory::analytic(move |t| k * t, |t| t, t1) {
            let d = tr.timing().duration();
            prop_assert!(d > 0.0 && d.is_finite(), "{d}");
        }
    }
}
