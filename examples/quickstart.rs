//! Quick start: is a constant-speed trajectory compatible with the wheel-speed limit of the
//! paper's robot, and what global rescaling (eq. 15) would make it so?

use std::error::Error;
use std::sync::Arc;

use diffdrive_refine::{
    compatibility::{check_compatibility, rescale_to_bound, SufficientBound, Verdict},
    path::Spline,
    robot::{ReachableSet, Robot, SpeedBound},
    timing::Trajectory,
};

fn main() -> Result<(), Box<dyn Error>> {
    let robot = Robot::table_i();
    let path = Spline::new(&[
        [2.0, 1.0],
        [1.0, -0.5],
        [-1.0, 0.0],
        [-3.0, 2.0],
        [-7.4, 2.9],
    ])?;
    let trajectory = Trajectory::constant_speed(Arc::new(path), 0.35)?;
    for um in [20.0, 10.0] {
        let set = ReachableSet::new(robot, um)?;
        println!(
            "Um = {um}: Theorem II bound {:.5}, tight disc {:.5}, Theorem I bound {:.5} m/s",
            set.bound(SpeedBound::TheoremII),
            set.bound(SpeedBound::TightDisc),
            set.bound(SpeedBound::TheoremI)
        );
        match check_compatibility(&trajectory, &set, SufficientBound::TheoremII) {
            Verdict::Compatible { limit, .. } => println!("  compatible (0.35 < {limit:.5})"),
            Verdict::Incompatible { peak, excess, .. } => {
                println!(
                    "  incompatible: {excess:.5} m/s too fast at t = {:.2} s",
                    peak.t
                );
                let slower = rescale_to_bound(&trajectory, &set, SufficientBound::TightDisc)?;
                println!(
                    "  eq. (15) as a time scaling to the tight disc: {:.2} s instead of {:.2} s",
                    slower.timing().duration(),
                    trajectory.timing().duration()
                );
            }
            Verdict::Undetermined { .. } => println!("  undetermined: needs the heading profile"),
        }
    }
    Ok(())
}
