//! Things the user should know about a result that is still a result: typed, so that programs
//! (and tests) match on the kind and its figures, with `Display` for the text a person reads.
//!
//! In files (the refined law of the CLI) a warning is an object tagged by `kind` with its
//! figures, e.g. `{"kind": "dense_excess", "speed_excess": 0.0, "accel_excess": 0.0077}`.

use serde::{Deserialize, Serialize};

use crate::geometry::UNSTABLE_HEADING_BAND;

/// A warning attached to a problem, a refinement or a shared law.
///
/// # Examples
/// ```
/// use diffdrive_refine::warning::Warning;
/// let w = Warning::CoarseGrid { segments: 50 };
/// assert!(w.to_string().starts_with("grid: 50 segments"));
/// assert_eq!(serde_json::to_string(&w).unwrap(), r#"{"kind":"coarse_grid","segments":50}"#);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Warning {
    /// A baseline that holds one speed per segment (global rescale, online gamma) was asked
    /// for with an acceleration limit, which its speed jumps at the nodes ignore.
    AccelerationIgnored,
    /// Boundary speeds were given without an acceleration limit: the speed may jump there.
    BoundaryIgnored,
    /// The dense resampling exceeds a limit (relative excesses), without `strict`.
    DenseExcess {
        /// Wheel-speed excess, relative.
        speed_excess: f64,
        /// Wheel-acceleration excess, relative.
        accel_excess: f64,
    },
    /// `strict` was asked of a baseline it cannot tighten: the excess is as measured.
    StrictNotApplicable,
    /// A Gauss-Newton QP of the minimal warp failed; the law is the last admissible iterate.
    WarpQpFailed {
        /// The solver's error.
        reason: String,
    },
    /// The Gauss-Newton QPs of the minimal warp stalled farther from the schedule than the
    /// fastest law uniformly slowed, which is the law given instead.
    WarpSlowedFastest {
        /// The factor on the fastest law's squared speeds.
        factor: f64,
    },
    /// The minimal warp's interior point stopped short of its tolerance (at its iteration
    /// limit, or where its merit stopped falling), and its last iterate, closer to the
    /// schedule than the Gauss-Newton QPs' law, is the law given.
    WarpNotConverged {
        /// Interior-point iterations run.
        iterations: u32,
        /// Dual residual reached, relative to the gradient's and the rows' largest entry.
        residual: f64,
    },
    /// The minimal warp's Gauss-Newton sequence used all its QPs while still improving.
    WarpNotSettled {
        /// QPs run.
        rounds: usize,
        /// Relative decrease of the objective in the last round.
        last_decrease: f64,
    },
    /// Points of the path that repeat the one before them (real data has them) were dropped.
    RepeatedPointsDropped {
        /// Where: `path`, or a piece of a composite path (`path.composite[i]`).
        field: String,
        /// How many.
        count: usize,
    },
    /// The start heading lay in the band about the heading's unstable equilibrium and was
    /// moved to its edge.
    StartHeadingMoved {
        /// The heading given (rad).
        from: f64,
        /// The heading used (rad).
        to: f64,
    },
    /// The start heading faces within $\pi/2$ of where the controller sends the robot (as a
    /// robot placed facing along the path does): it turns round before it follows the path.
    StartTurnsRound {
        /// The heading given (rad).
        heading: f64,
        /// The steady heading at the start (rad), which has no such transient.
        steady: f64,
    },
    /// The law is certified for the closed-loop curve but not for the sampled loop that runs
    /// on `[from, to]` (path arc length, m): online scaling may act there
    /// ([`ClosedLoopGeometry::uncertified`](crate::geometry::ClosedLoopGeometry::uncertified)).
    NotCertified {
        /// Where it starts (m).
        from: f64,
        /// Where it ends (m).
        to: f64,
        /// Why.
        reason: Uncertified,
    },
    /// Fewer than 100 grid segments.
    CoarseGrid {
        /// Segments.
        segments: usize,
    },
    /// The closed loop reaches the path's end this far beside it: the robot will not arrive.
    EndsBesidePath {
        /// Distance from the path's end (m).
        offset: f64,
    },
}

/// Why a stretch of the loop is not certified for the sampled loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Uncertified {
    /// The robot turns round (its heading comes within
    /// [`TURN_ROUND_BAND`](crate::geometry::TURN_ROUND_BAND) of its unstable equilibrium) after a
    /// near-reversal of the path, or with the boundary layer from a start within a short
    /// relaxation length, where the sampled loop turns at another distance than the curve.
    TurnRound,
    /// With the boundary layer and phi below
    /// [`CERTIFIED_MIN_PHI`](crate::geometry::CERTIFIED_MIN_PHI), where a heading error costs
    /// the wheels 1/tan(phi) times over.
    CloseToAxle,
}

impl std::fmt::Display for Uncertified {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Uncertified::TurnRound => write!(f, "the robot turns round there (its heading comes within pi/4 of the unstable equilibrium), where the sampled loop turns at another distance than the curve"),
            Uncertified::CloseToAxle => write!(f, "phi is below {} rad with the boundary layer, where a heading error costs the wheels 1/tan(phi) times over", crate::geometry::CERTIFIED_MIN_PHI),
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::AccelerationIgnored => write!(f, "this baseline holds one speed per segment: its speed jumps at the nodes, so the acceleration limit is not respected"),
            Warning::BoundaryIgnored => write!(f, "boundary speeds are ignored without an acceleration limit: the speed may jump at the ends"),
            Warning::DenseExcess { speed_excess, accel_excess } => write!(f, "the dense resampling exceeds the limits (wheel speed by {speed_excess:.3e}, acceleration by {accel_excess:.3e}, relative); strict tightens and re-solves until it does not"),
            Warning::StrictNotApplicable => write!(f, "strict does not apply to this baseline: its excess is reported as measured"),
            Warning::WarpQpFailed { reason } => write!(f, "minimal warp: a Gauss-Newton QP failed ({reason}); the law is the last admissible iterate"),
            Warning::WarpSlowedFastest { factor } => write!(f, "minimal warp: the Gauss-Newton QPs stalled farther from the schedule than the fastest law slowed uniformly (its squared speeds times {factor:.3e}), which is the law given; a desired law closer to what the limits allow converges"),
            Warning::WarpNotConverged { iterations, residual } => write!(f, "minimal warp: the interior point stopped after {iterations} iterations with its dual residual at {residual:.1e} of its scale (not a certified stationary point); the law is its last iterate, admissible and closer to the schedule than the Gauss-Newton QPs' law"),
            Warning::WarpNotSettled { rounds, last_decrease } => write!(f, "minimal warp: the Gauss-Newton sequence used all its {rounds} QPs and was still improving (last relative decrease {last_decrease:.1e}); the law is admissible, but a closer one may exist"),
            Warning::RepeatedPointsDropped { field, count } => write!(f, "{field}: {count} point(s) that repeat the one before them were dropped"),
            Warning::StartHeadingMoved { from, to } => write!(f, "start.heading: {from} rad lies within {UNSTABLE_HEADING_BAND} rad of the heading's unstable equilibrium (facing where the controller sends the robot), where no law can predict where it turns round; moved to {to} rad, for the refined law and the simulation alike (the robot turns round; omit start.heading to start in the steady heading)"),
            Warning::StartTurnsRound { heading, steady } => write!(f, "start.heading: at {heading} rad the robot faces within pi/2 of where the controller sends it, so it turns round before it follows the path (the law includes that transient); the steady heading there is {steady} rad, which omitting start.heading gives"),
            Warning::NotCertified { from, to, reason } => write!(f, "the law is not certified for the sampled loop from s = {from} m to {to} m: {reason}; online scaling may act there"),
            Warning::CoarseGrid { segments } => write!(f, "grid: {segments} segments make a coarse timing law; set \"grid\" (e.g. 1000) for a finer one"),
            Warning::EndsBesidePath { offset } => write!(f, "the closed loop reaches the end of the path {offset} m beside it: the robot will not arrive there (start nearer the path, or a larger controller.eta)"),
        }
    }
}
