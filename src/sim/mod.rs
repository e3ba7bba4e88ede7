//! Simulation under zero-order hold, integrated exactly.
//!
//! Over one control period the wheel speeds are constant, so the body-frame velocity
//! $(v_f, v_l)$ and the turn rate $\omega$ are constant (eq. 1), and the motion is a circular
//! arc (or a line). With $\Delta = \omega\thinspace \delta t$ and $\bar\beta = \beta + \Delta/2$:
//! $$\Delta X = \delta t\,\operatorname{sinc}(\Delta/2)\,(v_f\cos\bar\beta - v_l\sin\bar\beta),\quad
//! \Delta Y = \delta t\,\operatorname{sinc}(\Delta/2)\,(v_f\sin\bar\beta + v_l\cos\bar\beta),\quad
//! \Delta\beta = \Delta,$$
//! exact for any period and free of cancellation as $\omega \to 0$.
//!
//! Several robots run on one clock; a coupling hook sees all their commands of a tick before
//! they are applied (e.g. [`shared_gamma`], which keeps a carried rod rigid).
//!
//! # Arrival
//! A run stops when the robot's projection reaches the end of the path or its speed law runs
//! out. That is not yet arrival: a robot may stop with its projection at the end while it
//! is far beside it (a start far off a short path, a corner it cut), or be stopped by the
//! time limit. Every run therefore ends with a [`SimSummary`] that measures the distance from
//! the CoM to the path's end, and [`StopReason::Arrived`] means that distance is within
//! [`SimSettings::arrival_tolerance`] for every robot.
//!
//! [`simulate_stream`] hands each record to a callback instead of keeping it, so that a long
//! run needs no memory for its log; [`simulate`] and [`simulate_fleet`] keep the records.

mod events;

pub use events::{
    simulate_events, simulate_fleet_events, validate_events, Event, EventRun, EventSettings,
    FleetEventRun, LimitsInForce, RetimeRecord, MAX_EVENTS,
};

use crate::controller::{Command, PathFollower};
use crate::error::{positive, Error, Result};
use crate::path::Path;
use crate::robot::{Robot, WheelSpeeds};
use crate::steering::Pose;

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Control period $\delta t$ (s). Default 1 ms.
    pub period: f64,
    /// Stop after this time (s). Default 600.
    pub max_time: f64,
    /// A run stops when the robot's projection is within this distance of the path's end (m).
    /// Default 1e-6.
    pub end_tolerance: f64,
    /// A robot that stopped has arrived when its CoM is within this distance of the path's
    /// end point (m). Default 0.01.
    pub arrival_tolerance: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            period: 1e-3,
            max_time: 600.0,
            end_tolerance: 1e-6,
            arrival_tolerance: 0.01,
        }
    }
}

/// Most control ticks one simulation may run: a time limit over this many periods is refused
/// (about 5.6 hours at 1 kHz).
pub const MAX_TICKS: f64 = 2.0e7;

impl SimSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for any of the four, [`Error::OutOfRange`] when `max_time`
    /// asks for more than [`MAX_TICKS`] periods.
    pub fn validate(&self) -> Result<()> {
        positive("period", self.period)?;
        positive("max_time", self.max_time)?;
        positive("end_tolerance", self.end_tolerance)?;
        positive("arrival_tolerance", self.arrival_tolerance)?;
        let ticks = self.max_time / self.period;
        if !(ticks <= MAX_TICKS) {
            return Err(Error::OutOfRange {
                field: "max_time",
                range: "at most 2e7 control periods",
                value: self.max_time,
                note: " (s); simulate a shorter span or use a longer period",
            });
        }
        Ok(())
    }
}

/// One tick of a simulation log: the state at time `t` and the command applied from then on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// Time (s).
    pub t: f64,
    /// The pose at `t`.
    pub pose: Pose,
    /// The distance travelled by the follower's odometer at `t` (m).
    pub travel: f64,
    /// The command applied over $[t, t + \delta t)$.
    pub command: Command,
}

impl Record {
    /// The names of [`Record::row`]'s columns, as the logs of the tool and the Python package
    /// name them.
    pub const COLUMNS: [&'static str; 9] = [
        "time",
        "X",
        "Y",
        "beta",
        "uL",
        "uR",
        "gamma",
        "lateral_error",
        "s",
    ];

    /// The record as a log's row: time, CoM position, heading, wheel speeds, gamma, lateral
    /// error and the path arc length of the projection.
    pub fn row(&self) -> [f64; 9] {
        let c = &self.command;
        [
            self.t,
            self.pose.x,
            self.pose.y,
            self.pose.heading,
            c.u.left,
            c.u.right,
            c.gamma,
            c.offset,
            c.s,
        ]
    }
}

/// Why a simulation stopped; in files by its snake-case name (`"stopped_away"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Every robot stopped (its projection reached the end of its path, or its speed law ran
    /// out, see [`crate::timing::SpeedLaw::is_over`]) with its CoM within
    /// [`SimSettings::arrival_tolerance`] of the path's end.
    Arrived,
    /// Every robot stopped, but at least one farther than the tolerance from its path's end:
    /// it did not arrive.
    StoppedAway,
    /// The time limit came first.
    TimeLimit,
}

impl StopReason {
    /// Why a run ended: the time limit came first, or every robot stopped and all arrived
    /// or not.
    pub(crate) fn of(timed_out: bool, all_arrived: bool) -> Self {
        if timed_out {
            StopReason::TimeLimit
        } else if all_arrived {
            StopReason::Arrived
        } else {
            StopReason::StoppedAway
        }
    }
}

/// What one robot's run achieved: the figures a user checks first.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SimSummary {
    /// Whether the robot stopped within the arrival tolerance of the path's end.
    pub arrived: bool,
    /// Distance from the final CoM position to the path's end point (m).
    pub distance_to_end: f64,
    /// Time at which the robot stopped, or the time limit (s).
    pub duration: f64,
    /// Control ticks run.
    pub ticks: usize,
    /// Largest $|G|$, the lateral distance from the path (m).
    pub max_lateral_error: f64,
    /// Smallest $\gamma$ of eq. (18) (1 when the law never needed scaling).
    pub min_gamma: f64,
    /// Largest applied wheel speed $\max_i |u_i|$ (rad/s).
    pub max_wheel_speed: f64,
    /// Largest change of an applied wheel speed between consecutive ticks, divided by the
    /// period (rad/s^2); 0 for a run of one tick.
    pub max_wheel_accel: f64,
}

impl SimSummary {
    pub(crate) fn new() -> Self {
        SimSummary {
            arrived: false,
            distance_to_end: f64::NAN,
            duration: 0.0,
            ticks: 0,
            max_lateral_error: 0.0,
            min_gamma: 1.0,
            max_wheel_speed: 0.0,
            max_wheel_accel: 0.0,
        }
    }

    /// Closes a run that ended at `pose`, stopped at time `stopped` (or at `end_time`, the
    /// time limit): the distance to the path's end and whether the robot arrived there.
    pub(crate) fn finish(
        &mut self,
        path: &dyn Path,
        pose: &Pose,
        stopped: Option<f64>,
        end_time: f64,
        settings: &SimSettings,
    ) {
        self.distance_to_end = (pose.position() - path.point(path.length())).norm();
        self.arrived = stopped.is_some() && self.distance_to_end <= settings.arrival_tolerance;
        self.duration = stopped.unwrap_or(end_time);
    }

    pub(crate) fn add(&mut self, cmd: &Command, previous: Option<&Command>, period: f64) {
        self.ticks += 1;
        self.max_lateral_error = self.max_lateral_error.max(cmd.offset.abs());
        self.min_gamma = self.min_gamma.min(cmd.gamma);
        self.max_wheel_speed = self.max_wheel_speed.max(cmd.u.max_abs());
        if let Some(p) = previous {
            let jump = (cmd.u.left - p.u.left)
                .abs()
                .max((cmd.u.right - p.u.right).abs());
            self.max_wheel_accel = self.max_wheel_accel.max(jump / period);
        }
    }
}

/// The log of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    /// One record per tick until the robot stopped.
    pub records: Vec<Record>,
    /// The final pose.
    pub final_pose: Pose,
    /// Time at which the robot stopped at the end of its path or law, if it did (whether it
    /// arrived there is [`SimSummary::arrived`]).
    pub arrival: Option<f64>,
    /// What the run achieved.
    pub summary: SimSummary,
}

/// The pose after holding wheel speeds `u` for `dt` from `pose`, exactly.
pub fn hold(robot: &Robot, pose: &Pose, u: WheelSpeeds, dt: f64) -> Pose {
    let r = robot.wheel_radius();
    let vf = 0.5 * r * (u.left + u.right);
    let vl = 0.5 * r * (u.left - u.right) / robot.lateral_cost();
    let omega = r / robot.wheel_separation() * (u.right - u.left);
    let delta = omega * dt;
    let half = 0.5 * delta;
    let sinc = if half.abs() < 1e-4 {
        1.0 - half * half / 6.0
    } else {
        half.sin() / half
    };
    let (sb, cb) = (pose.heading + half).sin_cos();
    Pose {
        x: pose.x + dt * sinc * (vf * cb - vl * sb),
        y: pose.y + dt * sinc * (vf * sb + vl * cb),
        heading: pose.heading + delta,
    }
}

/// Uses the smallest $\gamma$ of the robots for all of them: the coupling that keeps a carried
/// load rigid when one robot has to slow down.
pub fn shared_gamma(commands: &mut [Command]) {
    let g = commands.iter().map(|c| c.gamma).fold(1.0, f64::min);
    for c in commands {
        c.set_gamma(g);
    }
}

/// Simulates one follower from `start` until it stops or the time limit, keeping the log.
///
/// # Errors
/// Invalid settings or start pose.
pub fn simulate(
    follower: &mut PathFollower,
    start: Pose,
    settings: &SimSettings,
) -> Result<(SimLog, StopReason)> {
    let (mut logs, reason) = simulate_fleet(
        std::slice::from_mut(follower),
        &[start],
        settings,
        |_: &mut [Command]| {},
    )?;
    Ok((logs.remove(0), reason))
}

/// Simulates one follower, handing each record to `sink` as it is made instead of keeping
/// it: memory stays constant however long the run (a command-line tool streams its log so).
///
/// # Errors
/// Invalid settings or start pose.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use diffdrive_refine::prelude::*;
/// use diffdrive_refine::{sim::simulate_stream, timing::{ConstantSpeed, SpeedLaw, SpeedSource}};
/// use nalgebra::Vector2;
/// let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0))?);
/// let law = SpeedLaw::new(Arc::new(ConstantSpeed::new(0.3, 1.0)?), SpeedSource::PathArcLength);
/// let mut f = PathFollower::new(Robot::table_i(), path, SteeringSettings::default(), law, Some(10.0))?;
/// let mut ticks = 0;
/// let (summary, reason) = simulate_stream(&mut f, Pose::new(0.0, 0.02, 3.0)?,
///                                         &SimSettings::default(), |_| ticks += 1)?;
/// assert_eq!(reason, StopReason::Arrived);
/// assert!(summary.arrived && summary.distance_to_end < 0.01 && ticks == summary.ticks);
///
/// // Far beside a short line the projection is at its end at once: stopped, not arrived.
/// let (summary, reason) = simulate_stream(&mut f, Pose::new(5.0, 3.0, 0.0)?,
///                                         &SimSettings::default(), |_| {})?;
/// assert_eq!(reason, StopReason::StoppedAway);
/// assert!(!summary.arrived && summary.distance_to_end > 4.0);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
pub fn simulate_stream<S: FnMut(&Record)>(
    follower: &mut PathFollower,
    start: Pose,
    settings: &SimSettings,
    mut sink: S,
) -> Result<(SimSummary, StopReason)> {
    let (mut summaries, reason) = run(
        std::slice::from_mut(follower),
        &[start],
        settings,
        |_: &mut [Command]| {},
        |_, r| sink(r),
    )?;
    Ok((summaries.remove(0).1, reason))
}

/// Simulates several followers on one clock. Before each tick's commands are applied,
/// `coupling` may change them (only the commands of robots still moving are passed).
/// A robot that has stopped is no longer logged.
///
/// # Errors
/// Invalid settings or start poses, or as many start poses as followers.
pub fn simulate_fleet<F>(
    followers: &mut [PathFollower],
    starts: &[Pose],
    settings: &SimSettings,
    coupling: F,
) -> Result<(Vec<SimLog>, StopReason)>
where
    F: FnMut(&mut [Command]),
{
    let capacity = ((settings.max_time / settings.period).ceil() as usize).min(1 << 16);
    let mut records: Vec<Vec<Record>> = (0..followers.len())
        .map(|_| Vec::with_capacity(capacity))
        .collect();
    let (ends, reason) = run(followers, starts, settings, coupling, |i, r| {
        records[i].push(*r)
    })?;
    let logs = ends
        .into_iter()
        .zip(records)
        .map(|((end, summary), records)| SimLog {
            records,
            final_pose: end.pose,
            arrival: end.stopped,
            summary,
        })
        .collect();
    Ok((logs, reason))
}

/// Where one robot ended.
struct End {
    pose: Pose,
    stopped: Option<f64>,
}

/// What a run keeps of each robot between ticks: its pose, its last command, its summary and
/// when it stopped. The one state of both simulation loops (this module's and the event
/// scenarios').
pub(crate) struct Robots {
    pub poses: Vec<Pose>,
    pub previous: Vec<Option<Command>>,
    pub summaries: Vec<SimSummary>,
    pub stopped: Vec<Option<f64>>,
}

impl Robots {
    pub(crate) fn new(starts: &[Pose]) -> Self {
        let n = starts.len();
        Robots {
            poses: starts.to_vec(),
            previous: vec![None; n],
            summaries: vec![SimSummary::new(); n],
            stopped: vec![None; n],
        }
    }

    /// Applies `commands[j]` to robot `active[j]` for one period from `t`: each robot's
    /// record (the state at `t`) to `sink`, then its summary, its odometer and its pose after
    /// the hold.
    pub(crate) fn apply<S: FnMut(usize, &Record)>(
        &mut self,
        followers: &mut [PathFollower],
        (active, commands): (&[usize], &[Command]),
        (t, period): (f64, f64),
        sink: &mut S,
    ) {
        for (&i, &cmd) in active.iter().zip(commands) {
            let (follower, pose) = (&mut followers[i], &mut self.poses[i]);
            let record = Record {
                t,
                pose: *pose,
                travel: follower.travel(),
                command: cmd,
            };
            self.summaries[i].add(&cmd, self.previous[i].as_ref(), period);
            self.previous[i] = Some(cmd);
            follower.advance(&cmd, period);
            *pose = hold(follower.robot(), pose, cmd.u, period);
            sink(i, &record);
        }
    }

    /// Finishes every robot's summary at `end_time`; whether all arrived.
    pub(crate) fn finish(
        &mut self,
        followers: &[PathFollower],
        end_time: f64,
        settings: &SimSettings,
    ) -> bool {
        let mut all_arrived = true;
        for (i, f) in followers.iter().enumerate() {
            let summary = &mut self.summaries[i];
            summary.finish(
                f.path().as_ref(),
                &self.poses[i],
                self.stopped[i],
                end_time,
                settings,
            );
            all_arrived &= summary.arrived;
        }
        all_arrived
    }
}

/// What a tick does for the robots besides following their laws ([`Hook`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TickPlan {
    /// Every robot stands this tick (a wait at a stop).
    pub standing: bool,
    /// A robot whose law is over before the path's end stands instead of stopping (the law
    /// stops for a wait).
    pub stand_when_over: bool,
}

/// A run's per-tick hook: the event scenarios' events, re-times and waits. Plain runs have
/// none ([`NoHook`]).
pub(crate) trait Hook {
    /// Before tick `t`'s commands: may change the followers' laws and limits, move the robots
    /// (a push), and move the time limit `steps` (in ticks); says how the robots move.
    fn before(
        &mut self,
        t: f64,
        followers: &mut [PathFollower],
        robots: &mut Robots,
        steps: &mut usize,
    ) -> Result<TickPlan>;

    /// After the commands at `t`: `ready` when every robot still moving stands at the end of
    /// a law that is over (`moving` when any is).
    fn after(&mut self, _t: f64, _ready: bool, _moving: bool, _steps: &mut usize) {}

    /// Changes the commands of the robots still moving before they are applied.
    fn couple(&mut self, commands: &mut [Command]);
}

/// No events: the robots follow their laws, with `coupling` between their commands.
struct NoHook<F>(F);

impl<F: FnMut(&mut [Command])> Hook for NoHook<F> {
    fn before(
        &mut self,
        _t: f64,
        _followers: &mut [PathFollower],
        _robots: &mut Robots,
        _steps: &mut usize,
    ) -> Result<TickPlan> {
        Ok(TickPlan::default())
    }

    fn couple(&mut self, commands: &mut [Command]) {
        (self.0)(commands)
    }
}

/// Zero wheel speeds, as the last command but standing.
fn standing_command(previous: Option<&Command>) -> Command {
    let mut cmd = previous.copied().unwrap_or_default();
    cmd.u = crate::robot::WheelSpeeds::default();
    cmd.unscaled = crate::robot::WheelSpeeds::default();
    cmd.speed = 0.0;
    cmd.gamma = 1.0;
    cmd
}

/// The one simulation loop, for plain runs and event scenarios alike: each tick the `hook`
/// first, then every robot still moving follows its law (or stands, as the hook says), then
/// the commands are coupled and applied, each record to `sink`. The followers are as the
/// caller set them up; `robots` start where they are. Returns when every robot stopped or
/// at the time limit (which the hook may move): whether it timed out, and the end time.
pub(crate) fn run_ticks<H: Hook, S: FnMut(usize, &Record)>(
    followers: &mut [PathFollower],
    robots: &mut Robots,
    settings: &SimSettings,
    hook: &mut H,
    mut sink: S,
) -> Result<(bool, f64)> {
    let n = followers.len();
    let mut steps = (settings.max_time / settings.period).ceil() as usize;
    let mut active: Vec<usize> = Vec::with_capacity(n);
    let mut commands: Vec<Command> = Vec::with_capacity(n);
    let mut timed_out = true;
    let mut k = 0;
    while k < steps {
        let t = k as f64 * settings.period;
        k += 1;
        let plan = hook.before(t, followers, robots, &mut steps)?;
        active.clear();
        commands.clear();
        let mut ready = true;
        for (i, f) in followers.iter_mut().enumerate() {
            if robots.stopped[i].is_some() {
                continue;
            }
            if plan.standing {
                active.push(i);
                commands.push(standing_command(robots.previous[i].as_ref()));
                continue;
            }
            let cmd = f.command(t, &robots.poses[i], settings.period);
            let over = f.law_is_over(t, &cmd, settings.period);
            let at_end = cmd.s >= f.path().length() - settings.end_tolerance;
            if over && !at_end && plan.stand_when_over {
                active.push(i);
                commands.push(standing_command(robots.previous[i].as_ref()));
                continue;
            }
            if at_end || over {
                robots.stopped[i] = Some(t);
                continue;
            }
            ready = false;
            active.push(i);
            commands.push(cmd);
        }
        hook.after(t, ready, !active.is_empty(), &mut steps);
        if active.is_empty() {
            timed_out = false;
            break;
        }
        hook.couple(&mut commands);
        robots.apply(
            followers,
            (&active, &commands),
            (t, settings.period),
            &mut sink,
        );
    }
    Ok((timed_out, steps as f64 * settings.period))
}

/// Plain runs: the followers reset and started at `starts`, `coupling` between their commands.
fn run<F, S>(
    followers: &mut [PathFollower],
    starts: &[Pose],
    settings: &SimSettings,
    coupling: F,
    sink: S,
) -> Result<(Vec<(End, SimSummary)>, StopReason)>
where
    F: FnMut(&mut [Command]),
    S: FnMut(usize, &Record),
{
    settings.validate()?;
    if starts.len() != followers.len() {
        return Err(Error::LengthMismatch {
            field: "starts",
            expected: followers.len(),
            got: starts.len(),
        });
    }
    for s in starts {
        Pose::new(s.x, s.y, s.heading)?;
    }
    let n = followers.len();
    let mut robots = Robots::new(starts);
    for f in followers.iter_mut() {
        f.reset();
    }
    let (timed_out, end_time) = run_ticks(
        followers,
        &mut robots,
        settings,
        &mut NoHook(coupling),
        sink,
    )?;
    let all_arrived = robots.finish(followers, end_time, settings);
    let ends = (0..n)
        .map(|i| {
            (
                End {
                    pose: robots.poses[i],
                    stopped: robots.stopped[i],
                },
                robots.summaries[i],
            )
        })
        .collect();
    Ok((ends, StopReason::of(timed_out, all_arrived)))
}
