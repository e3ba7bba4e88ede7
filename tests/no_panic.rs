//! Random numbers (NaN, infinities, zero, negative, huge) at every public constructor:
//! each returns Ok or Err and never panics.

mod common;

use std::sync::Arc;

use common::nasty;
use diffdrive_refine::*;
use nalgebra::Vector2;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn robot_and_limits(r in nasty(), l in nasty(), phi in nasty(), um in nasty()) {
        if let Ok(robot) = Robot::new(r, l, phi) {
            prop_assert!(robot.wheel_radius() > 0.0 && robot.phi() > 0.0);
            let _ = ReachableSet::new(robot, um);
        }
    }

    #[test]
    fn lines_arcs_and_composites(a in nasty(), b in nasty(), c in nasty(), d in nasty()) {
        let line = Line::new(Vector2::new(a, b), Vector2::new(c, d));
        let arc = CircularArc::new(Vector2::new(a, b), c, d, a);
        if let (Ok(line), Ok(arc)) = (line, arc) {
            let _ = Composite::new(vec![Box::new(line), Box::new(arc)]);
            let _ = Composite::with_tolerance(vec![Box::new(line)], c);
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
        let _ = ConstantSpeed::new(v, len);
        if let Ok(law) = SampledTiming::new(t, s) {
            let law: Arc<dyn TimingLaw> = Arc::new(law);
            let _ = ScaledTiming::new(law.clone(), v);
            if let Ok(line) = Line::new(Vector2::new(0.0, 0.0), Vector2::new(law.total_arc_length(), 0.0)) {
                let _ = Trajectory::new(Arc::new(line), law);
            }
        }
    }
}

// Each case may tabulate up to three arc lengths of wild closures: fewer cases.
proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn curves_from_closures(t0 in nasty(), t1 in nasty(), k in nasty()) {
        let _ = Parametric::new(move |t| k * t, |t| t.sin(), t0, t1);
        let _ = GraphPath::new(move |x| k * x * x, t0, t1);
        let _ = Trajectory::analytic(move |t| k * t, |t| t, t1);
    }
}
