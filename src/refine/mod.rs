//! Time-warp refinement: a timing law along the closed loop that keeps every wheel within
//! its speed (and optionally acceleration) limit, by convex optimisation.
//!
//! # The problem
//! The closed-loop geometry ([`ClosedLoopGeometry`]) gives, along the distance travelled
//! $\sigma$, the wheel path $q^\prime(\sigma) = B_V(\beta(\sigma))^{-1}(\cos\theta_c, \sin\theta_c)$ and
//! its derivative $q^{\prime\prime}(\sigma)$, analytically. Any timing $\sigma(t)$ then gives the wheel
//! speeds and accelerations exactly,
//! $$u = \dot\sigma\thinspace q^\prime(\sigma), \qquad \dot u = \ddot\sigma\thinspace q^\prime(\sigma) + \dot\sigma^2 q^{\prime\prime}(\sigma).$$
//! With the sign law, where the direction chatters between $\theta_t \pm \eta$, every
//! constraint is imposed for both directions. With $b = \dot\sigma^2$ and $a = \ddot\sigma$
//! (Verscheure et al. 2009) the speed limit $|u_i| \le U_m$ is a bound $b \le \bar b(\sigma)$
//! and the acceleration limit $|\dot u_i| \le A_m$ is linear in $(a, b)$. Limits are
//! tightened by a safety margin (default 0.5 %) so that what happens between grid nodes and
//! under the zero-order hold of a real controller stays inside the true limits.
//!
//! # Objectives ([`Objective`])
//! 1. **TimeOptimal**: the fastest law, rest to rest (or between given boundary speeds) with
//!    an acceleration limit, free ends without one. Default solver: the O(N) reachability
//!    pass (backward controllable sets, greedy forward pass, each stage's 2-variable linear
//!    program solved exactly); reference: the SOCP of Verscheure et al. on Clarabel.
//! 2. **MinimalWarp**: node times $\tau_i$ as close as the limits allow to the desired
//!    schedule $t_i$ (least squares, optional smoothness weight on the warp rate), subject to
//!    $\tau_{i+1} - \tau_i \ge \Delta_i/\bar v_i$; a QP on Clarabel. It slows down only where
//!    the limits force it and catches up where there is slack, which the online $\gamma$ of
//!    eq. (18) cannot. With speed limits only the law holds one speed per segment. With an
//!    acceleration limit the node times are convex functions of the squared speeds, not
//!    variables, and the least-squares objective is not convex: a short Gauss-Newton
//!    sequence of QPs with a line search (each round lowering the objective, every law
//!    admissible; see the convex module) solves it, with rest (or the given boundary speeds)
//!    at the ends as for the fastest law.
//! 3. **GlobalRescale**: eq. (15) as a time scaling of the desired law, with the paper's or the
//!    tight bound; **OnlineGamma**: $v = \min(v_d, v_{\max})$, what eq. (18) does online. Both
//!    are baselines in the same output type.
//!
//! # Output
//! A [`Refined`]: the timing law ([`RefinedTiming`], a [`TimingLaw`] over $\sigma$, and
//! [`Refined::speed_law`] for the controller) and a [`Report`] whose wheel speeds and
//! accelerations are measured on a dense resampling between the nodes (at least ten points
//! per segment), not only at the nodes. With `strict`, limits are tightened and the problem
//! solved again until that resampling shows no excess at all.
//!
//! # Closed-loop guarantee
//! Fed to the [`crate::PathFollower`] by distance travelled ([`Refined::speed_law`]), a refined
//! law needs no online scaling: $\gamma = 1$ at every tick. What this rests on, and what is
//! tested:
//! 1. the geometry is timing-independent, so the law's wheel speeds are the controller's;
//! 2. the grid has nodes at every corner (where the law stops if the acceleration is limited)
//!    and every break of the geometry (layer edges, the start of sliding), and the node
//!    bounds are the least over the dense samples of the adjacent segments;
//! 3. just before the sign law starts sliding both chattering directions are constrained,
//!    since a sampled controller may start chattering a little early;
//! 4. the margin covers the zero-order hold: the sampled sign law's chattering drifts the
//!    heading from the sliding average by a term that grows faster than
//!    $v\thinspace \delta t/(L\sin\phi)$. The property test holds $\gamma = 1$ for random robots and
//!    paths at $v\thinspace \delta t \le 5\cdot10^{-4} L\sin\phi$; the Section V robot at 1 kHz
//!    ($v\thinspace \delta t \approx 0.012\thinspace L\sin\phi$) holds it too. Faster holds call for a larger margin
//!    or the boundary layer;
//! 5. the start is well conditioned. The heading's equilibrium $\beta = \theta_c$ is unstable:
//!    from a narrow band of start headings the heading stays near it along much of the path,
//!    and any perturbation, the hold's or a real robot's, grows by up to
//!    $e^{\sigma/(L\sin\phi)}$. No offline law is robust there. The property test measures
//!    the amplification of a start-heading error with a second geometry and leaves out starts
//!    above 100, where a start heading a few hundredths of a radian away would follow
//!    another law.
//!
//! # Optimality of the reachability pass
//! The greedy forward pass is exactly optimal when every bound that decides its choice rises
//! with the current state (the greedy sequence then dominates every feasible one; proof in
//! the reachability module). Where a wheel nearly stops in a heading transient a falling
//! bound can decide it; the pass then solves a window of a few dozen nodes around that stage
//! exactly (the window's time-optimal problem with its entry at most the greedy state and its
//! exit in the controllable set, by a primal-dual interior-point method on the problem's
//! tridiagonal structure, `banded`) and splices it in when the window enters at the greedy
//! state and leaves at the top of the controllable set, which certifies the splice (see
//! `windowed`); the window grows until it does (threefold in distance, so that a graded grid,
//! dense in the transient, grows it as a uniform one would). The law is the optimum of the discretised problem from any
//! start, at nearly O(N): status `Exact` when no window was needed, `Solved` otherwise. From a
//! steady start on the path no wheel stops and the pass certifies itself.
//!
//! # References
//! D. Verscheure, B. Demeulenaere, J. Swevers, J. De Schutter, M. Diehl, "Time-optimal path
//! tracking for robots: a convex optimization approach", IEEE TAC 54(10), 2009.
//! H. Pham, Q.-C. Pham, "A new approach to time-optimal path parameterization based on
//! reachability analysis", IEEE T-RO 34(3), 2018.

mod banded;
mod convex;
mod discretise;
mod grid;
mod problem;
mod reachability;
mod retime;
mod shared;
mod timing;

use std::borrow::Cow;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use retime::{
    Changes, LimitChange, Placement, RetimeState, Retimed, Retimer, SharedRetimer, SpeedZone,
    Splice,
};
pub use shared::{
    shared_time_optimal, SharedMember, SharedRefined, SharedSettings, MAX_SHARED_SEGMENTS,
};
pub use timing::RefinedTiming;

use crate::compatibility::SufficientBound;
use crate::error::{finite, positive, Error, Result, SolverStatus, Why};
use crate::geometry::ClosedLoopGeometry;
use crate::reachable::ReachableSet;
use crate::steering::Switching;
use crate::timing::{SpeedLaw, SpeedSource, TimingLaw};
use crate::warning::Warning;
use discretise::{discretise, Discretisation};
use problem::{segment_extremes, until_within, Ends, Point, Stage, NODE_ROWS};
use reachability::{Lean, Workspace};

/// Default safety margin on the limits: 0.5 %.
pub const DEFAULT_MARGIN: f64 = 0.005;

/// Most solves `strict` runs by default (one robot or a shared warp).
pub(crate) const DEFAULT_MAX_ROUNDS: usize = 30;

/// A relative excess over a limit at or below this is rounding, not an excess: the dense
/// report evaluates the law at points other than the nodes the solver held, and a quantity
/// computed two ways differs by a few units in the last place.
pub const ROUNDING_EXCESS: f64 = 1e-12;

/// Wheel limits.
///
/// # Examples
/// ```
/// use diffdrive_refine::Limits;
/// let l = Limits::new(10.0).with_accel(40.0);
/// assert_eq!((l.wheel_speed, l.wheel_accel, l.margin), (10.0, Some(40.0), 0.005));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// $U_m$, the largest wheel angular speed (rad/s).
    pub wheel_speed: f64,
    /// $A_m$, the largest wheel angular acceleration (rad/s^2), if limited.
    pub wheel_accel: Option<f64>,
    /// Safety margin: the limits are tightened by this fraction. Default 0.5 %.
    pub margin: f64,
}

impl Limits {
    /// Speed limit `wheel_speed`, no acceleration limit, the default margin.
    pub fn new(wheel_speed: f64) -> Self {
        Limits {
            wheel_speed,
            wheel_accel: None,
            margin: DEFAULT_MARGIN,
        }
    }

    /// The same with an acceleration limit.
    pub fn with_accel(self, wheel_accel: f64) -> Self {
        Limits {
            wheel_accel: Some(wheel_accel),
            ..self
        }
    }

    /// Checks the limits.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a limit, [`Error::OutOfRange`] for a margin outside [0, 1).
    pub fn validate(&self) -> Result<()> {
        crate::error::scale("limits.wheel_speed", self.wheel_speed)?;
        if let Some(a) = self.wheel_accel {
            crate::error::scale("limits.wheel_accel", a)?;
        }
        finite("limits.margin", self.margin)?;
        if !(0.0..1.0).contains(&self.margin) {
            return Err(Error::OutOfRange {
                field: "limits.margin",
                range: "[0, 1)",
                value: self.margin,
                note: "",
            });
        }
        Ok(())
    }

    /// The limits the solvers hold: wheel speed and acceleration shrunk by the margin.
    pub(crate) fn margined(&self) -> (f64, Option<f64>) {
        let keep = 1.0 - self.margin;
        (self.wheel_speed * keep, self.wheel_accel.map(|a| a * keep))
    }

    /// Relative excess of a largest wheel speed and acceleration over the limits (0 within
    /// them; no acceleration excess without an acceleration limit).
    pub(crate) fn excess(&self, max_speed: f64, max_accel: f64) -> (f64, Option<f64>) {
        let over = |x: f64, limit: f64| (x / limit - 1.0).max(0.0);
        (
            over(max_speed, self.wheel_speed),
            self.wheel_accel.map(|a| over(max_accel, a)),
        )
    }
}

/// CoM speeds at the two ends. `None`: at rest when the acceleration is limited, free
/// otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    /// Speed at the start (m/s).
    pub start_speed: Option<f64>,
    /// Speed at the end (m/s).
    pub end_speed: Option<f64>,
}

/// The grid in travelled distance.
#[derive(Debug, Clone, PartialEq)]
pub enum Grid {
    /// `N` segments of equal length, `N + 1` nodes.
    Uniform(usize),
    /// `N` segments (the default). Under an acceleration limit the node density is
    /// proportional to $\min(\tfrac12 + \tfrac12\sqrt{w}/\overline{\sqrt w},\ 2)$ with
    /// $w = |\psi^{\prime\prime}| + \psi^{\prime 2}$, $\psi^\prime$ the turning rate of the commanded
    /// direction in the body frame: at least half the uniform density everywhere, up to four
    /// times the least where the heading turns fastest. A segment's constant path
    /// acceleration can only take the least of what the limit allows over it, which loses
    /// time in proportion to the segment's length squared times how fast that allowance
    /// changes; through a heading transient this grid makes the duration's error about 3x
    /// smaller than a uniform grid's at the same `N` (2.4e-4 against 6.6e-4 at N = 1000 on
    /// the refine benches' S-curve from 0.2 rad). With speed limits alone it is uniform: the
    /// law then runs on its speed bound, second order already, and a grid dense just after a
    /// corner, which such a law takes at speed, let the sampled controller exceed the limit
    /// by more than the default margin (a uniform grid of that density does too: see the
    /// README on the hold).
    Graded(usize),
    /// The caller's nodes: from 0 to the geometry's travel, strictly increasing.
    Nodes(Vec<f64>),
}

/// How a count of grid segments is spaced (a problem file's `spacing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// [`Grid::Graded`] (default).
    #[default]
    Graded,
    /// [`Grid::Uniform`].
    Uniform,
}

impl Spacing {
    /// The grid of `segments` segments with this spacing.
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::{Grid, Spacing};
    /// assert_eq!(Spacing::default().grid(500), Grid::Graded(500));
    /// assert_eq!(Spacing::Uniform.grid(500), Grid::Uniform(500));
    /// ```
    pub fn grid(self, segments: usize) -> Grid {
        match self {
            Spacing::Graded => Grid::Graded(segments),
            Spacing::Uniform => Grid::Uniform(segments),
        }
    }
}

/// Which solver the time-optimal objective uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeOptimalSolver {
    /// The O(N) reachability pass (default). Where it cannot certify its greedy choice
    /// optimal (a wheel nearly stopping in a heading transient) it solves a window there
    /// exactly (an interior-point method on the window's tridiagonal structure) and splices
    /// it in (status `Solved`). A window spans the transient, a fixed distance: on fine grids
    /// (N = 10^5 through a boundary-layer transient) it holds thousands of nodes, at O(size)
    /// per iteration.
    #[default]
    Reachability,
    /// The Verscheure SOCP on Clarabel: the independent reference.
    Socp,
}

/// Settings of the refinement.
///
/// # Examples
/// ```
/// use diffdrive_refine::{Grid, RefineSettings, TimeOptimalSolver};
/// let s = RefineSettings::default();
/// assert_eq!(s.grid, Grid::Graded(1000));
/// assert_eq!((s.oversample, s.strict, s.smoothness), (10, false, 0.0));
/// assert_eq!(s.solver, TimeOptimalSolver::Reachability);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RefineSettings {
    /// The grid. Default 1000 graded segments ([`Grid::Graded`]).
    pub grid: Grid,
    /// Boundary speeds. Default: rest to rest with an acceleration limit, free without.
    pub boundary: Boundary,
    /// Re-solve with tightened limits until the dense resampling shows no excess, or fail
    /// with [`Error::StrictNotMet`]. The baselines are not tightened: their excess is
    /// reported, with a warning. Default off.
    pub strict: bool,
    /// Dense resampling points per segment for the report (at least 10). Default 10.
    pub oversample: usize,
    /// Most solves `strict` runs before it gives up with [`Error::StrictNotMet`] (at least 1).
    /// Default 30; one re-solve is what the measured cases need.
    pub max_rounds: usize,
    /// Solver of the time-optimal objective. Default the reachability pass.
    pub solver: TimeOptimalSolver,
    /// Weight of the warp-rate smoothness term of the minimal-warp objective. Default 0.
    pub smoothness: f64,
    /// Constrain the segments between the nodes too: node speed bounds from the dense samples
    /// of the adjacent segments, accelerations also at each segment's middle and end. Default
    /// on. Off, the constraints act at the nodes only (plain collocation, as toppra does):
    /// slightly faster laws whose dense report may then show an excess.
    pub between_nodes: bool,
    /// The control period $dt$ (s) of the controller that will follow the law, which holds
    /// each command for a period: the wheel-speed bounds cover that sampled loop, not only
    /// the curve ([`ClosedLoopGeometry::tick_inflation`]). Default $10^{-3}$, the
    /// simulator's; 0 certifies the continuous-time loop alone.
    pub period: f64,
}

/// Most grid segments: the refiner keeps about 1.4 KB per segment (ten dense samples and the
/// node's rows), so this bounds it near 300 MB.
pub const MAX_GRID: usize = 200_000;
// The errors below state it in words.
const _: () = assert!(MAX_GRID == 200_000);

impl RefineSettings {
    /// Checks the settings that do not depend on the geometry (the caller's nodes are checked
    /// against its travel by [`Refiner::new`]).
    ///
    /// # Errors
    /// A uniform grid of no segment or more than [`MAX_GRID`], `oversample` below 10,
    /// `max_rounds` of 0, a smoothness or a boundary speed that is negative or not finite; each
    /// names its field.
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::{Grid, RefineSettings};
    /// assert!(RefineSettings::default().validate().is_ok());
    /// let bad = RefineSettings { grid: Grid::Uniform(0), ..RefineSettings::default() };
    /// assert_eq!(bad.validate().unwrap_err().field(), Some("grid"));
    /// let bad = RefineSettings { max_rounds: 0, ..RefineSettings::default() };
    /// assert_eq!(bad.validate().unwrap_err().field(), Some("max_rounds"));
    /// ```
    pub fn validate(&self) -> Result<()> {
        match &self.grid {
            Grid::Uniform(n) | Grid::Graded(n) if *n < 1 => {
                return Err(Error::TooFewPoints {
                    field: "grid",
                    required: 2,
                    got: n + 1,
                })
            }
            Grid::Uniform(n) | Grid::Graded(n) if *n > MAX_GRID => {
                return Err(Error::OutOfRange {
                    field: "grid",
                    range: "[1, 200000] segments",
                    value: *n as f64,
                    note: " (the refiner keeps about 1.4 KB of memory per segment)",
                })
            }
            Grid::Nodes(nodes) if nodes.len() > MAX_GRID + 1 => {
                return Err(Error::OutOfRange {
                    field: "grid",
                    range: "[2, 200001] nodes",
                    value: nodes.len() as f64,
                    note: " (the refiner keeps about 1.4 KB of memory per segment)",
                })
            }
            _ => {}
        }
        check_oversample(self.oversample)?;
        check_rounds(self.max_rounds)?;
        check_period("period", self.period)?;
        finite("smoothness", self.smoothness)?;
        if self.smoothness < 0.0 {
            return Err(Error::NotPositive {
                field: "smoothness",
                value: self.smoothness,
            });
        }
        for (field, v) in [
            ("boundary.start_speed", self.boundary.start_speed),
            ("boundary.end_speed", self.boundary.end_speed),
        ] {
            if let Some(v) = v {
                finite(field, v)?;
                if v < 0.0 {
                    return Err(Error::NotPositive { field, value: v });
                }
            }
        }
        Ok(())
    }
}

/// A count setting's least value: `value` of `field` at least `least`, `why` saying so.
fn at_least(
    field: &'static str,
    value: usize,
    least: usize,
    range: &'static str,
    why: &'static str,
) -> Result<()> {
    if value < least {
        return Err(Error::OutOfRange {
            field,
            range,
            value: value as f64,
            note: why,
        });
    }
    Ok(())
}

/// `strict`'s solves: at least one.
pub(crate) fn check_rounds(n: usize) -> Result<()> {
    at_least("max_rounds", n, 1, "[1, inf)", " (the first solve is one)")
}

/// The dense resampling's points per segment: at least ten.
pub(crate) fn check_oversample(m: usize) -> Result<()> {
    at_least(
        "oversample",
        m,
        10,
        "[10, inf)",
        " (the report resamples at least ten points per segment)",
    )
}

impl Default for RefineSettings {
    fn default() -> Self {
        RefineSettings {
            grid: Grid::Graded(1000),
            boundary: Boundary::default(),
            strict: false,
            oversample: 10,
            max_rounds: DEFAULT_MAX_ROUNDS,
            solver: TimeOptimalSolver::Reachability,
            smoothness: 0.0,
            between_nodes: true,
            period: DEFAULT_PERIOD,
        }
    }
}

/// The control period of the simulator and the refiner's default (s).
pub const DEFAULT_PERIOD: f64 = 1e-3;

/// A control period setting: finite, in $[0, 1]$ s (a period so long that the sampled loop
/// is nothing like the controller it samples is refused by what it asks,
/// [`Error::PeriodTooLong`]).
pub(crate) fn check_period(field: &'static str, period: f64) -> Result<()> {
    finite(field, period)?;
    if !(0.0..=1.0).contains(&period) {
        return Err(Error::OutOfRange {
            field,
            range: "[0, 1] s",
            value: period,
            note: "",
        });
    }
    Ok(())
}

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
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

/// What one solve computes: the objective with the desired node times it needs.
enum Job<'d> {
    Fastest,
    Warp(&'d [f64]),
    Rescale(&'d [f64], SufficientBound),
    Gamma(&'d [f64]),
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
    /// Root mean square of $\tau_i - t_i$ over the nodes (s): the minimal-warp objective.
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
    path_s: Vec<f64>,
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

/// The refinement of one closed loop under given limits; solve it for any objective.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use diffdrive_refine::*;
/// use nalgebra::Vector2;
/// let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?);
/// let geo = ClosedLoopGeometry::new(Robot::table_i(), path, Pose::new(0.0, 0.05, 3.0)?,
///                                   SteeringSettings::default())?;
/// let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), RefineSettings::default())?;
/// let fastest = refiner.solve(Objective::TimeOptimal)?;
/// assert!(fastest.report.max_wheel_speed <= 10.0);
/// assert!(fastest.report.max_wheel_accel.is_some_and(|a| a <= 40.0));
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Refiner<'g> {
    geometry: &'g ClosedLoopGeometry,
    limits: Limits,
    settings: RefineSettings,
    sigma: Vec<f64>,
    /// Node stages, with the speed bound for the margined limit $U_m (1 - \text{margin})$,
    /// and the dense samples.
    grid: Discretisation<NODE_ROWS, 4>,
    /// The node stages' rows for the reachability pass.
    leans: Vec<Lean<NODE_ROWS>>,
    /// How the loop is sampled into rows (the sign law's chattering, the control period).
    rule: SampleRule,
    setup_seconds: f64,
}

impl<'g> Refiner<'g> {
    /// Discretises the closed loop: node and dense samples of the wheel path.
    ///
    /// # Errors
    /// Invalid limits or settings: a grid of fewer than one segment, nodes that do not start
    /// at 0, end at the geometry's travel or increase, `oversample` below 10, a negative
    /// smoothness or boundary speed.
    pub fn new(
        geometry: &'g ClosedLoopGeometry,
        limits: Limits,
        settings: RefineSettings,
    ) -> Result<Self> {
        let start = Instant::now();
        limits.validate()?;
        settings.validate()?;
        let travel = geometry.travel();
        let sigma = grid::nodes(&settings.grid, geometry, limits.wheel_accel.is_some())?;
        let gap = 1e-9 * (1.0 + travel);
        let m = settings.oversample;
        let n = sigma.len() - 1;
        // A sampled controller starts chattering when its own G first changes sign, which
        // may come a little before the geometry's switch: just before the switch both
        // directions are constrained already.
        let guard = 2.0 * travel / n as f64;
        let chatter_from = match geometry.steering().switching {
            Switching::Sign => geometry.breaks().first().map(|b| b - guard),
            Switching::BoundaryLayer(_) => None,
        };
        let rule = SampleRule {
            chatter_from,
            wheel_step: limits.margined().0 * settings.period,
        };
        let mut cursor = 0;
        let mut strain: f64 = 0.0;
        let sample = |x: f64, window: (f64, f64)| {
            let (p, s) = sample_point(geometry, rule, x, window, &mut cursor);
            strain = strain.max(s);
            Ok(p)
        };
        let stops: Vec<bool> = sigma
            .iter()
            .map(|&x| {
                limits.wheel_accel.is_some()
                    && geometry.corners().iter().any(|&c| (c - x).abs() <= gap)
            })
            .collect();
        let mut grid = discretise(&sigma, &stops, m, settings.between_nodes, sample)?;
        check_strain("period", strain, settings.period)?;
        // Not pruned: for one solve the pruning costs more than it saves.
        let leans = reachability::leans(&grid.nodes, &sigma, false);
        // The solvers take the node bounds for the margined limit.
        let um = limits.margined().0;
        for st in &mut grid.nodes {
            st.b_max *= um * um;
        }
        let refiner = Refiner {
            geometry,
            limits,
            settings,
            sigma,
            grid,
            leans,
            rule,
            setup_seconds: 0.0,
        };
        refiner.check_no_segment_between_stops()?;
        Ok(Refiner {
            setup_seconds: start.elapsed().as_secs_f64(),
            ..refiner
        })
    }

    /// Under an acceleration limit the law stops at the ends (unless given boundary speeds)
    /// and at corners; a segment with a stop at both ends cannot be crossed with a constant
    /// path acceleration, so no law exists on such a grid.
    fn check_no_segment_between_stops(&self) -> Result<()> {
        if self.limits.wheel_accel.is_none() {
            return Ok(());
        }
        let n = self.grid.nodes.len() - 1;
        let rest = |v: Option<f64>| v.is_none_or(|v| v == 0.0);
        let stops = |i: usize| {
            self.grid.nodes[i].b_max == 0.0
                || (i == 0 && rest(self.settings.boundary.start_speed))
                || (i == n && rest(self.settings.boundary.end_speed))
        };
        match (0..n).find(|&i| stops(i) && stops(i + 1)) {
            Some(_) => Err(Error::Unsupported {
                field: "grid",
                why: Why::StopsAtBothEnds,
            }),
            None => Ok(()),
        }
    }

    /// The dense samples of segment `i`, from its start to its (left) end.
    fn segment(&self, i: usize) -> impl Iterator<Item = &Point> {
        self.grid.segment(i).iter()
    }

    /// The largest wheel speed and wheel acceleration of `law` on the dense resampling, as the
    /// report measures them: for a law read back from a file.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] or [`Error::OutOfRange`] when the law's nodes are not this
    /// refiner's grid.
    pub fn measure(&self, law: &RefinedTiming) -> Result<(f64, f64)> {
        if law.nodes().len() != self.sigma.len() {
            return Err(Error::LengthMismatch {
                field: "sigma",
                expected: self.sigma.len(),
                got: law.nodes().len(),
            });
        }
        if let Some(i) = (0..self.sigma.len()).find(|&i| law.nodes()[i] != self.sigma[i]) {
            return Err(Error::OutOfRange {
                field: "sigma",
                range: "the grid of this problem (corners and breaks are nodes)",
                value: law.nodes()[i],
                note: "",
            });
        }
        let e = self.dense_extremes(law, None);
        Ok((
            e.iter().map(|x| x.0).fold(0.0, f64::max),
            e.iter().map(|x| x.1).fold(0.0, f64::max),
        ))
    }

    /// The grid.
    pub fn nodes(&self) -> &[f64] {
        &self.sigma
    }

    /// The geometry.
    pub fn geometry(&self) -> &ClosedLoopGeometry {
        self.geometry
    }

    /// Solves for `objective`.
    ///
    /// # Errors
    /// [`Error::Infeasible`] (naming the distance and path arc length where it binds) when no
    /// law meets the limits and boundary speeds; [`Error::Solver`] when Clarabel stops without
    /// a solution.
    pub fn solve(&self, objective: Objective<'_>) -> Result<Refined> {
        Ok(self.solve_scaled(objective)?.0)
    }

    /// [`solve`](Self::solve), with the acceleration scales per segment that `strict` ended
    /// with (1 where it tightened nothing).
    pub(crate) fn solve_scaled(&self, objective: Objective<'_>) -> Result<(Refined, Vec<f64>)> {
        let start = Instant::now();
        let kind = objective.kind();
        let desired = match objective {
            Objective::TimeOptimal => None,
            Objective::MinimalWarp(d)
            | Objective::GlobalRescale(d, _)
            | Objective::OnlineGamma(d) => Some(self.desired_times(d)?),
        };
        let t = desired.as_deref().unwrap_or_default();
        let job = match objective {
            Objective::TimeOptimal => Job::Fastest,
            Objective::MinimalWarp(_) => Job::Warp(t),
            Objective::GlobalRescale(_, b) => Job::Rescale(t, b),
            Objective::OnlineGamma(_) => Job::Gamma(t),
        };
        // The sampled loop is certified at the period; say where it is not.
        let mut warnings = if self.settings.period > 0.0 {
            self.geometry.uncertified()
        } else {
            vec![]
        };
        let accel_aware = matches!(
            kind,
            ObjectiveKind::TimeOptimal | ObjectiveKind::MinimalWarp
        );
        if !accel_aware && self.limits.wheel_accel.is_some() {
            warnings.push(Warning::AccelerationIgnored);
        }
        if self.limits.wheel_accel.is_none()
            && (self.settings.boundary.start_speed.is_some()
                || self.settings.boundary.end_speed.is_some())
        {
            warnings.push(Warning::BoundaryIgnored);
        }
        let (um, am) = self.limits.margined();
        // Only the laws that hold the acceleration limit can be tightened.
        let tightens = kind == ObjectiveKind::TimeOptimal || (accel_aware && am.is_some());
        let mut accel_scale = vec![1.0; self.sigma.len() - 1];
        // The previous round's law and extremes: a re-solve re-measures only what changed.
        let mut previous: Option<(RefinedTiming, Vec<(f64, f64)>)> = None;
        let measured = until_within(
            self.settings.strict && tightens,
            self.limits.wheel_accel,
            self.settings.max_rounds,
            &mut accel_scale,
            |scales| {
                let mut notes = vec![];
                let (law, info) = self.solve_once(&job, um, am, scales, &mut notes)?;
                if !law.duration().is_finite() {
                    return Err(Error::Unsupported {
                        field: "grid",
                        why: Why::StandsStill,
                    });
                }
                let per_segment = self.dense_extremes(&law, previous.as_ref());
                previous = Some((law.clone(), per_segment.clone()));
                Ok(((law, info, notes), per_segment))
            },
        )?;
        let (max_u, max_a) = measured.peaks();
        let ((law, info, mut notes), rounds) = (measured.law, measured.rounds);
        let (speed_excess, accel_excess) = self.limits.excess(max_u, max_a);
        let over =
            speed_excess > ROUNDING_EXCESS || accel_excess.is_some_and(|e| e > ROUNDING_EXCESS);
        if over && !self.settings.strict {
            notes.push(Warning::DenseExcess {
                speed_excess,
                accel_excess: accel_excess.unwrap_or(0.0),
            });
        }
        if self.settings.strict && over {
            if tightens {
                return Err(Error::StrictNotMet {
                    rounds,
                    speed_excess,
                    accel_excess: accel_excess.unwrap_or(0.0),
                });
            }
            warnings.push(Warning::StrictNotApplicable);
        }
        warnings.extend(notes);
        let schedule_deviation = desired.as_ref().map(|t| deviation(law.node_times(), t));
        let report = Report {
            duration: law.duration(),
            max_wheel_speed: max_u,
            max_wheel_accel: self.limits.wheel_accel.map(|_| max_a),
            speed_excess,
            accel_excess,
            schedule_deviation,
            solver: info,
            rounds,
            total_seconds: self.setup_seconds + start.elapsed().as_secs_f64(),
            warnings,
        };
        let refined = Refined {
            objective: kind,
            timing: Arc::new(law),
            report,
            path_s: self.grid.nodes.iter().map(|n| n.s).collect(),
        };
        Ok((refined, accel_scale))
    }

    /// The node stages, with the speed bound for the margined limit.
    pub(crate) fn stages_unscaled(&self) -> &[Stage] {
        &self.grid.nodes
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The settings.
    pub fn settings(&self) -> &RefineSettings {
        &self.settings
    }

    /// How the loop is sampled into rows.
    pub(crate) fn rule(&self) -> SampleRule {
        self.rule
    }

    /// Desired node times: the desired law's time at each node's path arc length (never
    /// decreasing, should the projection step back by rounding).
    fn desired_times(&self, desired: &dyn TimingLaw) -> Result<Vec<f64>> {
        let mut t: Vec<f64> = self
            .grid
            .nodes
            .iter()
            .map(|n| desired.time_at(n.s))
            .collect();
        for i in 1..t.len() {
            t[i] = t[i].max(t[i - 1]);
        }
        if t.iter().any(|x| !x.is_finite()) {
            return Err(Error::NotFinite {
                field: "desired timing",
                value: f64::NAN,
            });
        }
        Ok(t)
    }

    /// Node stages with the local acceleration scales: the stored ones unless `strict`
    /// tightened some (a copy of every stage per solve costs as much as a pass).
    fn stages(&self, accel_scale: &[f64]) -> Cow<'_, [Stage]> {
        if accel_scale.iter().all(|&k| k == 1.0) {
            return Cow::Borrowed(&self.grid.nodes);
        }
        Cow::Owned(
            self.grid
                .nodes
                .iter()
                .zip(accel_scale.iter().chain(std::iter::repeat(&1.0)))
                .map(|(s, &k)| Stage {
                    accel_scale: k,
                    ..*s
                })
                .collect(),
        )
    }

    /// The node stages and the squared boundary speeds (rest by default) of a problem with
    /// an acceleration limit.
    fn accel_problem(&self, accel_scale: &[f64]) -> Result<(Cow<'_, [Stage]>, Ends)> {
        let stages = self.stages(accel_scale);
        let sq = |v: Option<f64>| v.map(|x| x * x);
        let start = sq(self.settings.boundary.start_speed).or(Some(0.0));
        let end = sq(self.settings.boundary.end_speed).or(Some(0.0));
        if let Some(b0) = start.filter(|&b0| b0 > stages[0].b_max) {
            return Err(Error::BoundaryTooFast {
                field: "boundary.start_speed",
                value: b0.sqrt(),
                largest: stages[0].b_max.sqrt(),
                note: " (the wheel-speed limit at the start)",
            });
        }
        Ok((stages, (start, end)))
    }

    /// The smallest admissible speed on each segment, over its dense samples and both ends.
    fn segment_vmax(&self, um: f64) -> Vec<f64> {
        (0..self.sigma.len() - 1)
            .map(|i| {
                self.segment(i)
                    .map(|s| s.v_max() * um)
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    fn solve_once(
        &self,
        job: &Job<'_>,
        um: f64,
        am: Option<f64>,
        accel_scale: &[f64],
        notes: &mut Vec<Warning>,
    ) -> Result<(RefinedTiming, SolverInfo)> {
        let t0 = Instant::now();
        let exact = || SolverInfo {
            status: SolveStatus::Exact,
            iterations: 0,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let sigma = self.sigma.clone();
        match (job, am) {
            (Job::Fastest, Some(am)) => self.fastest_law(am, accel_scale),
            (Job::Fastest, None) => {
                // Speed limits only: the speed may jump, so each segment runs at its bound.
                let v = self.segment_vmax(um);
                Ok((RefinedTiming::new(sigma, v.clone(), v), exact()))
            }
            (Job::Warp(t), Some(am)) => self.warp_law_accel(t, am, accel_scale, notes),
            (Job::Warp(t), None) => self.warp_law(t, um),
            (Job::Gamma(t), _) => Ok((self.online_gamma_law(t, um), exact())),
            (Job::Rescale(t, bound), _) => Ok((self.rescale_law(t, um, *bound)?, exact())),
        }
    }

    /// The time-optimal law under the acceleration limit `am`.
    fn fastest_law(&self, am: f64, accel_scale: &[f64]) -> Result<(RefinedTiming, SolverInfo)> {
        let (stages, ends) = self.accel_problem(accel_scale)?;
        let solver = self.settings.solver;
        let (b, info) = time_optimal(&stages, &self.leans, &self.sigma, Some(am), ends, solver)?;
        Ok((
            RefinedTiming::from_squared_speeds(self.sigma.clone(), &b),
            info,
        ))
    }

    /// The minimal warp of the desired node times `t` under the acceleration limit `am`.
    fn warp_law_accel(
        &self,
        t: &[f64],
        am: f64,
        accel_scale: &[f64],
        notes: &mut Vec<Warning>,
    ) -> Result<(RefinedTiming, SolverInfo)> {
        let sigma = &self.sigma;
        let (stages, ends) = self.accel_problem(accel_scale)?;
        let solver = self.settings.solver;
        let fastest = time_optimal(&stages, &self.leans, sigma, Some(am), ends, solver)?.0;
        // Start from the desired speeds, clipped to the fastest law (which bounds every
        // admissible one when the pass is exact).
        let seg_speed = |i: usize| (sigma[i + 1] - sigma[i]) / (t[i + 1] - t[i]);
        let n = sigma.len() - 1;
        let initial: Vec<f64> = (0..=n)
            .map(|i| {
                let v = match i {
                    0 => seg_speed(0),
                    _ if i == n => seg_speed(n - 1),
                    _ => 0.5 * (seg_speed(i - 1) + seg_speed(i)),
                };
                (v * v).min(fastest[i])
            })
            .collect();
        let problem = convex::WarpProblem {
            stages: &stages,
            sigma,
            accel: am,
            ends,
            desired: t,
            smoothness: self.settings.smoothness,
        };
        let (b, info) = convex::minimal_warp_accel(problem, (&initial, &fastest), notes)?;
        Ok((RefinedTiming::from_squared_speeds(sigma.clone(), &b), info))
    }

    /// The minimal warp of the desired node times `t` under speed limits only: one QP.
    fn warp_law(&self, t: &[f64], um: f64) -> Result<(RefinedTiming, SolverInfo)> {
        let sigma = &self.sigma;
        let vmax = self.segment_vmax(um);
        let min_dt: Vec<f64> = (0..vmax.len())
            .map(|i| (sigma[i + 1] - sigma[i]) / vmax[i])
            .collect();
        let (tau, info) = convex::minimal_warp_qp(t, &min_dt, self.settings.smoothness)?;
        Ok((RefinedTiming::from_node_times(sigma.clone(), &tau), info))
    }

    /// What the online gamma of eq. (18) does: each segment at the slower of the desired
    /// speed and its bound.
    fn online_gamma_law(&self, t: &[f64], um: f64) -> RefinedTiming {
        let sigma = &self.sigma;
        let vmax = self.segment_vmax(um);
        let mut tau = vec![0.0; sigma.len()];
        for i in 0..vmax.len() {
            let d = sigma[i + 1] - sigma[i];
            tau[i + 1] = tau[i] + (t[i + 1] - t[i]).max(d / vmax[i]);
        }
        RefinedTiming::from_node_times(sigma.clone(), &tau)
    }

    /// Eq. (15) as a time scaling of the desired node times `t` to `bound`.
    fn rescale_law(&self, t: &[f64], um: f64, bound: SufficientBound) -> Result<RefinedTiming> {
        let sigma = &self.sigma;
        let set = ReachableSet::new(*self.geometry.robot(), um)?;
        let limit = set.bound(bound.into());
        // Segments the desired law crosses in no time (the robot reaching the path's start
        // from behind it) have no desired speed and do not count.
        let peak = (0..sigma.len() - 1)
            .filter(|&i| t[i + 1] > t[i])
            .map(|i| (sigma[i + 1] - sigma[i]) / (t[i + 1] - t[i]))
            .fold(0.0, f64::max);
        let k = limit / positive("desired peak speed", peak)?;
        // Where the desired law stands still the robot moves at the bound.
        let mut tau = vec![0.0; t.len()];
        for i in 0..t.len() - 1 {
            let d = sigma[i + 1] - sigma[i];
            tau[i + 1] = tau[i] + ((t[i + 1] - t[i]) / k).max(d / limit);
        }
        Ok(RefinedTiming::from_node_times(sigma.clone(), &tau))
    }

    /// Largest wheel speed and acceleration over the dense samples of each segment; those of
    /// `previous` (a law on the same grid and its extremes) where a segment's law is the same
    /// (its end speeds, bit for bit: a `strict` re-solve changes a few segments).
    fn dense_extremes(
        &self,
        law: &RefinedTiming,
        previous: Option<&(RefinedTiming, Vec<(f64, f64)>)>,
    ) -> Vec<(f64, f64)> {
        (0..law.segments())
            .map(|i| match previous {
                Some((old, e)) if old.segment_speeds(i) == law.segment_speeds(i) => e[i],
                _ => segment_extremes(law, i, self.segment(i)),
            })
            .collect()
    }
}

/// Squared node speeds of the time-optimal law by `solver`: the reachability pass, exact
/// everywhere (see [`windowed`]), or the SOCP.
///
/// `leans` are the stages' rows for the pass ([`reachability::leans`]), which do not depend
/// on the limits or the stages' acceleration scales.
pub(super) fn time_optimal<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    sigma: &[f64],
    am: Option<f64>,
    (start, end): Ends,
    solver: TimeOptimalSolver,
) -> Result<(Vec<f64>, SolverInfo)> {
    if solver == TimeOptimalSolver::Reachability {
        let mut ws = Workspace::default();
        let info = windowed(stages, leans, sigma, am, (start, end), &mut ws)?;
        return Ok((ws.x, info));
    }
    match convex::time_optimal_socp(stages, sigma, am, start, end) {
        Err(
            e @ Error::Solver {
                status: SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible,
                ..
            },
        ) => {
            // Clarabel's certificate says no law exists but not where: the exact pass names
            // the boundary speed that cannot be met and the largest that can.
            reachability::solve(
                stages,
                leans,
                am,
                (start, end),
                false,
                &mut Workspace::default(),
            )?;
            Err(e)
        }
        other => other,
    }
}

/// Nodes a window of the windowed solve starts with on each side of the stage it repairs.
const WINDOW_PAD: usize = 8;

/// The time-optimal law by the reachability pass, exact where its greedy choice is not
/// certified too.
///
/// Where a falling bound decides the greedy choice at stage $i$ (a wheel nearly stopping),
/// a window $[p, q]$ around it is solved exactly, with $x_p \le x^g_p$ (the greedy state,
/// which dominates every feasible one there) and $x_q$ in the controllable set $K_q$. When the
/// window's optimum has $x_p = x^g_p$ and $x_q = \max K_q$ the splice is optimal: the greedy
/// prefix dominates any feasible sequence up to $p$, the greedy pass from the top of $K_q$
/// dominates any feasible suffix, and the window's value is the least over all states that
/// can enter and leave it, so no feasible sequence is faster on any of the three parts (the
/// duration falls in every state). Otherwise the window grows on the side that failed (and
/// swallows an earlier window it reaches; at worst it becomes the whole problem), and the
/// greedy pass resumes from $q$. The windows span a heading transient, a few dozen to a few
/// hundred nodes at N = 1000 to 10000, so the solve stays nearly O(N) there.
///
/// A window is solved by the interior-point method of `banded` (O(size) per iteration, 8 to
/// 12 iterations), started from the greedy pass through the window; where that cannot start
/// (a window at a start with a fixed nonzero speed) or does not converge, by the SOCP. The
/// window's states are clamped into the pass's own constraints, node by node, so the law is
/// exactly feasible; the status is `Exact` when no window was needed, else `Solved`
/// (`AlmostSolved` when a window was solved only to Clarabel's reduced accuracy).
///
/// The squared speeds are left in `ws.x`. With no window the solve allocates nothing once
/// `ws` has grown to the problem's size; a window allocates its own small problem.
pub(crate) fn windowed<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    sigma: &[f64],
    am: Option<f64>,
    (start, end): Ends,
    ws: &mut Workspace,
) -> Result<SolverInfo> {
    let t0 = Instant::now();
    let n = stages.len() - 1;
    let mut next = reachability::solve(stages, leans, am, (start, end), true, ws)?;
    let Workspace {
        x, sets, feasible, ..
    } = ws;
    let mut iterations = 0;
    // The previous window, which a later one may have to swallow.
    let mut last: Option<(usize, usize)> = None;
    // A window solved only to reduced accuracy makes the whole law AlmostSolved.
    let mut almost = false;
    // The window and its growth measured in distance (WINDOW_PAD mean spacings on each side
    // to start with, at least that many nodes), so that a graded grid, dense in the transient
    // and sparse after it, grows its windows as a uniform grid would.
    let pad = WINDOW_PAD as f64 * (sigma[n] - sigma[0]) / n as f64;
    let back = |k: usize, d: f64| {
        sigma
            .partition_point(|&x| x < sigma[k] - d)
            .min(k.saturating_sub(1))
    };
    let ahead = |k: usize, d: f64| {
        (sigma
            .partition_point(|&x| x <= sigma[k] + d)
            .saturating_sub(1))
        .max(k + 1)
        .min(n)
    };
    while let Some(i) = next {
        let (mut p, mut q) = (
            back(i, pad).min(i.saturating_sub(WINDOW_PAD)),
            ahead(i + 1, pad).max((i + 1 + WINDOW_PAD).min(n)),
        );
        loop {
            if let Some((lp, lq)) = last {
                if p < lq {
                    p = p.min(lp);
                }
            }
            let top = sets[q].1;
            let ends = (
                if p == 0 { start } else { None },
                if q == n { end } else { None },
            );
            let (w, info) = solve_window(
                &stages[p..=q],
                &leans[p..=q],
                &sigma[p..=q],
                am,
                ends,
                (x[p], &sets[p..=q]),
                feasible,
            )?;
            iterations += info.iterations;
            almost |= info.status == SolveStatus::AlmostSolved;
            // The certificate's ends, to 1e-9 of the state: the window's states at its ends
            // are accurate far beyond that (1e-15 where the exit meets the top), and an entry
            // a few 1e-8 below the greedy state is a real one. Accepting 1e-7 spliced laws up
            // to 4.5e-8 slower than the optimum (graded grids, the SOCP proptest).
            let close = |a: f64, b: f64| a >= b - 1e-9 * b.abs() - 1e-15;
            let left = p == 0 || close(w[0], x[p]);
            let right = q == n || close(w[q - p], top);
            if left && right {
                for k in p + 1..=q {
                    let want = if k == q && q < n { top } else { w[k - p] };
                    let (st, lean) = (&stages[k - 1], &leans[k - 1]);
                    x[k] = reachability::clamp_next(st, lean, am, sets[k], x[k - 1], want);
                }
                break;
            }
            let grow = 2.0 * (sigma[q] - sigma[p]);
            if !left {
                p = back(p, grow);
            }
            if !right {
                q = ahead(q, grow);
            }
        }
        last = Some((p, q));
        next = reachability::forward(stages, leans, am, sets, x, q, true);
    }
    let status = if last.is_none() {
        SolveStatus::Exact
    } else if almost {
        SolveStatus::AlmostSolved
    } else {
        SolveStatus::Solved
    };
    Ok(SolverInfo {
        status,
        iterations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Squared node speeds of the time-optimal law on a window of `stages`, entering at most at
/// the greedy state `x0` and leaving within the last of the controllable `sets`: by the banded
/// interior-point method started from the greedy pass through the window (`feasible` is its
/// buffer), or by the SOCP where that method cannot start or converge.
fn solve_window<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    sigma: &[f64],
    am: Option<f64>,
    ends: Ends,
    (x0, sets): (f64, &[(f64, f64)]),
    feasible: &mut Vec<f64>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let m = stages.len() - 1;
    let mut window = stages.to_vec();
    window[0].b_max = window[0].b_max.min(x0);
    window[m].b_max = window[m].b_max.min(sets[m].1);
    feasible.clear();
    feasible.resize(m + 1, 0.0);
    feasible[0] = x0;
    reachability::forward(stages, leans, am, sets, feasible, 0, false);
    match am.and_then(|a| banded::time_optimal(&window, leans, sigma, a, ends, feasible)) {
        Some(solved) => Ok(solved),
        None => convex::time_optimal_socp(&window, sigma, am, ends.0, ends.1),
    }
}

/// Refuses a control `period` (the setting `field`) whose sampled loop is strained beyond
/// what [`ClosedLoopGeometry::tick_inflation`] bounds (`strain` over 1 somewhere), naming
/// the longest period that works.
pub(crate) fn check_strain(field: &'static str, strain: f64, period: f64) -> Result<()> {
    if strain > 1.0 {
        return Err(Error::PeriodTooLong {
            field,
            period,
            longest: period / strain,
        });
    }
    Ok(())
}

/// How the closed loop is sampled into rows: for the sampled controller that will run it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SampleRule {
    /// From here on both chattering directions of the sign law (a sampled controller may
    /// start chattering a little before the geometry's switch).
    pub chatter_from: Option<f64>,
    /// How far a wheel at the (margined) limit turns in one control period, $U_m\thinspace
    /// dt$ (rad): the rows cover the sampled loop ([`ClosedLoopGeometry::tick_inflation`]).
    pub wheel_step: f64,
}

/// The rows at `x` of the segment `window` of the closed loop: its end taken from inside (the
/// left limit at a corner), by `rule`; and the sampled loop's strain there
/// ([`ClosedLoopGeometry::tick_inflation`]). `cursor` warm-starts the geometry lookup.
pub(crate) fn sample_point(
    geometry: &ClosedLoopGeometry,
    rule: SampleRule,
    x: f64,
    (a, b): (f64, f64),
    cursor: &mut usize,
) -> (Point, f64) {
    let x = x.min(b - 1e-9 * (b - a));
    let mut smp = geometry.sample_near(x, cursor);
    if rule.chatter_from.is_some_and(|c| x >= c) && !smp.sliding {
        smp.direction += geometry.steering().eta * smp.offset.signum();
        smp.sliding = true;
    }
    // One wheel path for both: the rows and the sampled loop's factor on them.
    let wp = geometry.wheel_path(&smp);
    let tick = geometry.tick_inflation_of(&smp, &wp, rule.wheel_step);
    (Point::at(&smp, &wp, tick.factor), tick.strain)
}

fn deviation(tau: &[f64], t: &[f64]) -> ScheduleDeviation {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (a, b) in tau.iter().zip(t) {
        sum += (a - b) * (a - b);
        max = max.max((a - b).abs());
    }
    ScheduleDeviation {
        rms: (sum / tau.len() as f64).sqrt(),
        max,
    }
}
