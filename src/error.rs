//! The one error type of the crate.
//!
//! Every variant names the offending input (`field`) and carries the numbers, so that a
//! message such as `phi: must lie in (0, pi/2), got 1.7` can be shown to a user as it is.
//! Field names are the library's parameter names; the command-line tool prefixes them with
//! the path in the problem file.

use thiserror::Error;

/// What went wrong, and where.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// A number that must be finite is NaN or infinite.
    #[error("{field}: must be a finite number, got {value}")]
    NotFinite {
        /// The input's name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number that must be strictly positive is not.
    #[error("{field}: must be positive, got {value}")]
    NotPositive {
        /// The input's name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A number lies outside its open or closed interval.
    #[error("{field}: must lie in {range}, got {value}{note}")]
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
    #[error("{field}: needs at least {required} points, got {got}")]
    TooFewPoints {
        /// The input's name.
        field: &'static str,
        /// The minimum.
        required: usize,
        /// What was given.
        got: usize,
    },
    /// Two consecutive points coincide, so the curve has no direction there.
    #[error("{field}: points {index} and {} coincide at ({x}, {y})", index + 1)]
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
    #[error("{field}: has zero length")]
    ZeroLength {
        /// The input's name.
        field: &'static str,
    },
    /// A sequence that must increase strictly does not.
    #[error("{field}: must increase strictly, but entry {index} is {value} after {previous}")]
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
    #[error("{field}: has {got} entries, expected {expected}")]
    LengthMismatch {
        /// The input's name.
        field: &'static str,
        /// The length required.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// Consecutive pieces of a composite path do not meet.
    #[error("{field}: piece {index} ends {gap} m away from where piece {} starts (tolerance {tolerance} m)", index + 1)]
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
    #[error(
        "{field}: the timing law ends at s = {timing_end} but the path is {path_length} m long"
    )]
    TimingPathMismatch {
        /// The input's name.
        field: &'static str,
        /// Arc length reached by the timing law at its final time.
        timing_end: f64,
        /// The path's length.
        path_length: f64,
    },
    /// A user-supplied function returned a non-finite value.
    #[error("{field}: returned {value} at parameter {at}")]
    FunctionNotFinite {
        /// The function's name.
        field: &'static str,
        /// The parameter at which it was evaluated.
        at: f64,
        /// The value it returned.
        value: f64,
    },
    /// The closed loop did not bring the robot to the end of the path.
    #[error("the robot travelled {travelled} m without reaching the end of the path (projection at s = {s} of {length} m)")]
    EndNotReached {
        /// Distance travelled when the integration gave up.
        travelled: f64,
        /// Arc length of the projection then.
        s: f64,
        /// The path's length.
        length: f64,
    },
    /// The limits cannot be met: no timing law exists.
    #[error("infeasible at travelled distance {sigma} m (path arc length {s} m): {reason}")]
    Infeasible {
        /// Travelled distance where it binds.
        sigma: f64,
        /// Path arc length (of the projection) there.
        s: f64,
        /// What cannot be met.
        reason: &'static str,
    },
    /// The convex solver stopped without a usable solution.
    #[error("the {problem} solver stopped with status {status} after {iterations} iterations")]
    Solver {
        /// Which problem (`"time-optimal SOCP"`, `"minimal-warp QP"`).
        problem: &'static str,
        /// Clarabel's status, as text.
        status: String,
        /// Iterations run.
        iterations: u32,
    },
    /// `strict` could not remove the excess on the dense resampling within its solves.
    #[error("strict: after {rounds} solves the dense resampling still exceeds the limits (wheel speed by {speed_excess:.3e}, acceleration by {accel_excess:.3e}, relative); refine the grid")]
    StrictNotMet {
        /// Solves run.
        rounds: usize,
        /// Relative excess of the largest wheel speed.
        speed_excess: f64,
        /// Relative excess of the largest wheel acceleration.
        accel_excess: f64,
    },
    /// A combination of options that is not supported.
    #[error("{field}: {reason}")]
    Unsupported {
        /// The input's name.
        field: &'static str,
        /// Why.
        reason: &'static str,
    },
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

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::NotPositive { field, value })
    }
}
