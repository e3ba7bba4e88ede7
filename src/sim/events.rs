//! Scenarios: what happens to a robot while it runs (its wheel limits change, an operator
//! asks for a stop or a hold, a speed zone appears), and a simulation that re-times the rest
//! of its law at each event ([`simulate_events`]).
//!
//! Each event has a time. At the first control tick at or after it the event joins the
//! changes in force (by travelled distance, from where the robot is then: see
//! [`Changes`]), and the [`Retimer`] gives the law of its goal (time-optimal, or the minimal
//! warp of a schedule, on the run's clock) for the rest of the path
//! from the robot's travelled distance and speed, which the follower takes before that
//! tick's command. The law starts at the robot's state, so the commanded wheel speeds go on
//! without a jump; the re-timed law meets the new limits, so $\gamma$ stays 1. A stop ends
//! the law at rest; with a `wait` the robot stands for that long and a re-time from rest
//! takes it on (a hold is a stop at once with a wait).
//!
//! A push moves a robot: farther than [`EventSettings::deviation`] from its predicted
//! curve, its closed loop is spliced from where it is ([`Retimer::splice`]) and re-timed.
//! Robots that move in step ([`simulate_fleet_events`], a carrying pair) share one law of
//! their common parameter: a push on one of them splices its loop
//! ([`SharedRetimer::splice`]) and re-times the common law for all, each robot's odometer
//! corrected onto its own loop so that it stays at its place in the formation.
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
//! use diffdrive_refine::prelude::*;
//! use diffdrive_refine::sim::{Event, EventSettings, simulate_events};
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
use crate::error::{finite, non_negative, scale, Error, Result, Why};
use crate::geometry::Progress;
use crate::refine::{Limits, RefinedTiming, SolveStatus};
use crate::retime::{
    Changes, LimitChange, Placement, RetimeState, Retimed, Retimer, SharedRetimer, SpeedZone,
    Splice,
};
use crate::sim::{
    run_ticks, shared_gamma, Hook, Record, Robots, SimSettings, SimSummary, StopReason, TickPlan,
};
use crate::steering::Pose;
use crate::timing::{SpeedLaw, SpeedSource, TimingLaw};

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
    /// A robot is pushed: its position moves by `(dx, dy)` at once. When it is then farther
    /// than [`EventSettings::deviation`] from its predicted closed-loop curve, the re-timer
    /// splices in the loop from where it is ([`Retimer::splice`], for a fleet
    /// [`SharedRetimer::splice`]) and re-times (a fleet's common law, for every robot).
    Push {
        /// When (s).
        time: f64,
        /// Displacement along x (m).
        dx: f64,
        /// Displacement along y (m).
        dy: f64,
        /// Which robot: its index among the followers (the only one, 0, by default).
        #[serde(default)]
        robot: usize,
    },
}

impl Event {
    /// When the event happens (s).
    pub fn time(&self) -> f64 {
        match *self {
            Event::Limits { time, .. }
            | Event::Zone { time, .. }
            | Event::Stop { time, .. }
            | Event::Push { time, .. } => time,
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
    /// How far the robot may be from its predicted closed-loop curve before the loop is
    /// spliced from where it is and the law re-timed (m). Default 0.01.
    pub deviation: f64,
    /// Let the time limit follow the laws in force: each re-time (and each wait) moves it to
    /// at least twice what is left of the law plus a second, so that a scenario whose events
    /// slow the robot is not cut short; at most [`crate::sim::MAX_TICKS`] periods run in all.
    /// Default off: the run stops at `sim.max_time`.
    pub follow_law: bool,
}

impl Default for EventSettings {
    fn default() -> Self {
        EventSettings {
            sim: SimSettings::default(),
            retime: true,
            deviation: 0.01,
            follow_law: false,
        }
    }
}

/// The wheel limits in force after a re-time (margin not applied), and from where.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LimitsInForce {
    /// $U_m$ (rad/s).
    pub wheel_speed: f64,
    /// $A_m$ (rad/s^2), if limited.
    pub wheel_accel: Option<f64>,
    /// The law's travelled distance from which they hold (m).
    pub from: f64,
}

/// One re-time of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RetimeRecord {
    /// Simulation time (s).
    pub t: f64,
    /// What caused it: the index of the event as given (the last of those at this tick; a
    /// push's when it moved the robot off its curve), or `None` for the start from rest
    /// after a wait, or a splice when the robot drifted off its curve by itself.
    pub event: Option<usize>,
    /// The splice of the closed loop before it, when the robot was off its predicted curve.
    pub spliced: Option<Splice>,
    /// The state it re-timed from.
    pub state: RetimeState,
    /// Wall-clock time of the re-time (s), as measured around [`Retimer::retime`] (and
    /// [`Retimer::splice`] before it).
    pub seconds: f64,
    /// The new law's duration from then (s).
    pub duration: f64,
    /// The law's stop, if one was asked.
    pub stop: Option<Placement>,
    /// Where the new limits and zones start, when the robot could not meet them where asked.
    pub limits_from: Option<Placement>,
    /// Where the law brakes to, when the robot was faster than the limits allow (see
    /// [`Retimed::overspeed`]): its wheels are over the limit, and gamma may act, until then.
    pub overspeed: Option<Placement>,
    /// The wheel limits in force after it, and from where.
    pub limits: LimitsInForce,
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
        non_negative("events.time", e.time())?;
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
            Event::Push { dx, dy, .. } => {
                finite("events.dx", dx)?;
                finite("events.dy", dy)?;
            }
            Event::Stop { at, wait, .. } => {
                if let Some(a) = at {
                    finite("events.at", a)?;
                }
                if let Some(w) = wait {
                    non_negative("events.wait", w)?;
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

/// What a scenario asks of a re-timer: one robot's ([`Retimer`]) or a fleet's
/// ([`SharedRetimer`]). Positions and speeds are in the re-timer's coordinate: the travelled
/// distance, or the fleet's common parameter.
trait Laws {
    /// The problem's limits.
    fn limits(&self) -> Limits;
    /// Each robot's original law.
    fn originals(&self) -> Vec<SpeedLaw>;
    /// Where the robots are on their laws and how fast at time `t`: from the first robot's
    /// odometer.
    fn state(&self, followers: &[PathFollower], t: f64) -> RetimeState;
    /// Whether the first robot's distance from its predicted curve is watched every tick (one
    /// robot: it is spliced whenever it drifts off), not only after a push (a fleet).
    fn watches_drift(&self) -> bool;
    /// How far robot `robot` at `pose` is from its predicted closed-loop curve.
    fn deviation(&self, followers: &[PathFollower], robot: usize, pose: &Pose) -> f64;
    /// Splices robot `robot`'s closed loop from its `pose`.
    fn splice(&mut self, followers: &[PathFollower], robot: usize, pose: &Pose) -> Result<Splice>;
    /// What each robot's odometer is corrected by along its laws (`None`: the odometer alone).
    fn progress(&self) -> Vec<Option<Progress>>;
    /// Re-times from `state` under `changes`: what the record reports, and each robot's law.
    fn retime(
        &mut self,
        state: RetimeState,
        changes: &Changes<'_>,
    ) -> Result<(Outcome, Vec<SpeedLaw>)>;
}

/// What a re-time reports.
struct Outcome {
    duration: f64,
    stop: Option<Placement>,
    limits_from: Option<Placement>,
    overspeed: Option<Placement>,
    status: SolveStatus,
}

impl Outcome {
    fn of(r: &Retimed<'_>) -> Self {
        Outcome {
            duration: r.duration(),
            stop: r.stop,
            limits_from: r.limits_from,
            overspeed: r.overspeed,
            status: r.solver.status,
        }
    }
}

fn by_travel(law: Arc<RefinedTiming>) -> SpeedLaw {
    SpeedLaw::new(law, SpeedSource::Travel)
}

impl Laws for Retimer<'_> {
    fn limits(&self) -> Limits {
        *Retimer::limits(self)
    }

    fn originals(&self) -> Vec<SpeedLaw> {
        vec![self.original().speed_law()]
    }

    fn watches_drift(&self) -> bool {
        true
    }

    fn deviation(&self, followers: &[PathFollower], _: usize, pose: &Pose) -> f64 {
        (pose.position() - self.sample(followers[0].travel()).point).norm()
    }

    fn splice(&mut self, followers: &[PathFollower], _: usize, pose: &Pose) -> Result<Splice> {
        Retimer::splice(self, followers[0].path(), followers[0].travel(), *pose)
    }

    fn progress(&self) -> Vec<Option<Progress>> {
        vec![Some(Retimer::progress(self))]
    }

    fn state(&self, followers: &[PathFollower], t: f64) -> RetimeState {
        let travel = followers[0].travel().min(self.travel());
        RetimeState::new(travel, followers[0].law().timing.speed_at(travel)).at_time(t)
    }

    fn retime(
        &mut self,
        state: RetimeState,
        changes: &Changes<'_>,
    ) -> Result<(Outcome, Vec<SpeedLaw>)> {
        let r = Retimer::retime(self, state, changes)?;
        Ok((Outcome::of(&r), vec![by_travel(Arc::new(r.to_timing()))]))
    }
}

/// A fleet's re-timer and the law of the common parameter in force (to read the fleet's
/// parameter off the first robot's odometer).
struct Fleet<'r, 'm, 'g> {
    retimer: &'r mut SharedRetimer<'m, 'g>,
    parameter: Arc<RefinedTiming>,
}

impl Fleet<'_, '_, '_> {
    /// The fleet's time on its laws: the member laws share the common law's node times, so
    /// the first robot's time on its law is the fleet's.
    fn time_on_law(&self, followers: &[PathFollower]) -> f64 {
        followers[0].law().timing.time_at(followers[0].travel())
    }

    /// The fleet's common parameter now.
    fn parameter_at(&self, followers: &[PathFollower]) -> f64 {
        self.parameter.arc_length(self.time_on_law(followers))
    }
}

impl Laws for Fleet<'_, '_, '_> {
    fn limits(&self) -> Limits {
        *self.retimer.limits()
    }

    fn originals(&self) -> Vec<SpeedLaw> {
        let members = &self.retimer.original().members;
        members.iter().map(|m| by_travel(m.clone())).collect()
    }

    fn watches_drift(&self) -> bool {
        false
    }

    fn deviation(&self, followers: &[PathFollower], robot: usize, pose: &Pose) -> f64 {
        // Where the robot is predicted at the fleet's parameter; a member whose projection
        // does not move there has no prediction to be near.
        let p = self.parameter_at(followers);
        self.retimer
            .sample(robot, p)
            .map_or(f64::INFINITY, |s| (pose.position() - s.point).norm())
    }

    fn progress(&self) -> Vec<Option<Progress>> {
        // Each robot's odometer is corrected onto its own loop, so that each stays at its
        // place in the formation (uncorrected, each drifts by its own amount).
        let members = self.retimer.original().members.len();
        (0..members)
            .map(|j| Some(self.retimer.progress(j)))
            .collect()
    }

    fn splice(&mut self, followers: &[PathFollower], robot: usize, pose: &Pose) -> Result<Splice> {
        let p = self.parameter_at(followers);
        let f = &followers[robot];
        self.retimer.splice(robot, f.path(), (p, f.travel()), *pose)
    }

    fn state(&self, followers: &[PathFollower], t: f64) -> RetimeState {
        let tau = self.time_on_law(followers);
        RetimeState::new(self.parameter.arc_length(tau), self.parameter.speed(tau)).at_time(t)
    }

    fn retime(
        &mut self,
        state: RetimeState,
        changes: &Changes<'_>,
    ) -> Result<(Outcome, Vec<SpeedLaw>)> {
        let r = self.retimer.retime(state, changes)?;
        let outcome = Outcome::of(&r);
        self.parameter = Arc::new(r.to_timing());
        let laws = self.retimer.member_laws()?;
        Ok((outcome, laws.into_iter().map(by_travel).collect()))
    }
}

/// Runs `follower` from `start` through `events`, re-timing its law with `retimer` at each
/// (see the module docs), handing each tick's record to `sink`.
///
/// The follower starts with the re-timer's original law by distance travelled, and its
/// $\gamma$ scales to the wheel-speed limit in force (the new limit from where the re-timed
/// law meets it).
///
/// # Errors
/// Invalid events or settings (a push on a robot other than 0 among them: `events.robot`);
/// with `retime` off, a zone or a stop; the re-timer's errors (a robot pushed faster than it
/// can slow down for the limits ahead).
pub fn simulate_events<S: FnMut(&Record)>(
    retimer: &mut Retimer<'_>,
    follower: &mut PathFollower,
    start: Pose,
    events: &[Event],
    settings: &EventSettings,
    mut sink: S,
) -> Result<EventRun> {
    let followers = std::slice::from_mut(follower);
    let (mut summaries, reason, retimes) =
        run(retimer, followers, &[start], events, settings, |_, r| {
            sink(r)
        })?;
    Ok(EventRun {
        summary: summaries.remove(0),
        reason,
        retimes,
    })
}

/// What a fleet's scenario achieved.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetEventRun {
    /// Each robot's run; `duration` includes the waits.
    pub summaries: Vec<SimSummary>,
    /// Why it ended ([`StopReason::Arrived`] when every robot arrived).
    pub reason: StopReason,
    /// Every re-time of the common law, in order; positions and speeds are in the common
    /// parameter.
    pub retimes: Vec<RetimeRecord>,
}

/// [`simulate_events`] for robots that move in step (a cooperative carry): at each event
/// one re-time of the common law by `retimer`, every robot taking its member law at the same
/// tick, so that the rod stays rigid. Positions in the events (zones, stops) are in the
/// common parameter; the fleet's state is read off the first robot's odometer, and each
/// robot's odometer is corrected onto its own closed loop ([`SharedRetimer::progress`]). A
/// push names its robot: that robot's loop is spliced ([`SharedRetimer::splice`]) and the
/// common law re-timed for all. The robots' $\gamma$ is shared (the smallest of them for
/// all, [`crate::sim::shared_gamma`]), so that even without re-timing the rod holds. `sink`
/// gets each record with its robot's index.
///
/// # Errors
/// As [`simulate_events`], and as many start poses as followers, in the retimer's order.
pub fn simulate_fleet_events<S: FnMut(usize, &Record)>(
    retimer: &mut SharedRetimer<'_, '_>,
    followers: &mut [PathFollower],
    starts: &[Pose],
    events: &[Event],
    settings: &EventSettings,
    sink: S,
) -> Result<FleetEventRun> {
    let parameter = retimer.original().parameter.clone();
    let members = retimer.original().members.len();
    if followers.len() != members || starts.len() != members {
        return Err(Error::LengthMismatch {
            field: "followers",
            expected: members,
            got: followers.len().min(starts.len()),
        });
    }
    let mut fleet = Fleet { retimer, parameter };
    let (summaries, reason, retimes) = run(&mut fleet, followers, starts, events, settings, sink)?;
    Ok(FleetEventRun {
        summaries,
        reason,
        retimes,
    })
}

/// A scenario, for one robot or a fleet (the fleet's gamma shared): the followers set up
/// on the original laws, then the one simulation loop with the scenario as its hook.
fn run<L: Laws, S: FnMut(usize, &Record)>(
    laws: &mut L,
    followers: &mut [PathFollower],
    starts: &[Pose],
    events: &[Event],
    settings: &EventSettings,
    sink: S,
) -> Result<(Vec<SimSummary>, StopReason, Vec<RetimeRecord>)> {
    let sim = &settings.sim;
    sim.validate()?;
    validate_events(events)?;
    for s in starts {
        Pose::new(s.x, s.y, s.heading)?;
    }
    // A push names its robot among the followers.
    let pushed_robot = |e: &Event| match *e {
        Event::Push { robot, .. } if robot >= followers.len() => Some(robot),
        _ => None,
    };
    if let Some(robot) = events.iter().find_map(pushed_robot) {
        return Err(Error::OutOfRange {
            field: "events.robot",
            range: "[0, robots) of the scenario",
            value: robot as f64,
            note: "",
        });
    }
    let needs_retime = |e: &Event| matches!(e, Event::Zone { .. } | Event::Stop { .. });
    if !settings.retime && events.iter().any(needs_retime) {
        return Err(Error::Unsupported {
            field: "events",
            why: Why::HoldWithoutRetime,
        });
    }
    // In time order; the records name events by their index as given.
    let mut order: Vec<usize> = (0..events.len()).collect();
    order.sort_by(|&a, &b| events[a].time().total_cmp(&events[b].time()));
    let limits = laws.limits();
    let n = followers.len();
    for ((f, law), progress) in followers
        .iter_mut()
        .zip(laws.originals())
        .zip(laws.progress())
    {
        f.set_progress(progress);
        f.reset();
        f.set_law(law);
        f.set_wheel_limit(Some(limits.wheel_speed))?;
    }
    let mut scenario = Scenario {
        laws,
        events,
        order,
        settings,
        limits,
        // The changes in force; the buffers are the run's, so a re-time allocates nothing.
        changes: Vec::with_capacity(events.len()),
        zones: Vec::with_capacity(events.len()),
        stop: None,
        pending: None,
        retimes: Vec::new(),
        next_event: 0,
        standing: None,
        wait: None,
        n,
    };
    let mut robots = Robots::new(starts);
    let (timed_out, end_time) = run_ticks(followers, &mut robots, sim, &mut scenario, sink)?;
    let all_arrived = robots.finish(followers, end_time, sim);
    Ok((
        robots.summaries,
        StopReason::of(timed_out, all_arrived),
        scenario.retimes,
    ))
}

/// Moves the time limit `steps` (in ticks) to `until` (s) when the laws in force are followed
/// (`follow_law`), within [`MAX_TICKS`](crate::sim::MAX_TICKS).
fn extend(settings: &EventSettings, steps: &mut usize, until: f64) {
    if settings.follow_law {
        let most = crate::sim::MAX_TICKS as usize;
        *steps = (*steps).max(((until / settings.sim.period).ceil() as usize).min(most));
    }
}

/// A scenario's state between ticks, the loop's [`Hook`]: the events in time order and the
/// next one, the changes, zones and stop in force, the limit gamma is to scale to next, the
/// end of a wait, and the re-times so far.
struct Scenario<'a, L: Laws> {
    laws: &'a mut L,
    events: &'a [Event],
    /// In time order; the records name events by their index as given.
    order: Vec<usize>,
    settings: &'a EventSettings,
    limits: Limits,
    changes: Vec<LimitChange>,
    zones: Vec<SpeedZone>,
    stop: Option<StopRequest>,
    /// The next wheel-speed limit gamma scales to, and the position from which it holds.
    pending: Option<(f64, f64)>,
    retimes: Vec<RetimeRecord>,
    next_event: usize,
    /// Until when the robots stand (a wait).
    standing: Option<f64>,
    /// This tick's wait at the end of a law that stops, if it is not standing already.
    wait: Option<f64>,
    n: usize,
}

impl<L: Laws> Hook for Scenario<'_, L> {
    fn before(
        &mut self,
        t: f64,
        followers: &mut [PathFollower],
        robots: &mut Robots,
        steps: &mut usize,
    ) -> Result<TickPlan> {
        let Scenario {
            laws,
            events,
            order,
            settings,
            limits,
            changes,
            zones,
            stop,
            pending,
            retimes,
            next_event,
            standing,
            ..
        } = self;
        let (events, settings, limits) = (*events, *settings, *limits);
        let sim = &settings.sim;
        let extend = |steps: &mut usize, until: f64| extend(settings, steps, until);
        // Where the robots are on their laws, read only when an event, a pending limit, a
        // splice or the end of a wait needs it.
        let due = *next_event < order.len() && events[order[*next_event]].time() <= t + 1e-12;
        let mut state = (due || pending.is_some()).then(|| laws.state(followers, t));
        let at = state.map_or(f64::NAN, |s| s.travel);
        let mut cause = None;
        let mut pushed = None;
        // The robots pushed this tick, by index (a fleet holds at most six).
        let mut pushed_robots = 0u64;
        while *next_event < order.len() && events[order[*next_event]].time() <= t + 1e-12 {
            match events[order[*next_event]] {
                Event::Limits {
                    wheel_speed,
                    wheel_accel,
                    ..
                } => {
                    // New limits from here on supersede any change not yet in force here
                    // (one the law was still slowing down for).
                    changes.retain(|c| c.from < at);
                    changes.push(LimitChange {
                        from: at,
                        wheel_speed,
                        wheel_accel,
                    });
                    *pending = Some((at, wheel_speed));
                }
                // A zone wholly behind the robots changes nothing.
                Event::Zone {
                    from, to, speed, ..
                } if to > at => zones.push(SpeedZone {
                    from: from.max(at),
                    to,
                    speed,
                }),
                Event::Zone { .. } => {}
                Event::Push { dx, dy, robot, .. } => {
                    robots.poses[robot].x += dx;
                    robots.poses[robot].y += dy;
                    // Only a deviation from the predicted curve calls for a new law.
                    pushed = Some(order[*next_event]);
                    pushed_robots |= 1 << robot;
                    *next_event += 1;
                    continue;
                }
                Event::Stop {
                    at: place, wait, ..
                } => {
                    *stop = Some(StopRequest {
                        at: place.unwrap_or(at).max(at),
                        wait,
                    });
                }
            }
            cause = Some(order[*next_event]);
            *next_event += 1;
        }
        // Off the predicted curve (a push): the loop from where the robot is, and a re-time.
        let mut spliced = None;
        let mut splice_seconds = 0.0;
        // One robot is watched every tick (it may drift off its curve); a fleet's robots when
        // pushed; none while standing or without re-timing.
        let watched = match settings.retime && standing.is_none() {
            true => pushed_robots | u64::from(laws.watches_drift()),
            false => 0,
        };
        for r in (0..followers.len()).filter(|r| watched >> r & 1 == 1) {
            if laws.deviation(followers, r, &robots.poses[r]) > settings.deviation {
                // A splice integrates the closed loop back from where the robot is:
                // within the path's length of the path, as a start is.
                let path = followers[r].path();
                let at = robots.poses[r].position();
                let distance = (at - path.project(at, None).point).norm();
                if distance > path.length() {
                    return Err(Error::PushTooFar {
                        event: pushed.unwrap_or(0),
                        distance,
                        length: path.length(),
                    });
                }
                let clock = Instant::now();
                match laws.splice(followers, r, &robots.poses[r]) {
                    Ok(done) => {
                        spliced = Some(done);
                        splice_seconds += clock.elapsed().as_secs_f64();
                        for (f, p) in followers.iter_mut().zip(laws.progress()) {
                            f.set_progress(p);
                        }
                    }
                    // Pushed beside the path's end: no closed loop is left to splice in
                    // or re-time. The run ends there, and its summary says how far from
                    // the end the robot stands.
                    Err(Error::StartAtEnd { .. }) => {}
                    Err(e) => return Err(e),
                }
            }
        }
        let standing_now = standing.is_some_and(|until| t + 1e-12 < until);
        if state.is_none() && (spliced.is_some() || (standing.is_some() && !standing_now)) {
            state = Some(laws.state(followers, t));
        }
        let from = if standing_now {
            // Events while standing take effect at the start from rest.
            None
        } else if standing.take().is_some() {
            *stop = None;
            state.map(|s| (None, RetimeState { speed: 0.0, ..s }))
        } else if settings.retime && stop.is_some_and(|s| s.wait.is_some()) && {
            // At the end of a law that stops with a wait the robots are about to stand: the
            // events take effect at the start from rest.
            followers
                .iter()
                .all(|f| f.law().is_over(t, 0.0, f.travel(), sim.period))
        } {
            None
        } else if settings.retime {
            // The law's speed where the robots are: the state they can go on from. (The
            // last command held the law's mean over the period before, half a period's
            // acceleration away, which is over the controllable set while braking at its
            // top.) The first new command then changes by the mean of the old and the new
            // law's accelerations: within the old limit, and the new one from the next tick.
            match (cause, spliced) {
                (None, None) => None,
                (None, Some(_)) => state.map(|s| (pushed, s)),
                (event, _) => state.map(|s| (event, s)),
            }
        } else {
            None
        };
        if let Some((event, state)) = from {
            let now = Changes::default().with_limits(changes).with_zones(zones);
            let now = match *stop {
                Some(s) => now.with_stop(s.at),
                None => now,
            };
            let clock = Instant::now();
            let done = match laws.retime(state, &now) {
                Ok(done) => Some(done),
                // Within rounding of the end: nothing is left to re-time.
                Err(Error::StartAtEnd { .. }) => None,
                Err(e) => return Err(e),
            };
            let seconds = clock.elapsed().as_secs_f64() + splice_seconds;
            if let Some((outcome, new_laws)) = done {
                if let Some(p) = outcome.limits_from {
                    // Kept where the law meets them, so that later re-times find them in
                    // force behind the robots.
                    for c in changes.iter_mut().filter(|c| c.from >= state.travel) {
                        c.from = c.from.max(p.at);
                    }
                    for z in zones.iter_mut().filter(|z| z.from >= state.travel) {
                        z.from = z.from.max(p.at);
                    }
                    // A zone the robots could not slow down for before its end is behind
                    // them when met (the record's `limits_from` says where).
                    zones.retain(|z| z.to > z.from);
                    if let Some(next) = pending.as_mut() {
                        next.0 = next.0.max(p.at);
                    }
                }
                let in_force = changes.last().map_or(
                    LimitsInForce {
                        wheel_speed: limits.wheel_speed,
                        wheel_accel: limits.wheel_accel,
                        from: 0.0,
                    },
                    |c| LimitsInForce {
                        wheel_speed: c.wheel_speed,
                        wheel_accel: c.wheel_accel.or(limits.wheel_accel),
                        from: c.from,
                    },
                );
                retimes.push(RetimeRecord {
                    t,
                    event,
                    spliced,
                    state,
                    seconds,
                    duration: outcome.duration,
                    stop: outcome.stop,
                    limits_from: outcome.limits_from,
                    overspeed: outcome.overspeed,
                    limits: in_force,
                    status: outcome.status,
                });
                for (f, law) in followers.iter_mut().zip(new_laws) {
                    f.set_law(law);
                }
                extend(steps, t + 2.0 * outcome.duration + 1.0);
            }
        }
        if let (Some((from, um)), Some(state)) = (*pending, state) {
            if state.travel >= from {
                for f in followers.iter_mut() {
                    f.set_wheel_limit(Some(um))?;
                }
                *pending = None;
            }
        }
        // At the end of a law that stops with a wait each robot stands; when all do, the
        // wait begins.
        self.wait = self.stop.and_then(|s| s.wait).filter(|_| !standing_now);
        Ok(TickPlan {
            standing: standing_now,
            stand_when_over: self.wait.is_some(),
        })
    }

    fn after(&mut self, t: f64, ready: bool, moving: bool, steps: &mut usize) {
        if let (Some(wait), true, true) = (self.wait, ready, moving) {
            self.standing = Some(t + wait);
            extend(self.settings, steps, t + wait + 1.0);
        }
    }

    fn couple(&mut self, commands: &mut [Command]) {
        if self.n > 1 {
            shared_gamma(commands);
        }
    }
}
