//! Re-timing in closed loop: Section V's robot 1 on its carrying path with the time-optimal
//! law at Um = 20 rad/s, Am = 40 rad/s^2; at 10 s the battery sags (Um drops to 10), at 14 s
//! an operator holds the robot for 2 s, at 20 s it is pushed 5 cm sideways. Each event
//! re-times the rest of the law; the run is compared with the online gamma alone (which
//! cannot hold or splice: only the limit drop).
//!
//! `cargo run --release --example retime`

use diffdrive_refine::front::paper::{section_v_plan, SectionVPair};
use diffdrive_refine::prelude::*;
use diffdrive_refine::sim::{simulate_events, Event, EventSettings};

fn main() -> Result<()> {
    let plan = section_v_plan()?;
    let steering = SteeringSettings::default();
    let pair = SectionVPair::new(&plan, steering)?;
    let (geo, path, start) = (&pair.geometries[0], pair.paths[0].clone(), pair.starts[0]);
    let limits = Limits::new(20.0).with_accel(40.0);
    let refiner = Refiner::new(geo, limits, RefineSettings::default())?;
    let events = [
        Event::Limits {
            time: 10.0,
            wheel_speed: 10.0,
            wheel_accel: None,
        },
        Event::Stop {
            time: 14.0,
            at: None,
            wait: Some(2.0),
        },
        Event::Push {
            time: 20.0,
            dx: 0.0,
            dy: 0.05,
            robot: 0,
        },
    ];
    println!("re-time log (robot 1 of Section V, N = 1000):");
    println!(
        "{:>8} {:>6} {:>9} {:>8} {:>10} {:>10}  what",
        "t (s)", "event", "travel", "speed", "cost (us)", "law (s)"
    );
    for (retime, events) in [(true, &events[..]), (false, &events[..1])] {
        let mut retimer = Retimer::new(&refiner)?;
        let law = retimer.original().speed_law();
        let mut follower =
            PathFollower::new(Robot::table_i(), path.clone(), steering, law, Some(20.0))?;
        let settings = EventSettings {
            retime,
            ..EventSettings::default()
        };
        let run = simulate_events(
            &mut retimer,
            &mut follower,
            start,
            events,
            &settings,
            |_| {},
        )?;
        if retime {
            for r in &run.retimes {
                let what = match (r.spliced, r.stop, r.limits_from, r.overspeed) {
                    (Some(s), ..) => format!(
                        "splice: {} nodes, rejoins at {:.3} m",
                        s.nodes,
                        s.rejoin.unwrap_or(f64::NAN)
                    ),
                    (_, Some(s), ..) => {
                        format!("stop asked at {:.3} m, at {:.3} m", s.requested, s.at)
                    }
                    (_, _, Some(p), _) => format!(
                        "new limits asked from {:.3} m, from {:.3} m",
                        p.requested, p.at
                    ),
                    (_, _, _, Some(p)) => format!("too fast: braking until {:.3} m", p.at),
                    _ if r.event.is_none() => "start from rest".to_string(),
                    _ => String::new(),
                };
                let event = r.event.map_or("-".to_string(), |e| e.to_string());
                println!(
                    "{:>8.3} {:>6} {:>9.4} {:>8.4} {:>10.1} {:>10.3}  {what}",
                    r.t,
                    event,
                    r.state.travel,
                    r.state.speed,
                    1e6 * r.seconds,
                    r.duration
                );
            }
        }
        println!(
            "{}: {:?}, {:.3} s, smallest gamma {:.4}, largest wheel speed {:.3} rad/s",
            if retime {
                "re-timed (drop, hold, push)"
            } else {
                "online gamma only (drop)"
            },
            run.reason,
            run.summary.duration,
            run.summary.min_gamma,
            run.summary.max_wheel_speed
        );
    }
    Ok(())
}
