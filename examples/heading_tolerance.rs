//! What the heading profile's integration tolerance changes: for a 1001-point spline path
//! (12 m) from the starts users have, each tolerance's heading, wheel path and time-optimal
//! law against a reference integrated at 1e-11, and the closed loop following the law. The
//! laws are solved on one uniform grid, so that they share their nodes (the default graded
//! grid follows the geometry's integration nodes and so moves with the tolerance, within its
//! discretisation error).
//!
//! `cargo run --release --example heading_tolerance` prints one row per start, switching law
//! and tolerance. Times are in the criterion bench (`cargo bench --bench refine --
//! starts/.*heading`), not here.

use std::sync::Arc;

#[path = "common/starts.rs"]
mod starts;

use diffdrive_refine::{
    controller::PathFollower,
    geometry::{ClosedLoopGeometry, GeometryOptions},
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, Refiner},
    robot::Robot,
    sim::{simulate, SimSettings},
    steering::{Pose, SteeringSettings, Switching},
};

fn main() -> Result<(), diffdrive_refine::Error> {
    let uniform = RefineSettings {
        grid: Grid::Uniform(1000),
        ..RefineSettings::default()
    };
    let path: Arc<dyn Path> = Arc::new(Spline::new(&starts::points_1001())?);
    let starts: Vec<(&str, Pose)> = starts::user_starts(path.as_ref())
        .into_iter()
        .filter(|(name, _)| *name != "facing_across")
        .collect();
    let robot = Robot::table_i();
    let limits = Limits::new(10.0).with_accel(40.0);
    println!(
        "{:<13} {:<15} {:>9} {:>7} {:>13} {:>15} {:>15} {:>10}",
        "start",
        "switching",
        "tolerance",
        "steps",
        "max |dbeta|",
        "max wheel rate",
        "law duration",
        "min gamma"
    );
    for (name, start) in starts {
        for switching in [Switching::Sign, Switching::BoundaryLayer(0.01)] {
            let steering = SteeringSettings {
                eta: 0.3,
                switching,
            };
            let geo = |tolerance: f64| {
                let options = GeometryOptions {
                    tolerance,
                    ..GeometryOptions::default()
                };
                ClosedLoopGeometry::compute(robot, path.clone(), start, steering, options)
            };
            let reference = geo(1e-11)?;
            let ref_law =
                Refiner::new(&reference, limits, uniform.clone())?.solve(Objective::TimeOptimal)?;
            for tolerance in [1e-6, 1e-7, 1e-8] {
                let g = geo(tolerance)?;
                // Compared at every millimetre of travel, relative to the reference.
                let (d_beta, d_rate) = starts::profile_gaps(&g, &reference);
                let law =
                    Refiner::new(&g, limits, uniform.clone())?.solve(Objective::TimeOptimal)?;
                let d_duration = law.report.duration / ref_law.report.duration - 1.0;
                let mut follower =
                    PathFollower::new(robot, path.clone(), steering, law.speed_law(), Some(10.0))?;
                let (log, _) = simulate(&mut follower, start, &SimSettings::default())?;
                let min_gamma = log.summary.min_gamma;
                println!(
                    "{name:<13} {:<15} {tolerance:>9.0e} {:>7} {d_beta:>13.2e} {d_rate:>15.2e} {d_duration:>15.2e} {min_gamma:>10.6}",
                    format!("{switching:?}"),
                    g.node_count()
                );
            }
        }
    }
    Ok(())
}
