//! Simulation under zero-order hold, integrated exactly.
//!
//! Over one control period the wheel speeds are constant, so the body-frame velocity
//! $(v_f, v_l)$ and the turn rate $\omega$ are constant (eq. 1), and the motion is a circular
//! arc (or a line). With $\Delta = \omega\,\delta t$ and $\bar\beta = \beta + \Delta/2$:
//! $$\Delta X = \delta t\,\operatorname{sinc}(\Delta/2)\,(v_f\cos\bar\beta - v_l\sin\bar\beta),\quad
//! \Delta Y = \delta t\,\operatorname{sinc}(\Delta/2)\,(v_f\sin\bar\beta + v_l\cos\bar\beta),\quad
//! \Delta\beta = \Delta,$$
//! exact for any period and free of cancellation as $\omega \to 0$.
//!
//! Several robots run on one clock; a coupling hook sees all their commands of a tick before
//! they are applied (e.g. [`shared_gamma`], which keeps a carried rod rigid).

use crate::controller::{Command, PathFollower};
use crate::error::{positive, Error, Result};
use crate::robot::{Robot, WheelSpeeds};
use crate::steering::Pose;

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Control period $\delta t$ (s). Default 1 ms.
    pub period: f64,
    /// Stop after this time (s). Default 600.
    pub max_time: f64,
    /// A robot has arrived when its projection is within this distance of the path's end (m).
    /// Default 1e-6.
    pub end_tolerance: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            period: 1e-3,
            max_time: 600.0,
            end_tolerance: 1e-6,
        }
    }
}

impl SimSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for any of the three.
    pub fn validate(&self) -> Result<()> {
        positive("period", self.period)?;
        positive("max_time", self.max_time)?;
        positive("end_tolerance", self.end_tolerance)?;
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
    /// The command applied over $[t, t + \delta t)$.
    pub command: Command,
}

/// Why a simulation stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// Every robot's projection reached the end of its path, or its speed law ran out (see
    /// [`crate::SpeedLaw::is_over`]): a refined law ends where the closed-loop geometry
    /// predicts the end, which a sampled controller reaches to within a fraction of a
    /// millimetre.
    Arrived,
    /// The time limit came first.
    TimeLimit,
}

/// The log of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SimLog {
    /// One record per tick until the robot arrived.
    pub records: Vec<Record>,
    /// The final pose.
    pub final_pose: Pose,
    /// Time of arrival, if it arrived.
    pub arrival: Option<f64>,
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

/// Simulates one follower from `start` until it arrives or the time limit.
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

/// Simulates several followers on one clock. Before each tick's commands are applied,
/// `coupling` may change them (only the commands of robots still moving are passed).
/// A robot that has arrived stops and is no longer logged.
///
/// # Errors
/// Invalid settings or start poses, or as many start poses as followers.
pub fn simulate_fleet<F>(
    followers: &mut [PathFollower],
    starts: &[Pose],
    settings: &SimSettings,
    mut coupling: F,
) -> Result<(Vec<SimLog>, StopReason)>
where
    F: FnMut(&mut [Command]),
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
    let steps = (settings.max_time / settings.period).ceil() as usize;
    let mut poses = starts.to_vec();
    let mut logs: Vec<SimLog> = starts
        .iter()
        .map(|&p| SimLog {
            records: Vec::with_capacity(steps.min(1 << 16)),
            final_pose: p,
            arrival: None,
        })
        .collect();
    for f in followers.iter_mut() {
        f.reset();
    }
    let mut commands = vec![Command::default(); n];
    let mut active: Vec<usize> = Vec::with_capacity(n);
    let mut moving: Vec<Command> = Vec::with_capacity(n);
    for k in 0..steps {
        let t = k as f64 * settings.period;
        active.clear();
        moving.clear();
        for i in 0..n {
            if logs[i].arrival.is_some() {
                continue;
            }
            let cmd = followers[i].command(t, &poses[i], settings.period);
            let len = followers[i].path().length();
            let stopped = followers[i].law_is_over(t, &cmd, settings.period);
            if cmd.s >= len - settings.end_tolerance || stopped {
                logs[i].arrival = Some(t);
                continue;
            }
            commands[i] = cmd;
            active.push(i);
            moving.push(cmd);
        }
        if active.is_empty() {
            for (log, p) in logs.iter_mut().zip(&poses) {
                log.final_pose = *p;
            }
            return Ok((logs, StopReason::Arrived));
        }
        coupling(&mut moving);
        for (j, &i) in active.iter().enumerate() {
            let cmd = moving[j];
            logs[i].records.push(Record {
                t,
                pose: poses[i],
                command: cmd,
            });
            followers[i].advance(&cmd, settings.period);
            poses[i] = hold(followers[i].robot(), &poses[i], cmd.u, settings.period);
        }
    }
    for (log, p) in logs.iter_mut().zip(&poses) {
        log.final_pose = *p;
    }
    Ok((logs, StopReason::TimeLimit))
}
