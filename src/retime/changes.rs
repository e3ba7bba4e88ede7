//! What a re-time is asked and what it answers: where the robot is on its law, the limit
//! changes, speed zones and stop in force, and the re-timed law with where each took effect.

use serde::{Deserialize, Serialize};
use std::sync::Arc;

use crate::refine::results::SolverInfo;
use crate::refine::timing::RefinedTiming;
use crate::timing::TimingLaw;

/// Where the robot is on its law: the distance it has travelled (the geometry's $\sigma$, the
/// follower's odometer) and its speed $\dot\sigma$ there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetimeState {
    /// Travelled distance $\sigma$ (m).
    pub travel: f64,
    /// Speed $\dot\sigma$ (m/s), at least 0.
    pub speed: f64,
    /// The time now on the schedule's clock (s): since the law's start, waits included. Only
    /// a re-timer that keeps a schedule ([`Goal::Schedule`]) reads it; 0 by default.
    #[serde(default)]
    pub time: f64,
}

impl RetimeState {
    /// At travelled distance `travel` with speed `speed`, at time 0.
    pub fn new(travel: f64, speed: f64) -> Self {
        RetimeState {
            travel,
            speed,
            time: 0.0,
        }
    }

    /// This state at time `time` on the schedule's clock.
    pub fn at_time(self, time: f64) -> Self {
        RetimeState { time, ..self }
    }
}

/// What a re-time minimises.
#[derive(Debug, Clone, Default)]
pub enum Goal {
    /// The time-optimal law: the rest of the path as fast as the limits allow.
    #[default]
    Fastest,
    /// Keep to a schedule: the minimal warp of its times (as
    /// [`Objective::MinimalWarp`](crate::refine::Objective::MinimalWarp) offline) from the
    /// robot's state at [`RetimeState::time`], so that a robot held or slowed catches up as
    /// fast as the limits allow and then keeps to it. The schedule gives the time at each
    /// path arc length (for a [`SharedRetimer`](crate::retime::SharedRetimer), at each value
    /// of the common parameter), from 0 at the start.
    Schedule(Arc<dyn TimingLaw>),
}

/// New wheel limits from a travelled distance on (the margin of the refiner's limits applies
/// to them too).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitChange {
    /// Travelled distance from which the limits hold (m).
    pub from: f64,
    /// $U_m$ from there on (rad/s).
    pub wheel_speed: f64,
    /// $A_m$ from there on (rad/s^2); `None` keeps the one in force.
    #[serde(default)]
    pub wheel_accel: Option<f64>,
}

/// A largest CoM speed over a range of travelled distance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedZone {
    /// Start of the zone (travelled distance, m).
    pub from: f64,
    /// End of the zone (m), above `from`.
    pub to: f64,
    /// Largest speed $\dot\sigma$ in the zone (m/s).
    pub speed: f64,
}

/// What has changed since the re-timer's problem, all by travelled distance. Borrowed slices,
/// so a control loop keeps its own buffers and a re-time allocates nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Changes<'a> {
    /// Limit changes, in increasing order of `from`; each holds until the next.
    pub limits: &'a [LimitChange],
    /// Speed zones (they may overlap: the lowest speed holds).
    pub zones: &'a [SpeedZone],
    /// Be at rest at or before this travelled distance (at once, as early as the
    /// acceleration limit allows, if it is behind the robot). The law ends there.
    pub stop: Option<f64>,
}

impl<'a> Changes<'a> {
    /// These changes with the limit changes `limits`.
    pub fn with_limits(self, limits: &'a [LimitChange]) -> Self {
        Changes { limits, ..self }
    }

    /// These changes with the speed zones `zones`.
    pub fn with_zones(self, zones: &'a [SpeedZone]) -> Self {
        Changes { zones, ..self }
    }

    /// These changes with a stop at or before travelled distance `at`.
    pub fn with_stop(self, at: f64) -> Self {
        Changes {
            stop: Some(at),
            ..self
        }
    }
}

/// A request and where it was met.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// The travelled distance asked for (m).
    pub requested: f64,
    /// Where it holds in the law (m): at or before `requested` when it could be met there.
    pub at: f64,
}

impl Placement {
    /// Whether the request was met where it was asked for.
    pub fn honoured(&self) -> bool {
        self.at <= self.requested
    }
}

/// A re-timed law for the rest of the path, borrowed from the [`Retimer`](crate::retime::Retimer)'s buffers.
#[derive(Debug, Clone, Copy)]
pub struct Retimed<'r> {
    /// Nodes: the current travelled distance, then the grid's nodes ahead (m).
    pub nodes: &'r [f64],
    /// Squared speeds $\dot\sigma^2$ at the nodes; the path acceleration is constant between.
    pub squared_speeds: &'r [f64],
    /// Times at the nodes from now (s).
    pub times: &'r [f64],
    /// The stop asked for and where the law stops (its last node), if one was asked.
    pub stop: Option<Placement>,
    /// Where the earliest limit change or zone was asked to start and where it starts, when
    /// the robot could not meet it there.
    pub limits_from: Option<Placement>,
    /// When the robot is faster than the limits allow even where nothing changed (pushed
    /// onto a loop whose wheels turn faster): from its state (`requested`) the law brakes as
    /// hard as the acceleration limit allows (harder where even that cannot bring it within
    /// the limits in time), its wheel speeds over the limit, until `at`, from where it keeps
    /// every limit.
    pub overspeed: Option<Placement>,
    /// The pass's status, iterations and time.
    pub solver: SolverInfo,
}

impl Retimed<'_> {
    /// Time from now to the law's end (s).
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// The speed $\dot\sigma$ at travelled distance `travel`, within the law's nodes.
    pub fn speed_at(&self, travel: f64) -> f64 {
        let i = crate::intervals::interval(self.nodes, |&x| x <= travel);
        let f = ((travel - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i])).clamp(0.0, 1.0);
        let b = (1.0 - f) * self.squared_speeds[i] + f * self.squared_speeds[i + 1];
        b.max(0.0).sqrt()
    }

    /// The law as a [`RefinedTiming`] over absolute travelled distance, for the path follower
    /// ([`crate::timing::SpeedSource::Travel`]). Allocates: call it outside the control loop's hot
    /// path, or read the slices.
    pub fn to_timing(&self) -> RefinedTiming {
        RefinedTiming::from_squared_speeds(self.nodes.to_vec(), self.squared_speeds)
    }
}
