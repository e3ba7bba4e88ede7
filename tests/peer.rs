//! copp (the Rust TOPP crate, TOPP2-RA) as one more independent reference for the
//! time-optimal law: both given the same wheel path at our nodes, its duration is ours to its
//! discretisation difference (ours keeps the limits between the nodes too, so it is never
//! shorter by more than rounding), from the starts users have.

#[path = "common/peer.rs"]
mod peer;

#[path = "../examples/common/starts.rs"]
mod starts;

use std::sync::Arc;

use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, RefinedTiming, Refiner},
    robot::Robot,
    steering::SteeringSettings,
};

/// Both given the same wheel path at our nodes. At the nodes alone (plain collocation, as
/// copp solves it) the durations agree to the methods' difference (ours is the discretised
/// optimum, copp's reachability analysis near it). With the limits kept between the nodes
/// too, ours is never shorter, stays within the limits on the dense resampling, and where
/// it is longer than copp's by more than 1e-4, copp's law breaks a limit there.
#[test]
fn copp_agrees_with_the_time_optimal_law_on_the_same_wheel_path() {
    let paths: Vec<Arc<dyn Path>> = vec![
        Arc::new(Spline::new(&starts::points_1001()).expect("a path")),
        Arc::new(Spline::new(&starts::track_50m()).expect("a track")),
    ];
    let (um, am) = (10.0, 40.0);
    let limits = Limits {
        margin: 0.0,
        ..Limits::new(um).with_accel(am)
    };
    let mut longer = 0;
    for path in paths {
        for (name, start) in starts::user_starts(path.as_ref()) {
            let geo = ClosedLoopGeometry::new(
                Robot::table_i(),
                path.clone(),
                start,
                SteeringSettings::default(),
            )
            .expect("reaches the end");
            for (n, agree) in [(1000usize, 1e-3f64), (10_000, 1e-4)] {
                for between_nodes in [false, true] {
                    let settings = RefineSettings {
                        grid: Grid::Uniform(n),
                        period: 0.0,
                        between_nodes,
                        // Re-solved until the dense resampling shows no excess.
                        strict: between_nodes,
                        ..RefineSettings::default()
                    };
                    let refiner = Refiner::new(&geo, limits, settings).expect("valid");
                    let ours = refiner.solve(Objective::TimeOptimal).expect("a law");
                    let nodes = ours.timing.nodes().to_vec();
                    let (d1, d2) = peer::wheel_path(&geo, &nodes);
                    let robot = peer::robot(&nodes, &d1, &d2, um, am);
                    let (b, times, theirs) = peer::solve(&robot, &nodes);
                    let d = ours.report.duration;
                    let rel = (d - theirs) / theirs;
                    let case = format!(
                        "{name}, {:.0} m, N = {n}, between nodes {between_nodes}: ours {d} s, copp {theirs} s ({rel:e})",
                        path.length()
                    );
                    // The figures of the benchmark report (`-- --nocapture`).
                    eprintln!("{case}");
                    if !between_nodes {
                        assert!(rel.abs() <= agree, "{case}");
                        continue;
                    }
                    assert!(rel >= -agree, "{case}");
                    let (speed, accel) = refiner.measure(&ours.timing).expect("our grid");
                    assert!(
                        speed <= um * (1.0 + 1e-12) && accel <= am * (1.0 + 1e-12),
                        "{case}"
                    );
                    if rel > 1e-4 {
                        longer += 1;
                        let speeds: Vec<f64> = b.iter().map(|x| x.max(0.0).sqrt()).collect();
                        let law = RefinedTiming::from_nodes(nodes.clone(), &times, &speeds)
                            .expect("copp's law");
                        let (speed, accel) = refiner.measure(&law).expect("our grid");
                        let excess = (speed / um - 1.0).max(accel / am - 1.0);
                        eprintln!("  copp's excess on the dense resampling {excess:.3e}");
                        assert!(
                            excess > 1e-6,
                            "{case}: copp's law keeps the limits ({excess:e})"
                        );
                    }
                }
            }
        }
    }
    // The kinked track is where the limits between the nodes cost time.
    assert!(longer > 0);
}
