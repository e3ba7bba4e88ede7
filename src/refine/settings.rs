//! What a refinement is asked: the wheel limits with their margin, the boundary speeds, the
//! grid and the solver's settings, each with `Default` and a `validate` that names the field.

use serde::{Deserialize, Serialize};

use crate::error::{finite, Error, Result};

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
/// use diffdrive_refine::refine::Limits;
/// let l = Limits::new(10.0).with_accel(40.0);
/// assert_eq!((l.wheel_speed, l.wheel_accel, l.margin), (10.0, Some(40.0), 0.005));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// $U_m$, the largest wheel angular speed (rad/s).
    pub wheel_speed: f64,
    /// $A_m$, the largest wheel angular acceleration (rad/s^2), if limited.
    #[serde(default)]
    pub wheel_accel: Option<f64>,
    /// Safety margin: the limits are tightened by this fraction. Default 0.5 %.
    #[serde(default = "default_margin")]
    pub margin: f64,
}

fn default_margin() -> f64 {
    DEFAULT_MARGIN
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

/// CoM speeds at the two ends. `None`: at rest when the acceleration is limited (free
/// otherwise), or free with [`Boundary::free`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    /// Speed at the start (m/s).
    #[serde(default)]
    pub start_speed: Option<f64>,
    /// Speed at the end (m/s).
    #[serde(default)]
    pub end_speed: Option<f64>,
    /// An end without a speed is free, as fast as the limits allow there, instead of at rest
    /// (the robot is already moving, or goes on past the end).
    #[serde(default)]
    pub free: bool,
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
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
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
    /// use diffdrive_refine::refine::{Grid, Spacing};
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
/// use diffdrive_refine::refine::{Grid, RefineSettings, TimeOptimalSolver};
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
    /// Default 30.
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
    /// the curve ([`ClosedLoopGeometry::tick_inflation`](crate::geometry::ClosedLoopGeometry::tick_inflation)). Default $10^{-3}$, the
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
    /// against its travel by [`Refiner::new`](crate::refine::Refiner::new)).
    ///
    /// # Errors
    /// A uniform grid of no segment or more than [`MAX_GRID`], `oversample` below 10,
    /// `max_rounds` of 0, a smoothness or a boundary speed that is negative or not finite; each
    /// names its field.
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::refine::{Grid, RefineSettings};
    /// assert!(RefineSettings::default().validate().is_ok());
    /// let bad = RefineSettings { grid: Grid::Uniform(0), ..RefineSettings::default() };
    /// assert_eq!(bad.validate().unwrap_err().field(), Some("grid"));
    /// let bad = RefineSettings { max_rounds: 0, ..RefineSettings::default() };
    /// assert_eq!(bad.validate().unwrap_err().field(), Some("max_rounds"));
    /// ```
    pub fn validate(&self) -> Result<()> {
        match &self.grid {
            Grid::Uniform(n) | Grid::Graded(n) if *n < 1 => {
                return Err(Error::OutOfRange {
                    field: "grid",
                    range: "[1, 200000] segments",
                    value: *n as f64,
                    note: "",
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
        // Zero is allowed (no smoothing): the error says so.
        if self.smoothness < 0.0 {
            return Err(Error::OutOfRange {
                field: "smoothness",
                range: "[0, inf)",
                value: self.smoothness,
                note: "",
            });
        }
        for (field, v) in [
            ("boundary.start_speed", self.boundary.start_speed),
            ("boundary.end_speed", self.boundary.end_speed),
        ] {
            if let Some(v) = v {
                finite(field, v)?;
                // At rest (0) is a speed: the error says what is allowed.
                if v < 0.0 {
                    return Err(Error::OutOfRange {
                        field,
                        range: "[0, inf) m/s",
                        value: v,
                        note: "",
                    });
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
