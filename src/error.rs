//! The one error type of the crate.
//!
//! Every variant names the offending input (`field`) and carries the numbers, so that a
//! message such as `phi: must lie in (0, pi/2), got 1.7` can be shown to a user as it is.
//! Field names are the library's parameter names; the command-line tool prefixes them with
//! the path in the problem file.

/// What went wrong, and where.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A number that must be finite is NaN or infinite.
    NotFinite {
        /// The input's name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number that must be strictly positive is not.
    NotPositive {
        /// The input's name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number lies outside its open or closed interval.
    OutOfRange {
        /// The input's name.
        field: &'static str,
        /// The allowed range, as text (e.g. `(0, pi/2)`).
        range: &'static str,
        /// The value given.
        value: f64,
        /// Why the range is what it is, when that helps (may be empty).
        note: &'static str,
    },
    /// Too few points (or samples) to define the object.
    TooFewPoints {
        /// The input's name.
        field: &'static str,
        /// The minimum.
        required: usize,
        /// What was given.
        got: usize,
    },
    /// Two consecutive points coincide, so the curve has no direction there.
    RepeatedPoint {
        /// The input's name.
        field: &'static str,
        /// Index of the first of the two points.
        index: usize,
        /// Their x coordinate.
        x: f64,
        /// Their y coordinate.
        y: f64,
    },
    /// A curve or interval has zero length.
    ZeroLength {
        /// The input's name.
        field: &'static str,
    },
    /// A sequence that must increase strictly does not.
    NotIncreasing {
        /// The input's name.
        field: &'static str,
        /// Index of the offending entry.
        index: usize,
        /// The entry before it.
        previous: f64,
        /// The entry itself.
        value: f64,
    },
    /// Two sequences that must have the same length do not.
    LengthMismatch {
        /// The input's name.
        field: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// Consecutive pieces of a composite path do not meet.
    Discontinuous {
        /// The input's name.
        field: &'static str,
        /// Index of the piece whose end does not meet the next start.
        index: usize,
        /// Distance between the end and the next start.
        gap: f64,
        /// The tolerance used.
        tolerance: f64,
    },
    /// A timing law does not cover the path it is paired with.
    TimingPathMismatch {
        /// The input's name.
        field: &'static str,
        /// Arc length reached by the timing law at its final time.
        timing_end: f64,
        /// The path's length.
        path_length: f64,
    },
    /// A user-supplied function returned a non-finite value.
    FunctionNotFinite {
        /// The function's name.
        field: &'static str,
        /// The parameter at which it was evaluated.
        at: f64,
        /// The value it returned.
        value: f64,
    },
    /// The closed loop did not bring the robot to the end of the path.
    EndNotReached {
        /// Distance travelled when the integration gave up.
        travelled: f64,
        /// Arc length of the projection then.
        s: f64,
        /// The path's length.
        length: f64,
    },
    /// The limits cannot be met: no timing law exists.
    Infeasible {
        /// Travelled distance where it binds.
        sigma: f64,
        /// Path arc length (of the projection) there.
        s: f64,
        /// What cannot be met.
        reason: &'static str,
    },
    /// The convex solver stopped without a usable solution.
    Solver {
        /// Which problem.
        problem: ConvexProblem,
        /// How Clarabel stopped.
        status: ConvexFailure,
        /// Iterations run.
        iterations: u32,
    },
    /// `strict` could not remove the excess on the dense resampling within its solves.
    StrictNotMet {
        /// Solves run.
        rounds: usize,
        /// Relative excess of the largest wheel speed.
        speed_excess: f64,
        /// Relative excess of the largest wheel acceleration.
        accel_excess: f64,
    },
    /// A boundary speed that no admissible law reaches.
    BoundaryTooFast {
        /// `boundary.start_speed` or `boundary.end_speed`.
        field: &'static str,
        /// The speed asked for (m/s).
        value: f64,
        /// The largest speed an admissible law has there (m/s).
        largest: f64,
        /// Why, when that helps (may be empty).
        note: &'static str,
    },
    /// The start pose projects onto the end of the path, so the robot would stop at once.
    StartAtEnd {
        /// Distance from the start position to the path's end point (m).
        distance: f64,
    },
    /// A push event leaves the robot farther from the path than the path is long.
    PushTooFar {
        /// The index of the push among the events as given.
        event: usize,
        /// The robot's distance from the path after it (m).
        distance: f64,
        /// The path's length (m).
        length: f64,
    },
    /// The path turns back on itself at a point ([`Path::cusps`](crate::path::Path::cusps)).
    Cusp {
        /// Arc length of the cusp (m).
        s: f64,
        /// Where it is (m).
        x: f64,
        /// Where it is (m).
        y: f64,
    },
    /// A control period so long that the sampled controller is nothing like the one it
    /// samples (`ClosedLoopGeometry::tick_inflation`'s strain over 1 somewhere).
    PeriodTooLong {
        /// The input's name.
        field: &'static str,
        /// The period asked (s).
        period: f64,
        /// The longest period that works on this problem (s).
        longest: f64,
    },
    /// A combination of options that is not supported.
    Unsupported {
        /// The input's name.
        field: &'static str,
        /// Why.
        why: Why,
    },
}

/// The convex problems handed to Clarabel ([`Error::Solver`]); `Display` gives the name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConvexProblem {
    /// The time-optimal law as one SOCP.
    TimeOptimalSocp,
    /// The minimal warp under speed limits, one QP.
    MinimalWarpQp,
    /// One QP of the minimal warp's Gauss-Newton sequence under an acceleration limit.
    MinimalWarpGaussNewton,
}

impl ConvexProblem {
    /// Whether it is one of the minimal warp's problems (a desired timing too far from what
    /// the limits allow makes it fail).
    pub fn is_minimal_warp(self) -> bool {
        matches!(
            self,
            ConvexProblem::MinimalWarpQp | ConvexProblem::MinimalWarpGaussNewton
        )
    }
}

impl std::fmt::Display for ConvexProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ConvexProblem::TimeOptimalSocp => "time-optimal SOCP",
            ConvexProblem::MinimalWarpQp => "minimal-warp QP",
            ConvexProblem::MinimalWarpGaussNewton => "minimal-warp QP (Gauss-Newton)",
        })
    }
}

/// Why a request is not supported ([`Error::Unsupported`]); `Display` gives the text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Why {
    /// Holds, zones or stops without re-timing, which only a re-timed law honours.
    HoldWithoutRetime,
    /// A boundary layer so thin that the closed loop needs more than 4 million steps.
    LayerTooThin,
    /// A start so far from the path that the closed loop needs more than 4 million steps.
    StartTooFar,
    /// A path so long against the robot's relaxation length that the closed loop needs more than 4 million steps.
    PathTooLong,
    /// A re-time without an acceleration limit.
    RetimeWithoutAccel,
    /// A request that needs a re-time first.
    NoRetimeYet,
    /// A grid segment with a stop at both ends, which no law crosses.
    StopsAtBothEnds,
    /// A law that stands still on a segment (two stops in a row).
    StandsStill,
    /// More robots than one shared warp holds (six).
    TooManyRobots,
}

impl std::fmt::Display for Why {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = match self {
            Why::HoldWithoutRetime => "hold zones or stops, which only a re-timed law can honour (re-timing is off)",
            Why::LayerTooThin => "is so thin against the path that the closed loop needs more than 4 million integration steps (steps of at most eps / (2 eta)); widen it",
            Why::StartTooFar => "is so far from the path against the robot's relaxation length L sin(phi) (robot.com_distance, robot.phi) that the closed loop needs more than 4 million integration steps",
            Why::PathTooLong => "is so long against the robot's relaxation length L sin(phi) (robot.com_distance, robot.phi) that the closed loop needs more than 4 million integration steps",
            Why::RetimeWithoutAccel => "is needed to re-time: without an acceleration limit the speed may jump, so the time-optimal law is each segment at its bound",
            Why::NoRetimeYet => "needs a re-time first",
            Why::StopsAtBothEnds => "has a segment with a stop at both ends (the ends at rest, or a corner, under an acceleration limit), which no law crosses: use more segments",
            Why::StandsStill => "gives a law that stands still on a segment (two stops in a row): use more segments",
            Why::TooManyRobots => "at most six robots share one warp (four constraint rows each)",
        };
        f.write_str(text)
    }
}

/// `field: message` where the error is about one input, else the message.
impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.field() {
            Some(field) => write!(f, "{field}: {}", Message(self)),
            None => write!(f, "{}", Message(self)),
        }
    }
}

impl std::error::Error for Error {}

/// What an error says, without its field.
struct Message<'a>(&'a Error);

impl std::fmt::Display for Message<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Error::NotFinite { value, .. } => write!(f, "must be a finite number, got {value}"),
            Error::NotPositive { value, .. } => write!(f, "must be positive, got {value}"),
            Error::OutOfRange { range, value, note, .. } => write!(f, "must lie in {range}, got {}{note}", Shown(*value)),
            Error::TooFewPoints { required, got, .. } => write!(f, "needs at least {required} points, got {got}"),
            Error::RepeatedPoint { index, x, y, .. } => write!(f, "points {index} and {} coincide at ({x}, {y})", index + 1),
            Error::ZeroLength { .. } => write!(f, "has zero length"),
            Error::NotIncreasing { index, previous, value, .. } => write!(f, "must increase strictly, but entry {index} is {value} after {previous}"),
            Error::LengthMismatch { expected, got, .. } => write!(f, "has {got} entries, expected {expected}"),
            Error::Discontinuous { index, gap, tolerance, .. } => write!(f, "piece {index} ends {gap} m away from where piece {} starts (tolerance {tolerance} m)", index + 1),
            Error::TimingPathMismatch { timing_end, path_length, .. } => write!(f, "the timing law ends at s = {timing_end} but the path is {path_length} m long"),
            Error::FunctionNotFinite { at, value, .. } => write!(f, "returned {value} at parameter {at}"),
            Error::EndNotReached { travelled, s, length } => write!(f, "the robot travelled {travelled} m without reaching the end of the path (projection at s = {s} of {length} m)"),
            Error::Infeasible { sigma, s, reason } => write!(f, "infeasible at travelled distance {sigma} m (path arc length {s} m): {reason}"),
            Error::Solver { problem, status, iterations } => write!(f, "the {problem} solver stopped with status {status} after {iterations} iterations"),
            Error::StrictNotMet { rounds, speed_excess, accel_excess } => write!(f, "strict: after {rounds} solves the dense resampling still exceeds the limits (wheel speed by {speed_excess:.3e}, acceleration by {accel_excess:.3e}, relative); refine the grid"),
            Error::BoundaryTooFast { value, largest, note, .. } => write!(f, "{value} m/s cannot be met: the largest admissible is {largest} m/s{note}"),
            Error::Cusp { s, x, y } => write!(f, "turns back on itself at s = {s} m, ({x}, {y}): the tangent reverses there, which no controller can follow (the closest point is ambiguous on both sides and the heading would have to reverse at once); end the path there and start a second one, or round the turn"),
            Error::StartAtEnd { distance } => write!(f, "projects onto the end of the path, {distance} m from it: the robot would stop at once; start before the end"),
            Error::PushTooFar { distance, length, .. } => write!(f, "leaves the robot {distance} m from the path, farther than the path is long ({length} m): a disturbance, not a new start; start a new scenario from there"),
            Error::PeriodTooLong { period, longest, .. } => write!(f, "{period} s is too long for this robot and limit: where the robot runs at the limit, one period would swing or relax its heading further than the sampled loop can be bounded for; the longest period that works here is {longest:.3e} s"),
            Error::Unsupported { why, .. } => write!(f, "{why}"),
        }
    }
}

impl Error {
    /// What is wrong, without the field ([`Error::field`]): `Display` is `field: message`
    /// where there is a field, so a front end can name the field its own way (a problem
    /// file's path) and keep the message.
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::robot::Robot;
    /// let e = Robot::new(0.0346, 0.05, 1.7).unwrap_err();
    /// assert_eq!(e.field(), Some("phi"));
    /// assert_eq!(e.to_string(), format!("phi: {}", e.message()));
    /// ```
    pub fn message(&self) -> String {
        Message(self).to_string()
    }

    /// How the convex solver stopped, for [`Error::Solver`].
    pub fn solver_status(&self) -> Option<&ConvexFailure> {
        match self {
            Error::Solver { status, .. } => Some(status),
            _ => None,
        }
    }

    /// The input an error is about, as the library names it (`phi`, `limits.wheel_speed`,
    /// `boundary.end_speed`), or `None` where the cause is the whole problem (a closed loop
    /// that does not reach the end, a solver's status, an infeasible limit).
    pub fn field(&self) -> Option<&'static str> {
        match self {
            Error::NotFinite { field, .. }
            | Error::NotPositive { field, .. }
            | Error::OutOfRange { field, .. }
            | Error::TooFewPoints { field, .. }
            | Error::RepeatedPoint { field, .. }
            | Error::ZeroLength { field }
            | Error::NotIncreasing { field, .. }
            | Error::LengthMismatch { field, .. }
            | Error::Discontinuous { field, .. }
            | Error::TimingPathMismatch { field, .. }
            | Error::FunctionNotFinite { field, .. }
            | Error::BoundaryTooFast { field, .. }
            | Error::PeriodTooLong { field, .. }
            | Error::Unsupported { field, .. } => Some(field),
            Error::StartAtEnd { .. } => Some("start.position"),
            Error::Cusp { .. } => Some("path"),
            Error::PushTooFar { .. } => Some("events"),
            Error::EndNotReached { .. }
            | Error::Infeasible { .. }
            | Error::Solver { .. }
            | Error::StrictNotMet { .. } => None,
        }
    }
}

/// How a convex solve (Clarabel) stopped without a usable solution.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ConvexFailure {
    /// The constraints admit no point (Clarabel's certificate).
    PrimalInfeasible,
    /// The objective is unbounded below.
    DualInfeasible,
    /// Infeasible to reduced accuracy.
    AlmostPrimalInfeasible,
    /// Unbounded to reduced accuracy.
    AlmostDualInfeasible,
    /// The iteration limit.
    MaxIterations,
    /// The time limit.
    MaxTime,
    /// A numerical failure (a factorisation).
    NumericalError,
    /// Steps stopped reducing the residuals.
    InsufficientProgress,
    /// The problem could not be set up (settings or data): the reason.
    Setup(String),
    /// A status Clarabel added after this version, or a solution that is not finite.
    Other(String),
}

impl std::fmt::Display for ConvexFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConvexFailure::PrimalInfeasible => write!(f, "primal infeasible"),
            ConvexFailure::DualInfeasible => write!(f, "dual infeasible"),
            ConvexFailure::AlmostPrimalInfeasible => write!(f, "almost primal infeasible"),
            ConvexFailure::AlmostDualInfeasible => write!(f, "almost dual infeasible"),
            ConvexFailure::MaxIterations => write!(f, "iteration limit"),
            ConvexFailure::MaxTime => write!(f, "time limit"),
            ConvexFailure::NumericalError => write!(f, "numerical error"),
            ConvexFailure::InsufficientProgress => write!(f, "insufficient progress"),
            ConvexFailure::Setup(why) => write!(f, "setup failed: {why}"),
            ConvexFailure::Other(what) => write!(f, "{what}"),
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NotFinite { field, value })
    }
}

/// Checks that `value` is finite and at least 0.
pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<f64> {
    if finite(field, value)? >= 0.0 {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            field,
            range: "[0, inf)",
            value,
            note: "",
        })
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::NotPositive { field, value })
    }
}

/// Magnitudes a physical scale may have: lengths, speeds and accelerations outside
/// $[10^{-30}, 10^{30}]$ would overflow or underflow the squared speeds and the products
/// the solvers form (a wheel radius of 1e-320 is a subnormal number whose reciprocal is
/// infinite).
pub const SCALE_RANGE: (f64, f64) = (1e-30, 1e30);

/// A positive `value` of `field` within `(lo, hi)`, which `range` and `note` state in the
/// error: one check for every kind of magnitude.
fn positive_within(
    field: &'static str,
    value: f64,
    (lo, hi): (f64, f64),
    range: &'static str,
    note: &'static str,
) -> Result<f64> {
    positive(field, value)?;
    if !(value >= lo && value <= hi) {
        return Err(Error::OutOfRange {
            field,
            range,
            value,
            note,
        });
    }
    Ok(value)
}

/// Checks that `value` is positive and within [`SCALE_RANGE`].
pub(crate) fn scale(field: &'static str, value: f64) -> Result<f64> {
    positive_within(
        field,
        value,
        SCALE_RANGE,
        "[1e-30, 1e30]",
        " (further scales overflow the squared speeds the solvers use)",
    )
}

/// A number in a message: as Rust prints it, but with an exponent where that would be a
/// long run of digits (1e30, not thirty zeros).
struct Shown(f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v.is_finite() && v != 0.0 && !(1e-5..1e16).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v}")
        }
    }
}

/// The range of a robot's dimensions (m): from a micro-robot's wheel to past the largest
/// wheeled vehicle's.
pub const ROBOT_LENGTH_RANGE: (f64, f64) = (1e-6, 1e3);

/// `value` of `field` is a robot dimension (m) in [`ROBOT_LENGTH_RANGE`]: a wheel of 1e30 m is
/// no robot, and would give travelled distances no path has.
pub(crate) fn robot_length(field: &'static str, value: f64) -> Result<f64> {
    positive_within(
        field,
        value,
        ROBOT_LENGTH_RANGE,
        "[1e-6, 1e3] m",
        " (a robot's dimension, from a micro-robot to past the largest wheeled vehicle)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One error of each kind: `Display` is `field: message` where there is a field, the
    /// message alone where there is none, and the message never starts with the field.
    #[test]
    fn display_is_the_field_and_the_message() {
        let all = [
            Error::NotFinite {
                field: "a",
                value: f64::NAN,
            },
            Error::NotPositive {
                field: "a",
                value: -1.0,
            },
            Error::OutOfRange {
                field: "a",
                range: "(0, 1)",
                value: 2.0,
                note: "",
            },
            Error::TooFewPoints {
                field: "a",
                required: 2,
                got: 1,
            },
            Error::RepeatedPoint {
                field: "a",
                index: 1,
                x: 0.0,
                y: 0.0,
            },
            Error::ZeroLength { field: "a" },
            Error::NotIncreasing {
                field: "a",
                index: 2,
                value: 1.0,
                previous: 2.0,
            },
            Error::LengthMismatch {
                field: "a",
                expected: 3,
                got: 2,
            },
            Error::Discontinuous {
                field: "a",
                index: 0,
                gap: 1.0,
                tolerance: 1e-9,
            },
            Error::TimingPathMismatch {
                field: "a",
                timing_end: 1.0,
                path_length: 2.0,
            },
            Error::FunctionNotFinite {
                field: "a",
                at: 0.5,
                value: f64::INFINITY,
            },
            Error::EndNotReached {
                travelled: 1.0,
                s: 0.5,
                length: 1.0,
            },
            Error::Infeasible {
                sigma: 1.0,
                s: 1.0,
                reason: "why",
            },
            Error::Solver {
                problem: ConvexProblem::MinimalWarpQp,
                status: ConvexFailure::MaxIterations,
                iterations: 9,
            },
            Error::StrictNotMet {
                rounds: 3,
                speed_excess: 0.0,
                accel_excess: 1e-3,
            },
            Error::BoundaryTooFast {
                field: "a",
                value: 2.0,
                largest: 1.0,
                note: "",
            },
            Error::StartAtEnd { distance: 0.1 },
            Error::Cusp {
                s: 1.0,
                x: 1.0,
                y: 0.0,
            },
            Error::Unsupported {
                field: "a",
                why: Why::NoRetimeYet,
            },
        ];
        for e in all {
            let (text, message) = (e.to_string(), e.message());
            match e.field() {
                Some(field) => {
                    assert_eq!(text, format!("{field}: {message}"));
                    assert!(!message.starts_with(field), "{text}");
                }
                None => assert_eq!(text, message),
            }
        }
    }
}
