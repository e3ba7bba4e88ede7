//! A delayed robot rejoining its schedule: Section V's robot 1 on its carrying path at
//! Um = 20 rad/s, Am = 40 rad/s^2, keeping a schedule at 0.6 of the time-optimal law's mean
//! speed. At a third of the way an operator holds it for 2 s. Re-timed to the minimal warp of
//! the schedule ([`Goal::Schedule`]) it catches up as fast as the limits allow and then keeps
//! to it; re-timed to the time-optimal law it runs ahead. Prints each run's arrival and how
//! far behind (or ahead of) the schedule it is along the path; draws that against the
//! travelled distance, with the speeds, into `target/rejoin_schedule/`.
//!
//! `cargo run --release --example rejoin_schedule`

use std::error::Error;
use std::sync::Arc;

use diffdrive_refine::front::paper::{section_v_plan, SectionVPair};
use diffdrive_refine::front::plot::{svg, Panel};
use diffdrive_refine::prelude::*;
use diffdrive_refine::retime::Goal;
use diffdrive_refine::sim::{simulate_events, Event, EventSettings};
use diffdrive_refine::timing::ConstantSpeed;

fn main() -> Result<(), Box<dyn Error>> {
    let plan = section_v_plan()?;
    let steering = SteeringSettings::default();
    let pair = SectionVPair::new(&plan, steering)?;
    let (geo, path, start) = (&pair.geometries[0], pair.paths[0].clone(), pair.starts[0]);
    let limits = Limits::new(20.0).with_accel(40.0);
    let refiner = Refiner::new(geo, limits, RefineSettings::default())?;
    let fastest = refiner.solve(Objective::TimeOptimal)?;
    let length = path.length();
    let speed = 0.6 * length / fastest.report.duration;
    let schedule: Arc<dyn TimingLaw> = Arc::new(ConstantSpeed::new(speed, length)?);
    println!(
        "schedule: {speed:.4} m/s over {length:.3} m, {:.3} s; the time-optimal law takes {:.3} s",
        schedule.duration(),
        fastest.report.duration
    );
    let mut lateness = vec![];
    let mut speeds = vec![];
    for (name, goal) in [
        ("minimal warp", Goal::Schedule(schedule.clone())),
        ("time-optimal", Goal::Fastest),
    ] {
        let mut retimer = Retimer::with_goal(&refiner, goal)?;
        let planned = retimer.original().report.duration;
        let hold = [Event::Stop {
            time: planned / 3.0,
            at: None,
            wait: Some(2.0),
        }];
        let mut follower = PathFollower::new(
            Robot::table_i(),
            path.clone(),
            steering,
            retimer.original().speed_law(),
            Some(20.0),
        )?;
        let mut late = vec![];
        let mut fast = vec![];
        let mut tick = 0usize;
        let samples = geo.clone();
        let run = simulate_events(
            &mut retimer,
            &mut follower,
            start,
            &hold,
            &EventSettings::default(),
            |r| {
                tick += 1;
                if tick.is_multiple_of(20) {
                    let s = samples.sample(r.travel).s;
                    late.push((r.travel, r.t - schedule.time_at(s)));
                    fast.push((r.travel, r.command.speed));
                }
            },
        )?;
        // Caught up, before the end (where the schedule arrives at full speed and the robot
        // must stop).
        let travel = geo.travel();
        let kept = late
            .iter()
            .filter(|(x, _)| (0.6 * travel..0.9 * travel).contains(x))
            .fold(0.0f64, |m, (_, d)| m.max(d.abs()));
        println!(
            "{name:>13}: planned {planned:.3} s, arrived at {:.3} s ({}), gamma >= {}, re-times {} ({:.0} us the slowest), off the schedule by at most {:.4} s from 60 % to 90 % of the way",
            run.summary.duration,
            if run.summary.arrived { "arrived" } else { "did not arrive" },
            run.summary.min_gamma,
            run.retimes.len(),
            1e6 * run.retimes.iter().map(|r| r.seconds).fold(0.0, f64::max),
            kept,
        );
        lateness.push((name, late));
        speeds.push((name, fast));
    }
    let dir = std::path::Path::new("target/rejoin_schedule");
    std::fs::create_dir_all(dir)?;
    let mut late_panel = Panel::new(
        "held 2 s at a third of the way: behind the schedule",
        "travelled distance (m)",
        "time behind the schedule (s)",
    )
    .series("schedule", vec![(0.0, 0.0), (geo.travel(), 0.0)]);
    for (name, points) in lateness {
        late_panel = late_panel.series(name, points);
    }
    let mut speed_panel = Panel::new("speed", "travelled distance (m)", "speed (m/s)")
        .series("schedule", vec![(0.0, speed), (geo.travel(), speed)]);
    for (name, points) in speeds {
        speed_panel = speed_panel.series(name, points);
    }
    let file = dir.join("rejoin.svg");
    std::fs::write(&file, svg(&[late_panel, speed_panel], (1000, 900))?)?;
    println!("figure: {}", file.display());
    Ok(())
}
