//! Scenarios: what happens to a robot while it runs (its wheel limits change, an operator
//! asks for a stop or a hold, a speed zone appears), and a simulation that re-times the rest
//! of its law at each event ([`simulate_events`]).
//!
//! Each event has a time. At the first control tick at or after it the event joins the
//! changes in force (by travelled distance, from where the robot is then: see
//! [`Changes`]), and the [`Retimer`] gives the time-optimal law for the rest of the path
//! from the robot's travelled distance and speed, which the follower takes before that
//! tick's command. The law starts at the robot's state, so the commanded wheel speeds go on
//! without a jump; the re-timed law meets the new limits, so $\gamma$ stays 1. A stop ends
//! the law at rest; with a `wait` the robot stands for that long and a re-time from rest
//! takes it on (a hold is a stop at once with a wait).
//!
//! With `retime` off ([`EventSettings`]) only limit changes are allowed, and they change only
//! the limit the follower's $\gamma$ of eq. (18) scales to: the baseline the re-timer is
//! compared with.
//!
//! # Files
//! `simulate --events EVENTS.json` reads a list of events:
//! ```json
//! [
//!   {"kind": "limits", "time": 10.0, "wheel_speed": 10.0},
//!   {"kind": "zone", "time": 2.0, "from": 5.0, "to": 6.0, "speed": 0.2},
//!   {"kind": "stop", "time": 4.0, "at": 7.5, "wait": 2.0},
//!   {"kind": "stop", "time": 12.0, "wait": 1.0}
//! ]
//! ```
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use diffdrive_refine::*;
//! use nalgebra::Vector2;
//! let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.0))?);
//! // Placed on the path across it (facing exactly along is the unstable equilibrium of the
//! // heading, from which no offline law is robust: see the refine module).
//! let start = Pose::new(0.0, 0.0, 1.0)?;
//! let steering = SteeringSettings::default();
//! let geo = ClosedLoopGeometry::new(Robot::table_i(), path.clone(), start, steering)?;
//! let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), RefineSettings::default())?;
//! let mut retimer = Retimer::new(&refiner)?;
//! let mut follower = PathFollower::new(Robot::table_i(), path, steering,
//!                                      retimer.original().speed_law(), Some(10.0))?;
//! // At 1 s the wheel-speed limit drops to 6 rad/s; at 2 s an operator holds the robot 0.5 s.
//! let events = [
//!     Event::Limits { time: 1.0, wheel_speed: 6.0, wheel_accel: None },
//!     Event::Stop { time: 2.0, at: None, wait: Some(0.5) },
//! ];
//! let run = simulate_events(&mut retimer, &mut follower, start, &events,
//!                           &EventSettings::default(), |_| {})?;
//! assert_eq!(run.reason, StopReason::Arrived);
//! assert_eq!(run.summary.min_gamma, 1.0);
//! assert_eq!(run.retimes.len(), 3); // the drop, the stop, the start from rest
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::controller::{Command, PathFollower};
use crate::error::{finite, scale, Error, Result};
use crate::refine::{
    Changes, LimitChange, Placement, RetimeState, Retimer, SolveStatus, SpeedZone,
};
use crate::robot::WheelSpeeds;
use crate::simulation::{hold, Record, SimSettings, SimSummary, StopReason};
use crate::steering::Pose;
use crate::timing::{SpeedLaw, SpeedSource};

/// Most events one scenario may hold.
pub const MAX_EVENTS: usize = 10_000;

/// Something that happens at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Event {
    /// New wheel limits from where the robot is on.
    Limits {
        /// When (s).
        time: f64,
        /// $U_m$ (rad/s).
        wheel_speed: f64,
        /// $A_m$ (rad/s^2); absent keeps the one in force.
        #[serde(default)]
        wheel_accel: Option<f64>,
    },
    /// A largest CoM speed over a range of travelled distance (from where the robot is, if
    /// the range starts behind it).
    Zone {
        /// When (s).
        time: f64,
        /// Start of the zone (travelled distance, m).
        from: f64,
        /// End of the zone (m).
        to: f64,
        /// Largest speed (m/s).
        speed: f64,
    },
    /// Come to rest at or before travelled distance `at` (as soon as the acceleration limit
    /// allows, when absent or behind the robot), then stand for `wait` seconds and go on (for
    /// good, when absent).
    Stop {
        /// When (s).
        time: f64,
        /// Where (travelled distance, m).
        #[serde(default)]
        at: Option<f64>,
        /// How long to stand (s).
        #[serde(default)]
        wait: Option<f64>,
    },
}

impl Event {
    /// When the event happens (s).
    pub fn time(&self) -> f64 {
        match *self {
            Event::Limits { time, .. } | Event::Zone { time, .. } | Event::Stop { time, .. } => {
                time
            }
        }
    }
}

/// How a scenario runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSettings {
    /// The simulation's settings.
    pub sim: SimSettings,
    /// Re-time at each event (default); without, limit changes only move the limit the
    /// follower's $\gamma$ scales to.
    pub retime: bool,
}

impl Default for EventSettings {
    fn default() -> Self {
        EventSettings {
            sim: SimSettings::default(),
            retime: true,
        }
    }
}

/// One re-time of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RetimeRecord {
    /// Simulation time (s).
    pub t: f64,
    /// What caused it: the index of the event as given (the last of those at this tick), or
    /// `None` for the start from rest after a wait.
    pub event: Option<usize>,
    /// The state it re-timed from.
    pub state: RetimeState,
    /// Wall-clock time of the re-time (s), as measured around [`Retimer::retime`].
    pub seconds: f64,
    /// The new law's duration from then (s).
    pub duration: f64,
    /// The law's stop, if one was asked.
    pub stop: Option<Placement>,
    /// Where the new limits and zones start, when the robot could not meet them where asked.
    pub limits_from: Option<Placement>,
    /// The wheel limits in force after it, margin not applied (rad/s, rad/s^2), and from
    /// which travelled distance.
    pub limits: (f64, f64, f64),
    /// The pass's status.
    pub status: SolveStatus,
}

/// What a scenario achieved.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRun {
    /// As for any run; `duration` includes the waits.
    pub summary: SimSummary,
    /// Why it ended.
    pub reason: StopReason,
    /// Every re-time, in order.
    pub retimes: Vec<RetimeRecord>,
}

/// Checks that `events` are finite and within their ranges (in any order: a scenario takes
/// them in time order, those at one time in the order given).
///
/// # Errors
/// [`Error::OutOfRange`] for more than [`MAX_EVENTS`]; [`Error::NotFinite`],
/// [`Error::NotPositive`], [`Error::OutOfRange`] and [`Error::NotIncreasing`] (a zone that
/// ends before it starts) naming the field.
pub fn validate_events(events: &[Event]) -> Result<()> {
    if events.len() > MAX_EVENTS {
        return Err(Error::OutOfRange {
            field: "events",
            range: "at most 10000 events",
            value: events.len() as f64,
            note: "",
        });
    }
    for (i, e) in events.iter().enumerate() {
        let t = finite("events.time", e.time())?;
        if t < 0.0 {
            return Err(Error::OutOfRange {
                field: "events.time",
                range: "[0, inf)",
                value: t,
                note: "",
            });
        }
        match *e {
            Event::Limits {
                wheel_speed,
                wheel_accel,
                ..
            } => {
                scale("events.wheel_speed", wheel_speed)?;
                if let Some(a) = wheel_accel {
                    scale("events.wheel_accel", a)?;
                }
            }
            Event::Zone {
                from, to, speed, ..
            } => {
                finite("events.from", from)?;
                finite("events.to", to)?;
                scale("events.speed", speed)?;
                if !(to > from) {
                    return Err(Error::NotIncreasing {
                        field: "events.to",
                        index: i,
                        previous: from,
                        value: to,
                    });
                }
            }
            Event::Stop { at, wait, .. } => {
                if let Some(a) = at {
                    finite("events.at", a)?;
                }
                if let Some(w) = wait {
                    let w = finite("events.wait", w)?;
                    if w < 0.0 {
                        return Err(Error::OutOfRange {
                            field: "events.wait",
                            range: "[0, inf)",
                            value: w,
                            note: "",
                        });
                    }
                }
            }
        }
    }
    Ok(())
}

/// A stop in force: where, and how long to stand there.
#[derive(Debug, Clone, Copy)]
struct StopRequest {
    at: f64,
    wait: Option<f64>,
}

/// Runs `follower` from `start` through `events`, re-timing its law with `retimer` at each
/// (see the module docs), handing each tick's record to `sink`.
///
/// The follower starts with the re-timer's original law by distance travelled, and its
/// $\gamma$ scales to the wheel-speed limit in force (the new limit from where the re-timed
/// law meets it).
///
/// # Errors
/// Invalid events or settings; with `retime` off, a zone or a stop; the re-timer's errors
/// (a robot pushed faster than it can slow down for the limits ahead).
pub fn simulate_events<S: FnMut(&Record)>(
    retimer: &mut Retimer<'_>,
    follower: &mut PathFollower,
    start: Pose,
    events: &[Event],
    settings: &EventSettings,
    mut sink: S,
) -> Result<EventRun> {
    let sim = &settings.sim;
    sim.validate()?;
    validate_events(events)?;
    Pose::new(start.x, start.y, start.heading)?;
    // In time order; the records name events by their index as given.
    let mut order: Vec<usize> = (0..events.len()).collect();
    order.sort_by(|&a, &b| events[a].time().total_cmp(&events[b].time()));
    if !settings.retime && events.iter().any(|e| !matches!(e, Event::Limits { .. })) {
        return Err(Error::Unsupported {
            field: "events",
            reason: "hold zones or stops, which only a re-timed law can honour (re-timing is off)",
        });
    }
    let limits = *retimer.refiner().limits();
    let travel_end = retimer.refiner().geometry().travel();
    follower.reset();
    follower.set_law(retimer.original().speed_law());
    follower.set_wheel_limit(Some(limits.wheel_speed))?;
    // The changes in force; the buffers are the run's, so a re-time allocates nothing.
    let mut changes: Vec<LimitChange> = Vec::with_capacity(events.len());
    let mut zones: Vec<SpeedZone> = Vec::with_capacity(events.len());
    let mut stop: Option<StopRequest> = None;
    // The next wheel-speed limit gamma scales to, and the distance from which it holds.
    let mut pending: Option<(f64, f64)> = None;
    let mut retimes = Vec::new();
    let mut summary = SimSummary::new();
    let mut previous: Option<Command> = None;
    let mut pose = start;
    let mut next_event = 0;
    let mut standing: Option<f64> = None;
    let mut stopped = None;
    let steps = (sim.max_time / sim.period).ceil() as usize;
    let len = follower.path().length();
    for k in 0..steps {
        let t = k as f64 * sim.period;
        let travel = follower.travel().min(travel_end);
        let mut cause = None;
        while next_event < order.len() && events[order[next_event]].time() <= t + 1e-12 {
            match events[order[next_event]] {
                Event::Limits {
                    wheel_speed,
                    wheel_accel,
                    ..
                } => {
                    changes.push(LimitChange {
                        from: travel,
                        wheel_speed,
                        wheel_accel,
                    });
                    pending = Some((travel, wheel_speed));
                }
                // A zone wholly behind the robot changes nothing.
                Event::Zone {
                    from, to, speed, ..
                } if to > travel => zones.push(SpeedZone {
                    from: from.max(travel),
                    to,
                    speed,
                }),
                Event::Zone { .. } => {}
                Event::Stop { at, wait, .. } => {
                    stop = Some(StopRequest {
                        at: at.unwrap_or(travel).max(travel),
                        wait,
                    });
                }
            }
            cause = Some(order[next_event]);
            next_event += 1;
        }
        if let Some(until) = standing {
            if t + 1e-12 < until {
                // Standing at the stop: zero wheel speeds, logged.
                let cmd = standing_command(previous.as_ref());
                record(
                    &mut sink,
                    &mut summary,
                    &mut previous,
                    t,
                    pose,
                    travel,
                    cmd,
                    sim,
                );
                // Events while standing take effect at the start from rest.
                continue;
            }
            standing = None;
            stop = None;
            retime_now(
                retimer,
                follower,
                (t, None),
                RetimeState { travel, speed: 0.0 },
                (&mut changes, &mut zones, stop),
                &mut pending,
                &mut retimes,
            )?;
        } else if let (Some(i), true) = (cause, settings.retime) {
            // The law's speed where the robot is: the state it can go on from. (The last
            // command held the law's mean over the period before, a half period's
            // acceleration away, which is over the controllable set while braking at its
            // top.) The first new command then changes by the mean of the old and the new
            // law's accelerations: within the old limit, and the new one from the next tick.
            let speed = follower.law().timing.speed_at(travel);
            retime_now(
                retimer,
                follower,
                (t, Some(i)),
                RetimeState { travel, speed },
                (&mut changes, &mut zones, stop),
                &mut pending,
                &mut retimes,
            )?;
        }
        if let Some((from, um)) = pending {
            if travel >= from {
                follower.set_wheel_limit(Some(um))?;
                pending = None;
            }
        }
        let cmd = follower.command(t, &pose, sim.period);
        let over = follower.law_is_over(t, &cmd, sim.period);
        if cmd.s >= len - sim.end_tolerance || over {
            match stop.and_then(|s| s.wait) {
                Some(wait) if over && cmd.s < len - sim.end_tolerance => {
                    standing = Some(t + wait);
                    let cmd = standing_command(previous.as_ref());
                    record(
                        &mut sink,
                        &mut summary,
                        &mut previous,
                        t,
                        pose,
                        travel,
                        cmd,
                        sim,
                    );
                    continue;
                }
                _ => {
                    stopped = Some(t);
                    break;
                }
            }
        }
        record(
            &mut sink,
            &mut summary,
            &mut previous,
            t,
            pose,
            travel,
            cmd,
            sim,
        );
        follower.advance(&cmd, sim.period);
        pose = hold(follower.robot(), &pose, cmd.u, sim.period);
    }
    let end_time = steps as f64 * sim.period;
    summary.finish(follower.path().as_ref(), &pose, stopped, end_time, sim);
    let reason = match stopped {
        None => StopReason::TimeLimit,
        Some(_) if summary.arrived => StopReason::Arrived,
        Some(_) => StopReason::StoppedAway,
    };
    Ok(EventRun {
        summary,
        reason,
        retimes,
    })
}

/// Zero wheel speeds, as the last command but standing.
fn standing_command(previous: Option<&Command>) -> Command {
    let mut cmd = previous.copied().unwrap_or_default();
    cmd.u = WheelSpeeds::default();
    cmd.unscaled = WheelSpeeds::default();
    cmd.speed = 0.0;
    cmd.gamma = 1.0;
    cmd
}

#[allow(clippy::too_many_arguments)]
fn record<S: FnMut(&Record)>(
    sink: &mut S,
    summary: &mut SimSummary,
    previous: &mut Option<Command>,
    t: f64,
    pose: Pose,
    travel: f64,
    command: Command,
    sim: &SimSettings,
) {
    sink(&Record {
        t,
        pose,
        travel,
        command,
    });
    summary.add(&command, previous.as_ref(), sim.period);
    *previous = Some(command);
}

/// Re-times from `state` under the changes in force, hands the law to the follower and logs
/// it. Changes the robot could not meet where asked are kept where the law meets them, so
/// that later re-times find them in force behind the robot.
fn retime_now(
    retimer: &mut Retimer<'_>,
    follower: &mut PathFollower,
    (t, event): (f64, Option<usize>),
    state: RetimeState,
    (changes, zones, stop): (
        &mut Vec<LimitChange>,
        &mut Vec<SpeedZone>,
        Option<StopRequest>,
    ),
    pending: &mut Option<(f64, f64)>,
    retimes: &mut Vec<RetimeRecord>,
) -> Result<()> {
    let base = *retimer.refiner().limits();
    let mut now = Changes::default().with_limits(changes).with_zones(zones);
    if let Some(s) = stop {
        now = now.with_stop(s.at);
    }
    let clock = Instant::now();
    let r = match retimer.retime(state, &now) {
        Ok(r) => r,
        // Within rounding of the path's end: nothing is left to re-time.
        Err(Error::StartAtEnd { .. }) => return Ok(()),
        Err(e) => return Err(e),
    };
    let seconds = clock.elapsed().as_secs_f64();
    let law = r.to_timing();
    let (duration, placed, moved, status) = (r.duration(), r.stop, r.limits_from, r.solver.status);
    if let Some(p) = moved {
        for c in changes.iter_mut().filter(|c| c.from >= state.travel) {
            c.from = c.from.max(p.at);
        }
        for z in zones.iter_mut().filter(|z| z.from >= state.travel) {
            z.from = z.from.max(p.at);
        }
        // A zone the robot could not slow down for before its end is behind it when met (the
        // record's `limits_from` says where the changes took effect).
        zones.retain(|z| z.to > z.from);
        if let Some(p2) = pending.as_mut() {
            p2.0 = p2.0.max(p.at);
        }
    }
    let in_force = changes.last().map_or(
        (
            base.wheel_speed,
            base.wheel_accel.unwrap_or(f64::INFINITY),
            0.0,
        ),
        |c| {
            (
                c.wheel_speed,
                c.wheel_accel.or(base.wheel_accel).unwrap_or(f64::INFINITY),
                c.from,
            )
        },
    );
    retimes.push(RetimeRecord {
        t,
        event,
        state,
        seconds,
        duration,
        stop: placed,
        limits_from: moved,
        limits: in_force,
        status,
    });
    follower.set_law(SpeedLaw::new(Arc::new(law), SpeedSource::Travel));
    Ok(())
}
