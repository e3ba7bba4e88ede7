//! Writes one time-optimal problem as JSON for `benches/toppra_compare.py`: the grid, the
//! wheel path q'(sigma) and q''(sigma) at the nodes (both wheels, for each direction the
//! controller may command there: two while the sign law chatters) and the tightened limits,
//! with our own duration and solve times (medians of repeated solves given the geometry:
//! everything from the wheel path on, the solve given the discretised problem, and the passes
//! alone), so that toppra can solve the same problem in the same run.
//!
//! `cargo run --release --example topp_problem -- N [PATH [START]]` with PATH `s-curve`
//! (3.4 m, 4 points, the boundary layer: the refine benches' problem; default) or
//! `points-1001` (12 m, 1001 points, the sign law) or `track-50m` (a 50 m noisy track
//! centre line through 1001 points, the sign law) and START `steady` (default),
//! `facing-along`, `facing-across` or `off-path` (0.3 m off, facing along).

use std::error::Error;
use std::sync::Arc;
use std::time::Instant;

#[path = "common/starts.rs"]
mod starts;

use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, Refiner},
    robot::Robot,
    steering::{SteeringSettings, Switching},
    timing::TimingLaw,
};

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(1000);
    let path_name = args.next().unwrap_or_else(|| "s-curve".into());
    let start_name = args.next().unwrap_or_else(|| "steady".into());
    let (path, switching): (Arc<dyn Path>, Switching) = match path_name.as_str() {
        "s-curve" => (
            Arc::new(Spline::new(&[
                [0.0, 0.0],
                [1.0, 0.5],
                [2.0, -0.2],
                [3.0, 0.4],
            ])?),
            Switching::BoundaryLayer(0.01),
        ),
        "points-1001" => (
            Arc::new(Spline::new(&starts::points_1001())?),
            Switching::Sign,
        ),
        "track-50m" => (
            Arc::new(Spline::new(&starts::track_50m())?),
            Switching::Sign,
        ),
        other => return Err(format!("path: unknown {other}").into()),
    };
    let start = starts::user_starts(path.as_ref())
        .into_iter()
        .find(|(name, _)| name.replace('_', "-") == start_name)
        .map(|(_, pose)| pose)
        .ok_or_else(|| format!("start: unknown {start_name}"))?;
    let steering = SteeringSettings {
        eta: 0.3,
        switching,
    };
    let robot = Robot::table_i();
    let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering)?;
    let limits = Limits::new(10.0).with_accel(40.0);
    // Medians of: everything from the geometry (Refiner::new + solve), the solve given the
    // discretised problem (both passes + dense report), and the passes alone.
    type Timed = (diffdrive_refine::refine::Refined, [f64; 3]);
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let timed = |grid: Grid, between_nodes: bool| -> Result<Timed, Box<dyn Error>> {
        let settings = RefineSettings {
            grid,
            between_nodes,
            ..RefineSettings::default()
        };
        let (mut all, mut solve, mut pass) = (vec![], vec![], vec![]);
        let mut refined = None;
        for _ in 0..15 {
            let t0 = Instant::now();
            let refiner = Refiner::new(&geo, limits, settings.clone())?;
            let t1 = Instant::now();
            let r = refiner.solve(Objective::TimeOptimal)?;
            all.push(t0.elapsed().as_secs_f64());
            solve.push(t1.elapsed().as_secs_f64());
            pass.push(r.report.solver.seconds);
            refined = Some(r);
        }
        let refined = refined.ok_or("no solve ran")?;
        Ok((refined, [median(all), median(solve), median(pass)]))
    };
    // Collocation at the nodes only: the discretisation toppra solves.
    let (refined, times) = timed(Grid::Uniform(n), false)?;
    let (guarded, guarded_times) = timed(Grid::Uniform(n), true)?;
    // As by default: the graded grid (same N) with the guard.
    let (default, default_times) = timed(Grid::Graded(n), true)?;
    // End to end as `refine` runs it: the closed loop and its heading profile too.
    let mut whole = vec![];
    for _ in 0..15 {
        let t0 = Instant::now();
        let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering)?;
        let settings = RefineSettings {
            grid: Grid::Graded(n),
            ..RefineSettings::default()
        };
        Refiner::new(&geo, limits, settings)?.solve(Objective::TimeOptimal)?;
        whole.push(t0.elapsed().as_secs_f64());
    }
    let sigma = refined.timing.nodes().to_vec();
    // Four columns: both wheels for both directions (the same twice where only one is
    // commanded), as our stages hold them.
    let (mut qp, mut qpp) = (vec![], vec![]);
    for &s in &sigma {
        let wp = geo.wheel_path(&geo.sample(s));
        let (a, b) = (wp.first, wp.second);
        qp.push([a[0].left, a[0].right, a[1].left, a[1].right]);
        qpp.push([b[0].left, b[0].right, b[1].left, b[1].right]);
    }
    let out = serde_json::json!({
        "n": n,
        "path": path_name,
        "start": start_name,
        "sigma": sigma,
        "qp": qp,
        "qpp": qpp,
        "wheel_speed": limits.wheel_speed * (1.0 - limits.margin),
        "wheel_accel": limits.wheel_accel.map(|a| a * (1.0 - limits.margin)),
        "ours": {
            "duration": refined.timing.duration(),
            "solve_seconds_median": times[0],
            "given_problem_seconds_median": times[1],
            "passes_seconds_median": times[2],
            "max_wheel_accel_dense": refined.report.max_wheel_accel,
            "what_is_timed": "solve_seconds: Refiner::new (wheel path at the nodes and 10x dense) + both passes + dense report, given the heading profile; given_problem_seconds: Refiner::solve alone; passes_seconds: the reachability passes alone",
        },
        "ours_between_nodes": {
            "duration": guarded.timing.duration(),
            "solve_seconds_median": guarded_times[0],
            "given_problem_seconds_median": guarded_times[1],
            "passes_seconds_median": guarded_times[2],
            "max_wheel_accel_dense": guarded.report.max_wheel_accel,
        },
        "ours_default": {
            "duration": default.timing.duration(),
            "solve_seconds_median": default_times[0],
            "given_problem_seconds_median": default_times[1],
            "passes_seconds_median": default_times[2],
            "max_wheel_accel_dense": default.report.max_wheel_accel,
            "end_to_end_seconds_median": median(whole),
        },
        "length": path.length(),
    });
    println!("{out}");
    Ok(())
}
