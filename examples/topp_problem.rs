//! Writes one time-optimal problem as JSON for `benches/toppra_compare.py`: the grid, the
//! wheel path q'(sigma) and q''(sigma) at the nodes and the tightened limits, with our own
//! duration and solve time (median of repeated solves given the geometry), so that toppra can
//! solve the same problem in the same run.
//!
//! `cargo run --release --example topp_problem -- N`

use std::error::Error;
use std::sync::Arc;
use std::time::Instant;

use diffdrive_refine::{
    ClosedLoopGeometry, Grid, Limits, Objective, Path, Pose, RefineSettings, Refiner, Robot,
    Spline, SteeringSettings, Switching, TimingLaw,
};

fn main() -> Result<(), Box<dyn Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(1000);
    // The S-curve of the refinement benches, started on the path in the steady heading.
    let path: Arc<dyn Path> = Arc::new(Spline::new(&[
        [0.0, 0.0],
        [1.0, 0.5],
        [2.0, -0.2],
        [3.0, 0.4],
    ])?);
    let f = path.frame(0.0);
    let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + std::f64::consts::PI)?;
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.01),
    };
    let robot = Robot::table_i();
    let geo = ClosedLoopGeometry::new(robot, path, start, steering)?;
    let limits = Limits::new(10.0).with_accel(40.0);
    let timed = |between_nodes: bool| -> Result<(diffdrive_refine::Refined, f64), Box<dyn Error>> {
        let settings = RefineSettings {
            grid: Grid::Uniform(n),
            between_nodes,
            ..RefineSettings::default()
        };
        let mut times = vec![];
        let mut refined = None;
        for _ in 0..15 {
            let t0 = Instant::now();
            let r = Refiner::new(&geo, limits, settings.clone())?.solve(Objective::TimeOptimal)?;
            times.push(t0.elapsed().as_secs_f64());
            refined = Some(r);
        }
        times.sort_by(f64::total_cmp);
        Ok((refined.ok_or("no solve ran")?, times[times.len() / 2]))
    };
    // Collocation at the nodes only: the discretisation toppra solves.
    let (refined, median) = timed(false)?;
    let (guarded, guarded_median) = timed(true)?;
    let sigma = refined.timing.nodes().to_vec();
    let (mut qp, mut qpp) = (vec![], vec![]);
    for &s in &sigma {
        let wp = geo.wheel_path(&geo.sample(s));
        qp.push([wp.first[0].left, wp.first[0].right]);
        qpp.push([wp.second[0].left, wp.second[0].right]);
    }
    let out = serde_json::json!({
        "n": n,
        "sigma": sigma,
        "qp": qp,
        "qpp": qpp,
        "wheel_speed": limits.wheel_speed * (1.0 - limits.margin),
        "wheel_accel": limits.wheel_accel.map(|a| a * (1.0 - limits.margin)),
        "ours": {
            "duration": refined.timing.duration(),
            "solve_seconds_median": median,
            "max_wheel_accel_dense": refined.report.max_wheel_accel,
            "what_is_timed": "Refiner::new (dense wheel path) + reachability passes + dense report, given the heading profile",
        },
        "ours_between_nodes": {
            "duration": guarded.timing.duration(),
            "solve_seconds_median": guarded_median,
            "max_wheel_accel_dense": guarded.report.max_wheel_accel,
        },
    });
    println!("{out}");
    Ok(())
}
