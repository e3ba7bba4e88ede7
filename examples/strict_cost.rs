//! What `strict` costs: the time-optimal law on the 1001-point path from the starts users
//! have, at N = 1000 and 10000 (the default graded grid), margin 0, solved without and with
//! `strict` (medians of 21
//! solves given the discretised problem), with the solves strict ran, its final excess and
//! what it cost in duration.
//!
//! `cargo run --release --example strict_cost`

use std::error::Error;
use std::sync::Arc;
use std::time::Instant;

#[path = "common/starts.rs"]
mod starts;

use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, Refined, Refiner},
    robot::Robot,
    steering::{SteeringSettings, Switching},
};

/// Median solve time (s) and the last result.
fn timed(refiner: &Refiner<'_>) -> Result<(f64, Refined), Box<dyn Error>> {
    let mut times = vec![];
    let mut last = None;
    for _ in 0..21 {
        let t = Instant::now();
        let r = refiner.solve(Objective::TimeOptimal)?;
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[times.len() / 2], last.ok_or("no solve")?))
}

fn main() -> Result<(), Box<dyn Error>> {
    let path: Arc<dyn Path> = Arc::new(Spline::new(&starts::points_1001())?);
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::Sign,
    };
    let limits = Limits {
        margin: 0.0,
        ..Limits::new(10.0).with_accel(40.0)
    };
    println!(
        "start          N      plain        strict  solves  excess after    ratio  duration +"
    );
    for (name, start) in starts::user_starts(path.as_ref()) {
        let geo = ClosedLoopGeometry::new(Robot::table_i(), path.clone(), start, steering)?;
        for n in [1000usize, 10_000] {
            let mut runs = vec![];
            for strict in [false, true] {
                let settings = RefineSettings {
                    grid: Grid::Graded(n),
                    strict,
                    ..RefineSettings::default()
                };
                runs.push(timed(&Refiner::new(&geo, limits, settings)?)?);
            }
            let ((plain, p), (tight, s)) = (&runs[0], &runs[1]);
            println!(
                "{name:<14} {n:>5} {:>8.3} ms {:>8.3} ms {:>7} {:>13.1e} {:>8.2} {:>10.1e}",
                plain * 1e3,
                tight * 1e3,
                s.report.rounds,
                s.report.accel_excess.unwrap_or(0.0),
                tight / plain,
                s.report.duration / p.report.duration - 1.0
            );
        }
    }
    Ok(())
}
