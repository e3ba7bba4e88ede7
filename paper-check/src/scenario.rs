//! The Section V load-carrying scenario and its measurements.

use std::sync::Arc;

use diffdrive_refine::front::paper::{
    section_v_plan, section_v_plans, section_v_start, SECTION_V_END_CENTRE,
};
use diffdrive_refine::{
    carry::{max_rod_error, plan_paths, TwoRotationPlan},
    controller::{Command, PathFollower},
    error::Result,
    robot::Robot,
    sim::{shared_gamma, simulate_fleet, SimLog, SimSettings, StopReason},
    steering::{Pose, SteeringSettings, Switching},
    timing::{SpeedLaw, SpeedSource},
};
use nalgebra::Vector2;

/// Speed, controller and control period of the Section V runs.
pub const SPEED: f64 = 0.35;
pub const ETA: f64 = 0.3;
pub const EPS: f64 = 0.01;
pub const PERIOD: f64 = 1e-3;

pub fn v(p: [f64; 2]) -> Vector2<f64> {
    Vector2::new(p[0], p[1])
}

/// Both switch-point solutions, and the index of the one used (the library's
/// `section_v_plan`: the smaller total rotation).
pub fn plans() -> Result<([TwoRotationPlan; 2], usize)> {
    let plans = section_v_plans()?;
    let used = section_v_plan()?;
    Ok((plans, if plans[0] == used { 0 } else { 1 }))
}

/// One run of the scenario.
pub struct Run {
    pub logs: Vec<SimLog>,
    /// Whether both robots arrived before the time limit.
    pub arrived: bool,
    /// Largest wheel speed of the command before the gamma of eq. (18) scales it: what the
    /// law asks of the wheels (the applied command is clamped to the limit).
    pub max_unscaled: f64,
    pub min_gamma: f64,
    pub max_rod_error: f64,
    pub centre_error: f64,
    pub duration: f64,
    /// Sum over both robots of |u(k+1) - u(k)| (both wheels): the chattering.
    pub chattering: f64,
    /// The chattering a sign law sliding at the steady heading would make: the sum over ticks
    /// of 4 gamma v sin(eta) / (r tan(phi)).
    pub chattering_theory: f64,
    /// Largest |G| after the first 5 s.
    pub tracking_error: f64,
    /// Time between the two robots' projections reaching their switch points (s): how long
    /// one waits for the other there.
    pub switch_wait: f64,
}

/// The paper's scenario: each robot follows its speed law by arc length with the gamma of
/// eq. (18) (its own, or the smallest of the two when `shared`), at control period `period`.
pub fn run(
    plan: &TwoRotationPlan,
    um: f64,
    switching: Switching,
    shared: bool,
    period: f64,
) -> Result<Run> {
    let robot = Robot::table_i();
    let paths = plan_paths(plan)?;
    let laws = plan.speed_laws(SPEED)?;
    let steering = SteeringSettings {
        eta: ETA,
        switching,
    };
    let mut followers = vec![];
    for i in 0..2 {
        let law = SpeedLaw::new(Arc::new(laws[i].clone()), SpeedSource::PathArcLength);
        followers.push(PathFollower::new(
            robot,
            paths[i].clone(),
            steering,
            law,
            Some(um),
        )?);
    }
    let start = section_v_start();
    let starts = [
        Pose::new(start.first.x, start.first.y, 0.0)?,
        Pose::new(start.second.x, start.second.y, std::f64::consts::FRAC_PI_2)?,
    ];
    let settings = SimSettings {
        period,
        ..SimSettings::default()
    };
    let (logs, reason) =
        simulate_fleet(&mut followers, &starts, &settings, |c: &mut [Command]| {
            if shared {
                shared_gamma(c)
            }
        })?;
    Ok(measure(plan, logs, reason))
}

/// The measurements of a run.
fn measure(plan: &TwoRotationPlan, logs: Vec<SimLog>, reason: StopReason) -> Run {
    let all = || logs.iter().flat_map(|l| l.records.iter());
    let max_unscaled = all()
        .map(|r| r.command.unscaled.max_abs())
        .fold(0.0, f64::max);
    // Each robot at its switch point: its path arc length after the first rotation.
    let first = plan.rotations[0].angle.abs();
    let at_switch = |i: usize| {
        let s = plan.arc_length_at_angle(i, first).0;
        logs[i]
            .records
            .iter()
            .find(|r| r.command.s >= s)
            .map_or(f64::NAN, |r| r.t)
    };
    let switch_wait = (at_switch(0) - at_switch(1)).abs();
    let min_gamma = all().map(|r| r.command.gamma).fold(1.0, f64::min);
    let max_rod_error = max_rod_error(&logs[0], &logs[1], 1.0);
    let centre = 0.5 * (logs[0].final_pose.position() + logs[1].final_pose.position());
    let duration = logs.iter().filter_map(|l| l.arrival).fold(0.0, f64::max);
    let chattering = logs
        .iter()
        .map(|l| {
            l.records
                .windows(2)
                .map(|w| {
                    (w[1].command.u.left - w[0].command.u.left).abs()
                        + (w[1].command.u.right - w[0].command.u.right).abs()
                })
                .sum::<f64>()
        })
        .sum();
    // Sliding with the sign law, the direction flips between theta_t +- eta every tick at the
    // steady heading theta_t + pi: each wheel jumps by 2 v sin(eta) / (r tan(phi)).
    let robot = Robot::table_i();
    let jump = 4.0 * ETA.sin() / (robot.wheel_radius() * robot.phi().tan());
    let chattering_theory = logs
        .iter()
        .map(|l| {
            l.records
                .iter()
                .skip(1)
                .map(|r| jump * r.command.gamma * r.command.speed)
                .sum::<f64>()
        })
        .sum();
    let tracking_error = all()
        .filter(|r| r.t >= 5.0)
        .map(|r| r.command.offset.abs())
        .fold(0.0, f64::max);
    Run {
        max_unscaled,
        switch_wait,
        min_gamma,
        max_rod_error,
        centre_error: (centre - v(SECTION_V_END_CENTRE)).norm(),
        duration,
        chattering,
        chattering_theory,
        tracking_error,
        arrived: reason == StopReason::Arrived,
        logs,
    }
}

/// Section V with one refined law shared by both robots (beyond the paper): the common
/// parameter is the angle turned about the current pole; `am` limits the wheel accelerations
/// too (the law then stops at the switch, where the paths turn).
pub fn run_shared_warp(plan: &TwoRotationPlan, um: f64, am: Option<f64>) -> Result<Run> {
    use diffdrive_refine::front::paper::SectionVPair;
    use diffdrive_refine::refine::{shared_time_optimal, Limits};
    let steering = SteeringSettings {
        eta: ETA,
        switching: Switching::Sign,
    };
    let pair = SectionVPair::new(plan, steering)?;
    let (paths, starts) = (&pair.paths, pair.starts);
    let limits = Limits {
        wheel_accel: am,
        ..Limits::new(um)
    };
    let settings = SectionVPair::shared_settings();
    let shared = shared_time_optimal(&pair.members(), plan.total_angle(), limits, settings)?;
    let mut followers = by_travel(paths, &shared.members, steering, um)?;
    let settings = SimSettings {
        period: PERIOD,
        ..SimSettings::default()
    };
    let (logs, reason) =
        simulate_fleet(&mut followers, &starts, &settings, |_: &mut [Command]| {})?;
    Ok(measure(plan, logs, reason))
}

/// Followers of `paths` by distance travelled on the member laws `laws`, gamma scaling to `um`.
fn by_travel(
    paths: &[Arc<dyn diffdrive_refine::path::Path>],
    laws: &[Arc<diffdrive_refine::refine::RefinedTiming>],
    steering: SteeringSettings,
    um: f64,
) -> Result<Vec<PathFollower>> {
    paths
        .iter()
        .zip(laws)
        .map(|(path, law)| {
            let law = SpeedLaw::new(law.clone(), SpeedSource::Travel);
            PathFollower::new(Robot::table_i(), path.clone(), steering, law, Some(um))
        })
        .collect()
}

/// Section V with the shared warp at `um`, `am` and the wheel-speed limit dropping to
/// `dropped` at time `at` (beyond the paper): the common law re-timed for both robots at once
/// when `retime`, else only the robots' shared gamma scaling to the new limit.
pub fn run_limit_drop(
    plan: &TwoRotationPlan,
    (um, am): (f64, f64),
    (at, dropped): (f64, f64),
    retime: bool,
) -> Result<(Run, Vec<diffdrive_refine::sim::RetimeRecord>)> {
    use diffdrive_refine::front::paper::SectionVPair;
    use diffdrive_refine::{
        refine::Limits,
        retime::SharedRetimer,
        sim::{simulate_fleet_events, Event, EventSettings, SimSummary},
    };
    let steering = SteeringSettings {
        eta: ETA,
        switching: Switching::Sign,
    };
    let pair = SectionVPair::new(plan, steering)?;
    let (paths, starts) = (&pair.paths, pair.starts);
    let members = pair.members();
    let settings = SectionVPair::shared_settings();
    let limits = Limits::new(um).with_accel(am);
    let mut retimer = SharedRetimer::new(&members, plan.total_angle(), limits, settings)?;
    let mut followers = by_travel(paths, &retimer.original().members, steering, um)?;
    let events = [Event::Limits {
        time: at,
        wheel_speed: dropped,
        wheel_accel: None,
    }];
    let sim = SimSettings {
        period: PERIOD,
        ..SimSettings::default()
    };
    let mut records = vec![vec![], vec![]];
    let run = simulate_fleet_events(
        &mut retimer,
        &mut followers,
        &starts,
        &events,
        &EventSettings {
            sim,
            retime,
            ..EventSettings::default()
        },
        |i, r| records[i].push(*r),
    )?;
    let logs = records
        .into_iter()
        .zip(&run.summaries)
        .map(|(records, summary): (Vec<_>, &SimSummary)| SimLog {
            final_pose: records
                .last()
                .map_or(starts[0], |r: &diffdrive_refine::sim::Record| r.pose),
            arrival: summary.arrived.then_some(summary.duration),
            summary: *summary,
            records,
        })
        .collect();
    Ok((measure(plan, logs, run.reason), run.retimes))
}
