//! How the time-optimal duration converges with the grid: N = 1000 ... 200000 segments on the
//! refine benches' S-curve and on a 1001-point spline path from a steady and a facing-along
//! start, with the dense excess over the limits at each N, on uniform grids and on the
//! default graded ones. The converged optimum is estimated from the three finest uniform
//! grids (Richardson, with the observed order).
//!
//! `cargo run --release --example convergence`

use std::sync::Arc;

#[path = "common/starts.rs"]
mod starts;

use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, Refiner},
    robot::Robot,
    steering::{Pose, SteeringSettings, Switching},
};

fn main() -> Result<(), diffdrive_refine::Error> {
    let scurve: Arc<dyn Path> = Arc::new(Spline::new(&[
        [0.0, 0.0],
        [1.0, 0.5],
        [2.0, -0.2],
        [3.0, 0.4],
    ])?);
    let pts = starts::points_1001();
    let long: Arc<dyn Path> = Arc::new(Spline::new(&pts)?);
    let robot = Robot::table_i();
    let limits = Limits::new(10.0).with_accel(40.0);
    let cases = [
        (
            "S-curve, steady, layer",
            scurve.clone(),
            std::f64::consts::PI,
            Switching::BoundaryLayer(0.01),
        ),
        (
            "S-curve, facing along, layer",
            scurve.clone(),
            0.0,
            Switching::BoundaryLayer(0.01),
        ),
        (
            "S-curve, +0.2 rad, layer",
            scurve.clone(),
            0.2,
            Switching::BoundaryLayer(0.01),
        ),
        (
            "1001 points, steady, sign",
            long.clone(),
            std::f64::consts::PI,
            Switching::Sign,
        ),
        (
            "1001 points, facing along, sign",
            long,
            0.2,
            Switching::Sign,
        ),
    ];
    let grids = [1000usize, 3000, 10_000, 30_000, 100_000, 200_000];
    for (name, path, turn, switching) in cases {
        let f = path.frame(0.0);
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + turn)?;
        let steering = SteeringSettings {
            eta: 0.3,
            switching,
        };
        let geo = ClosedLoopGeometry::new(robot, path, start, steering)?;
        let solve = |grid: Grid| -> Result<_, diffdrive_refine::Error> {
            let settings = RefineSettings {
                grid,
                ..RefineSettings::default()
            };
            let t0 = std::time::Instant::now();
            let r = Refiner::new(&geo, limits, settings)?.solve(Objective::TimeOptimal)?;
            let seconds = t0.elapsed().as_secs_f64();
            let excess = r
                .report
                .speed_excess
                .max(r.report.accel_excess.unwrap_or(0.0));
            Ok((r.report.duration, excess, seconds, r.report.warnings.len()))
        };
        let mut rows = vec![];
        let mut graded = vec![];
        for &n in &grids {
            let (d, excess, seconds, warnings) = solve(Grid::Uniform(n))?;
            rows.push((n, d, excess, seconds, warnings));
            graded.push(solve(Grid::Graded(n))?);
        }
        let k = rows.len();
        let (d1, d2) = (rows[k - 2].1, rows[k - 1].1);
        let (d0, ratio) = (rows[k - 3].1, grids[k - 2] as f64 / grids[k - 3] as f64);
        // The observed order from the three finest grids, then the extrapolated limit.
        let order = ((d0 - d1) / (d1 - d2)).abs().ln() / ratio.ln().max(1e-12);
        let order = if order.is_finite() && order > 0.5 {
            order
        } else {
            1.0
        };
        let step = grids[k - 1] as f64 / grids[k - 2] as f64;
        let limit = d2 - (d1 - d2) / (step.powf(order) - 1.0);
        println!("{name}: converged about {limit:.9} s (observed order {order:.2})");
        for ((n, d, excess, seconds, warnings), g) in rows.into_iter().zip(graded) {
            println!(
                "  N = {n:>6}: uniform {d:.9} s, {:+.3e} against it, dense excess {excess:.2e} ({seconds:.3} s, {warnings} warnings)",
                d / limit - 1.0
            );
            println!(
                "            graded  {:.9} s, {:+.3e} against it, dense excess {:.2e} ({:.3} s, {} warnings)",
                g.0,
                g.0 / limit - 1.0,
                g.1,
                g.2,
                g.3
            );
        }
    }
    Ok(())
}
