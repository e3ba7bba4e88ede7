//! Timing laws, trajectories, the heading-independent verdict and eq. (15) rescaling.

mod common;

use std::sync::Arc;

use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    compatibility::{check_compatibility, rescale_to_bound, SufficientBound, Verdict},
    timing::{ConstantSpeed, SampledTiming},
};
use nalgebra::Vector2;
use proptest::prelude::*;

fn line(len: f64) -> Arc<dyn Path> {
    Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(len, 0.0)).expect("valid"))
}

/// Strictly increasing times and non-decreasing arc lengths, both from zero.
fn samples() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    prop::collection::vec((0.05f64..2.0, 0.0f64..1.5), 2..12).prop_map(|steps| {
        let (mut t, mut s) = (vec![0.0], vec![0.0]);
        for (dt, ds) in steps {
            t.push(t[t.len() - 1] + dt);
            s.push(s[s.len() - 1] + ds);
        }
        // Keep the total positive.
        let n = s.len() - 1;
        s[n] += 0.1;
        (t, s)
    })
}

#[test]
fn sampled_law_rejects_bad_samples() {
    let e = SampledTiming::new(vec![0.0, 1.0, 1.0], vec![0.0, 1.0, 2.0]).expect_err("flat time");
    assert_eq!(
        e.to_string(),
        "times: must increase strictly, but entry 2 is 1 after 1"
    );
    assert!(SampledTiming::new(vec![0.0, 1.0], vec![0.0]).is_err());
    assert!(SampledTiming::new(vec![0.5, 1.0], vec![0.0, 1.0]).is_err());
    assert!(SampledTiming::new(vec![0.0, 1.0], vec![0.0, 0.0]).is_err());
    assert!(SampledTiming::new(vec![0.0, f64::NAN], vec![0.0, 1.0]).is_err());
}

#[test]
fn trajectory_must_cover_the_path() {
    let law: Arc<dyn TimingLaw> = Arc::new(ConstantSpeed::new(1.0, 2.0).expect("valid"));
    let e = Trajectory::new(line(3.0), law.clone()).expect_err("too short");
    assert!(matches!(e, Error::TimingPathMismatch { .. }), "{e}");
    assert!(Trajectory::new(line(2.0), law).is_ok());
}

#[test]
fn analytic_trajectory_speed_is_norm_of_sigma_dot() {
    // Sigma(t) = (t^2, sin t) on [0, 2]: speed sqrt(4 t^2 + cos^2 t).
    let traj = Trajectory::analytic(|t| t * t, |t| t.sin(), 2.0).expect("valid");
    for k in 0..=20 {
        let t = 0.1 * k as f64;
        let exact = (4.0 * t * t + t.cos().powi(2)).sqrt();
        assert!((traj.timing().speed(t) - exact).abs() < 1e-9, "at {t}");
        let p = traj.position(t);
        assert!(
            (p - Vector2::new(t * t, t.sin())).norm() < 1e-9,
            "position at {t}"
        );
    }
    let peak = traj.timing().max_speed();
    assert!(
        (peak.t - 2.0).abs() < 1e-9
            && (peak.speed - (16.0 + 2f64.cos().powi(2)).sqrt()).abs() < 1e-9
    );
}

#[test]
fn verdicts_of_the_paper() {
    let traj = Trajectory::constant_speed(line(5.0), 0.35).expect("valid");
    let at20 = ReachableSet::new(Robot::table_i(), 20.0).expect("valid");
    let at10 = ReachableSet::new(Robot::table_i(), 10.0).expect("valid");
    match check_compatibility(&traj, &at20, SufficientBound::TheoremII) {
        Verdict::Compatible { bound, limit, .. } => {
            assert_eq!(bound, SufficientBound::TheoremII);
            assert!((limit - 0.35677).abs() < 1e-5);
        }
        v => panic!("expected compatible, got {v:?}"),
    }
    match check_compatibility(&traj, &at10, SufficientBound::TheoremII) {
        Verdict::Incompatible { excess, limit, .. } => {
            assert!((limit - 0.346).abs() < 1e-9 && (excess - 0.004).abs() < 1e-9);
        }
        v => panic!("expected incompatible, got {v:?}"),
    }
    // 0.38 m/s at Um = 20: above Theorem II, below the tight disc, so the bound matters.
    let faster = Trajectory::constant_speed(line(5.0), 0.38).expect("valid");
    assert!(matches!(
        check_compatibility(&faster, &at20, SufficientBound::TheoremII),
        Verdict::Undetermined { .. }
    ));
    assert!(matches!(
        check_compatibility(&faster, &at20, SufficientBound::TightDisc),
        Verdict::Compatible {
            bound: SufficientBound::TightDisc,
            ..
        }
    ));
}

#[test]
fn incompatible_verdict_says_where() {
    // Speed peaks at t = 1 (s = 1): samples (0,0), (1,1), (2,1.5) with a fast middle.
    let law =
        Arc::new(SampledTiming::new(vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 1.5]).expect("valid"));
    let traj = Trajectory::new(line(1.5), law).expect("valid");
    let set = ReachableSet::new(Robot::table_i(), 10.0).expect("valid");
    match check_compatibility(&traj, &set, SufficientBound::TightDisc) {
        Verdict::Incompatible {
            peak,
            limit,
            excess,
        } => {
            assert!((peak.speed - limit - excess).abs() < 1e-15);
            let v = traj.timing().speed(peak.t);
            assert_eq!(v, peak.speed);
            assert!((traj.timing().arc_length(peak.t) - peak.s).abs() < 1e-12);
        }
        v => panic!("expected incompatible, got {v:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn sampled_law_is_monotone_and_interpolates((t, s) in samples()) {
        let law = SampledTiming::new(t.clone(), s.clone()).expect("valid samples");
        for (ti, si) in t.iter().zip(&s) {
            prop_assert!((law.arc_length(*ti) - si).abs() < 1e-12);
        }
        let n = 2000;
        let dt = law.duration() / n as f64;
        let mut prev = 0.0;
        let mut dense_max: f64 = 0.0;
        for k in 0..=n {
            let tk = k as f64 * dt;
            let sk = law.arc_length(tk);
            prop_assert!(sk >= prev - 1e-12, "s runs backwards at {tk}");
            prev = sk;
            dense_max = dense_max.max(law.speed(tk));
            // time_at inverts arc_length where the law moves.
            if law.speed(tk) > 1e-6 {
                prop_assert!((law.time_at(sk) - tk).abs() < 1e-8 * (1.0 + tk));
            }
        }
        // The exact peak is never below a dense sampling, and close to it.
        let peak = law.max_speed();
        prop_assert!(peak.speed >= dense_max - 1e-12);
        prop_assert!((law.speed(peak.t) - peak.speed).abs() < 1e-12);
        // Speed is the derivative of arc length.
        let h = 1e-6;
        for k in 1..20 {
            let tk = law.duration() * k as f64 / 20.0;
            let fd = (law.arc_length(tk + h) - law.arc_length(tk - h)) / (2.0 * h);
            prop_assert!((fd - law.speed(tk)).abs() < 1e-5 * (1.0 + fd.abs()));
        }
    }

    #[test]
    fn rescaling_keeps_the_geometry_and_hits_the_bound((t, s) in samples(),
            robot in common::robot(), um in common::wheel_limit(), tight in any::<bool>()) {
        let law = Arc::new(SampledTiming::new(t, s).expect("valid samples"));
        let path = line(law.total_arc_length());
        let traj = Trajectory::new(path, law).expect("covers the path");
        let set = ReachableSet::new(robot, um).expect("valid");
        let bound = if tight { SufficientBound::TightDisc } else { SufficientBound::TheoremII };
        let scaled = rescale_to_bound(&traj, &set, bound).expect("moving trajectory");
        let limit = set.bound(bound.into());
        prop_assert!(common::rel(scaled.timing().max_speed().speed, limit) < 1e-12);
        // The same path, visited in the same order: Sigma'(t) = Sigma(k t).
        let k = traj.timing().duration() / scaled.timing().duration();
        for j in 0..=50 {
            let tj = scaled.timing().duration() * j as f64 / 50.0;
            prop_assert!((scaled.position(tj) - traj.position(k * tj)).norm() < 1e-12);
        }
        prop_assert!((scaled.timing().total_arc_length() - traj.timing().total_arc_length()).abs() < 1e-12);
        // Rescaled to a sufficient bound, the trajectory is compatible by that bound.
        let v = check_compatibility(&scaled, &set, SufficientBound::TightDisc);
        prop_assert!(matches!(v, Verdict::Compatible { .. }) || !tight, "{v:?}");
    }
}
