//! Reproduces the analytic claims of the paper (Table I, Theorems I and II). The Section V
//! simulations join when the controller lands.

use diffdrive_refine::{ReachableSet, Robot, SpeedBound};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = Robot::table_i();
    let sv = robot.singular_values();
    let at20 = ReachableSet::new(robot, 20.0)?;
    let at10 = ReachableSet::new(robot, 10.0)?;
    println!(
        "d = 2 L cos(phi)        {:.6} m (Table I: 0.0808)",
        robot.wheel_separation()
    );
    println!("sigma_max               {:.7} ", sv.max);
    println!("sigma_min               {:.7}", sv.min);
    println!(
        "Theorem II bound, Um=20 {:.5} m/s (paper: 0.356)",
        at20.bound(SpeedBound::TheoremII)
    );
    println!(
        "Theorem I bound, Um=10  {:.5} m/s (paper: 0.3465)",
        at10.bound(SpeedBound::TheoremI)
    );
    println!(
        "tight disc, Um=20       {:.5} m/s",
        at20.bound(SpeedBound::TightDisc)
    );
    Ok(())
}
