//! What a refinement answers: the objective it solved for, how the solver finished, the
//! report measured on the dense resampling between the nodes, and the refined law.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::timing::RefinedTiming;
use crate::compatibility::SufficientBound;
use crate::timing::{SpeedLaw, SpeedSource, TimingLaw};
use crate::warning::Warning;

/// What to optimise. Desired laws are timing laws along the *path* (arc length of the
/// robot's projection), as a user states them.
#[derive(Debug, Clone, Copy)]
pub enum Objective<'a> {
    /// Minimum time.
    TimeOptimal,
    /// Closest to the desired schedule.
    MinimalWarp(&'a dyn TimingLaw),
    /// Eq. (15) as a time scaling of the desired law.
    GlobalRescale(&'a dyn TimingLaw, SufficientBound),
    /// $v = \min(v_d, v_{\max})$, what the online $\gamma$ of eq. (18) does.
    OnlineGamma(&'a dyn TimingLaw),
}

/// Which objective: what a law was computed for, and what a problem file asks for (its
/// `objective` key, in snake case).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveKind {
    /// Minimum time.
    #[default]
    TimeOptimal,
    /// Closest to the desired schedule.
    MinimalWarp,
    /// Eq. (15) as a time scaling (a problem file uses the tight disc bound).
    GlobalRescale,
    /// The online scaling of eq. (18).
    OnlineGamma,
    /// The steady lap of a closed track: the time-optimal lap that starts and ends at the same
    /// speed, as every lap after the first of a long run does (a problem file's objective,
    /// solved as [`Objective::TimeOptimal`] with those boundary speeds).
    FlyingLap,
}

impl Objective<'_> {
    /// Its kind.
    pub fn kind(&self) -> ObjectiveKind {
        match self {
            Objective::TimeOptimal => ObjectiveKind::TimeOptimal,
            Objective::MinimalWarp(_) => ObjectiveKind::MinimalWarp,
            Objective::GlobalRescale(..) => ObjectiveKind::GlobalRescale,
            Objective::OnlineGamma(_) => ObjectiveKind::OnlineGamma,
        }
    }
}

/// How the solver finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// Computed in closed form or by the exact reachability pass.
    Exact,
    /// Clarabel: solved to its tolerances.
    Solved,
    /// Clarabel: solved to reduced accuracy; or the minimal warp's sequence of QPs under an
    /// acceleration limit stopped before it settled (a warning says why). The law still
    /// meets the limits.
    AlmostSolved,
}

/// Solver status, iterations and time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverInfo {
    /// How it finished.
    pub status: SolveStatus,
    /// Interior-point iterations (0 for exact methods).
    pub iterations: u32,
    /// Wall time of the solve (s).
    pub seconds: f64,
}

/// Deviation of the node times from the desired schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScheduleDeviation {
    /// Root mean square of $\tau_i - t_i$ over the nodes (s): the node part of the
    /// minimal-warp objective.
    pub rms: f64,
    /// Largest $|\tau_i - t_i|$ (s).
    pub max: f64,
}

/// What the refined law achieves, measured on the dense resampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Duration of the law (s).
    pub duration: f64,
    /// Largest wheel speed $\max|u_i|$ on the dense resampling.
    pub max_wheel_speed: f64,
    /// Largest wheel acceleration on the dense resampling, when it is limited.
    pub max_wheel_accel: Option<f64>,
    /// $\max(0, \max|u_i|/U_m - 1)$: relative excess over the user's speed limit.
    pub speed_excess: f64,
    /// Relative excess over the acceleration limit, when limited.
    pub accel_excess: Option<f64>,
    /// Deviation from the desired schedule, when there is one.
    pub schedule_deviation: Option<ScheduleDeviation>,
    /// The last solve.
    pub solver: SolverInfo,
    /// Solves run (more than one only with `strict`).
    pub rounds: usize,
    /// Everything from the grid to the report (s).
    pub total_seconds: f64,
    /// Things the user should know.
    pub warnings: Vec<Warning>,
}

/// A refined timing law and its report.
#[derive(Debug, Clone)]
pub struct Refined {
    /// The objective.
    pub objective: ObjectiveKind,
    /// The law over the travelled distance.
    pub timing: Arc<RefinedTiming>,
    /// What it achieves.
    pub report: Report,
    pub(super) path_s: Vec<f64>,
}

impl Refined {
    /// The law as the controller takes it: by distance travelled.
    pub fn speed_law(&self) -> SpeedLaw {
        SpeedLaw::new(self.timing.clone(), SpeedSource::Travel)
    }

    /// Arc length of the path (at the robot's projection) at each node.
    pub fn path_arc_lengths(&self) -> &[f64] {
        &self.path_s
    }
}
