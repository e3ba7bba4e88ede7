//! The JSON problem file of the `diffdrive-refine` command-line tool, and its translation
//! into the library's objects. The format is documented in `FORMAT.md`.
//!
//! Every error names the offending field by its path in the file (`robot.phi`,
//! `path.composite[1].arc.radius`, `timing.times`), as [`ProblemError`].
//!
//! # Examples
//! ```
//! use diffdrive_refine::front::Problem;
//! let text = r#"{
//!   "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
//!   "limits": {"wheel_speed": 10.0},
//!   "start": {"heading": 0.0},
//!   "path": {"line": {"start": [0.0, 0.0], "end": [2.0, 0.0]}},
//!   "timing": {"speed": 0.3}
//! }"#;
//! let problem = Problem::from_json(text)?;
//! assert_eq!(problem.grid, 1000);
//! let bad = text.replace("0.63", "1.7");
//! let err = Problem::from_json(&bad).expect_err("phi out of range");
//! assert_eq!(err.to_string(), "robot.phi: must lie in (0, pi/2), got 1.7");
//! # Ok::<(), diffdrive_refine::front::ProblemError>(())
//! ```

use std::sync::Arc;

use nalgebra::Vector2;
use serde::Deserialize;

use crate::error::{ConvexFailure, Error};
use crate::geometry::ClosedLoopGeometry;
use crate::path::{CircularArc, Composite, Line, Path, Spline};
use crate::refine::{Boundary, Limits, ObjectiveKind, RefineSettings, Spacing};
use crate::robot::Robot;
use crate::steering::{Pose, SteeringSettings, Switching};
use crate::timing::{ConstantSpeed, SampledTiming, TimingLaw};
use crate::warning::Warning;

/// A bad problem file: where (the field's path in the file) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ProblemError {
    /// The field's path, e.g. `robot.phi`.
    pub path: String,
    /// What was wrong with it.
    pub message: String,
    /// Clarabel's status when a convex solver stopped without a usable solution
    /// ([`Error::Solver`]); `None` for every other error.
    pub solver_status: Option<ConvexFailure>,
}

impl ProblemError {
    /// The error `message` about the field at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        ProblemError {
            path: path.into(),
            message: message.into(),
            solver_status: None,
        }
    }

    /// A library error under `prefix`, unless its field already carries it; an error about no
    /// one field is put at `prefix` (or `(problem)` without one).
    pub(crate) fn from_lib(prefix: &str, err: Error) -> Self {
        let path = match err.field() {
            Some(field) => {
                // The geometry names the layer as the steering settings do, without the
                // file's section.
                let field = match field {
                    "switching.boundary_layer" => "controller.switching.boundary_layer",
                    "period" => "controller.period",
                    f => f,
                };
                if prefix.is_empty() || field.starts_with(prefix) {
                    field.to_string()
                } else {
                    format!("{prefix}.{field}")
                }
            }
            None if prefix.is_empty() => "(problem)".to_string(),
            None => prefix.to_string(),
        };
        ProblemError {
            path,
            message: err.message(),
            solver_status: err.solver_status().cloned(),
        }
    }
}

/// A library error with its own field as the path (`(problem)` when it has none).
impl From<Error> for ProblemError {
    fn from(err: Error) -> Self {
        ProblemError::from_lib("", err)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    robot: RobotFields,
    limits: Limits,
    #[serde(default)]
    start: StartFields,
    #[serde(default)]
    controller: ControllerFields,
    path: PathSpec,
    timing: TimingSpec,
    #[serde(default)]
    boundary: Option<Boundary>,
    #[serde(default)]
    objective: ObjectiveKind,
    #[serde(default)]
    grid: Option<usize>,
    #[serde(default)]
    spacing: Spacing,
    #[serde(default = "default_strict")]
    strict: bool,
}

fn default_strict() -> bool {
    true
}

/// The robot as the paper gives it (`com_distance`, `phi`) or by its dimensions
/// (`track_width`, `point_ahead`, see [`Robot::from_dimensions`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFields {
    wheel_radius: f64,
    #[serde(default)]
    com_distance: Option<f64>,
    #[serde(default)]
    phi: Option<f64>,
    #[serde(default)]
    track_width: Option<f64>,
    #[serde(default)]
    point_ahead: Option<f64>,
}

impl RobotFields {
    fn robot(&self) -> Result<Robot, ProblemError> {
        let lib = |e| ProblemError::from_lib("robot", e);
        match (
            self.com_distance,
            self.phi,
            self.track_width,
            self.point_ahead,
        ) {
            (Some(l), Some(phi), None, None) => Robot::new(self.wheel_radius, l, phi).map_err(lib),
            (None, None, Some(w), Some(a)) => {
                Robot::from_dimensions(self.wheel_radius, w, a).map_err(lib)
            }
            (l, phi, w, a) => {
                let paper = l.is_some() || phi.is_some();
                let sized = w.is_some() || a.is_some();
                let (field, message) = match (paper, sized) {
                    (true, true) => ("robot", "give either com_distance and phi, or track_width and point_ahead, not both"),
                    (true, false) if l.is_none() => ("robot.com_distance", "missing (with phi; or give track_width and point_ahead)"),
                    (true, false) => ("robot.phi", "missing (with com_distance; or give track_width and point_ahead)"),
                    (false, true) if w.is_none() => ("robot.track_width", "missing (with point_ahead)"),
                    (false, true) => ("robot.point_ahead", "missing (with track_width)"),
                    (false, false) => ("robot.com_distance", "missing (with phi; or give track_width and point_ahead)"),
                };
                Err(ProblemError::new(field, message))
            }
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartFields {
    #[serde(default)]
    heading: Option<f64>,
    #[serde(default)]
    position: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerFields {
    #[serde(default = "default_eta")]
    eta: f64,
    #[serde(default)]
    switching: Switching,
    #[serde(default = "default_period")]
    period: f64,
}

fn default_period() -> f64 {
    crate::refine::DEFAULT_PERIOD
}

fn default_eta() -> f64 {
    SteeringSettings::default().eta
}

impl Default for ControllerFields {
    fn default() -> Self {
        ControllerFields {
            eta: default_eta(),
            switching: Switching::default(),
            period: default_period(),
        }
    }
}

/// A path in the problem file.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum PathSpec {
    Points(Vec<[f64; 2]>),
    Line {
        start: [f64; 2],
        end: [f64; 2],
    },
    Arc {
        centre: [f64; 2],
        radius: f64,
        start_angle: f64,
        sweep: f64,
    },
    Composite(Vec<PathSpec>),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum TimingSpec {
    Speed(f64),
    Times(Vec<f64>),
}

/// A validated problem: everything the tool needs, as library objects.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The robot.
    pub robot: Robot,
    /// Wheel limits.
    pub limits: Limits,
    /// The start pose (position defaults to the path's first point).
    pub start: Pose,
    /// The direction law.
    pub steering: SteeringSettings,
    /// The control period (s): the simulator's, and the one the refiner certifies the sampled
    /// loop for.
    pub period: f64,
    /// The path.
    pub path: Arc<dyn Path>,
    /// The desired timing law along the path.
    pub desired: Arc<dyn TimingLaw>,
    /// Boundary speeds.
    pub boundary: Boundary,
    /// The objective of `refine`.
    pub objective: ObjectiveKind,
    /// Grid segments.
    pub grid: usize,
    /// How they are spaced (default graded).
    pub spacing: Spacing,
    /// Re-solve until the dense resampling shows no excess (default on in files).
    pub strict: bool,
    /// Things the user should know about defaults that were taken.
    pub warnings: Vec<Warning>,
    /// SHA-256 of the problem as parsed (keys sorted, numbers in shortest form), in hex: a
    /// refined law written for this problem carries it.
    pub hash: String,
}

/// Segments used when the path is not given by points and `grid` is absent.
const DEFAULT_GRID: usize = 1000;

/// Largest start heading accepted (rad).
const MAX_HEADING: f64 = 1e6;

/// Most points a path may have, in `points` and over all pieces of a composite.
pub const MAX_POINTS: usize = 200_000;

fn finite_pair(path: &str, p: [f64; 2]) -> Result<Vector2<f64>, ProblemError> {
    for (i, v) in p.iter().enumerate() {
        if !v.is_finite() {
            return Err(ProblemError::new(
                format!("{path}[{i}]"),
                format!("must be a finite number, got {v}"),
            ));
        }
    }
    Ok(Vector2::new(p[0], p[1]))
}

/// Points (or pieces) a path spec holds: what its construction costs.
/// Drops the points of `spec` (at `at`) that repeat the one before them: equal, or so close
/// that the spline's chord parameter does not advance ([`Spline::new`] refuses those).
fn drop_repeated(spec: &mut PathSpec, at: &str, warnings: &mut Vec<Warning>) {
    match spec {
        PathSpec::Points(pts) => {
            let before = pts.len();
            let mut u = 0.0f64;
            let mut kept: Vec<[f64; 2]> = Vec::with_capacity(before);
            for &p in pts.iter() {
                if let Some(&last) = kept.last() {
                    match crate::path::chord_parameter(u, last, p) {
                        Some(next) => u = next,
                        None => continue,
                    }
                }
                kept.push(p);
            }
            if kept.len() < before {
                warnings.push(Warning::RepeatedPointsDropped {
                    field: at.to_string(),
                    count: before - kept.len(),
                });
                *pts = kept;
            }
        }
        PathSpec::Composite(pieces) => {
            for (i, piece) in pieces.iter_mut().enumerate() {
                drop_repeated(piece, &format!("{at}.composite[{i}]"), warnings);
            }
        }
        _ => {}
    }
}

fn count_points(spec: &PathSpec) -> usize {
    match spec {
        PathSpec::Points(pts) => pts.len(),
        PathSpec::Composite(pieces) => pieces.iter().map(count_points).sum(),
        _ => 1,
    }
}

fn build_path(spec: &PathSpec, at: &str) -> Result<Arc<dyn Path>, ProblemError> {
    let lib = |e: Error| ProblemError::from_lib(at, e);
    Ok(match spec {
        PathSpec::Points(pts) => Arc::new(Spline::new(pts).map_err(lib)?),
        PathSpec::Line { start, end } => {
            let a = finite_pair(&format!("{at}.line.start"), *start)?;
            let b = finite_pair(&format!("{at}.line.end"), *end)?;
            Arc::new(Line::new(a, b).map_err(lib)?)
        }
        PathSpec::Arc {
            centre,
            radius,
            start_angle,
            sweep,
        } => {
            let c = finite_pair(&format!("{at}.arc.centre"), *centre)?;
            Arc::new(CircularArc::new(c, *radius, *start_angle, *sweep).map_err(lib)?)
        }
        PathSpec::Composite(pieces) => {
            if pieces.is_empty() {
                return Err(ProblemError::new(
                    format!("{at}.composite"),
                    "needs at least one piece",
                ));
            }
            let mut built: Vec<Box<dyn Path>> = vec![];
            for (i, p) in pieces.iter().enumerate() {
                built.push(Box::new(build_path(p, &format!("{at}.composite[{i}]"))?));
            }
            // Joints are checked to a micrometre: a file holds coordinates to a few digits.
            Arc::new(Composite::with_tolerance(built, 1e-6).map_err(|e| match e {
                Error::Discontinuous { index, gap, .. } => ProblemError::new(
                    format!("{at}.composite[{}]", index + 1),
                    format!("starts {gap} m away from where piece {index} ends"),
                ),
                other => lib(other),
            })?)
        }
    })
}

/// The field path of a parse error. serde names a missing or repeated key only by its
/// parent (`robot` for `robot.phi`): the key goes into the path here.
fn parse_error(path: &str, message: &str) -> ProblemError {
    // The root is ".", and "?" where the text ends or breaks before any key.
    let parent = if path == "." || path == "?" { "" } else { path };
    for (prefix, what) in [
        ("missing field `", "missing (a required field)"),
        ("duplicate field `", "given twice"),
    ] {
        if let Some(rest) = message.strip_prefix(prefix) {
            if let Some((key, _)) = rest.split_once('`') {
                let full = if parent.is_empty() {
                    key.to_string()
                } else {
                    format!("{parent}.{key}")
                };
                return ProblemError::new(full, what);
            }
        }
    }
    let path = if parent.is_empty() { "(file)" } else { parent };
    // A point of `points` (or a pair such as `start.position`) with another number of
    // coordinates: serde says "trailing characters" or "invalid length".
    let pair = path.ends_with(']') || path.ends_with("position");
    if pair && (message.starts_with("trailing characters") || message.starts_with("invalid length"))
    {
        return ProblemError::new(path, "must be a point [x, y]: two coordinates");
    }
    ProblemError::new(path, message)
}

/// A digest of the problem as parsed, whatever its layout: a refined law carries it, so a law
/// is never run on a problem it was not computed for.
fn problem_hash(text: &str) -> String {
    use sha2::{Digest, Sha256};
    // Keys sorted and numbers in shortest form: the same problem always hashes the same.
    let canonical = serde_json::from_str::<serde_json::Value>(text)
        .map(|v| v.to_string())
        .unwrap_or_else(|_| text.to_string());
    let digest = Sha256::digest(canonical.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

impl Problem {
    /// Parses and validates a problem file.
    ///
    /// # Errors
    /// A [`ProblemError`] naming the field: unknown fields, wrong types, missing fields,
    /// numbers that are not finite, and every check of the library's constructors.
    pub fn from_json(text: &str) -> Result<Self, ProblemError> {
        // A byte-order mark is not JSON, but editors write one.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if !text.trim_start().starts_with('{') {
            return Err(ProblemError::new("(file)", "expected a JSON object"));
        }
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: File = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
            let path = e.path().to_string();
            parse_error(&path, &e.into_inner().to_string())
        })?;
        // One object per file: text after it is an error, not ignored.
        de.end()
            .map_err(|e| ProblemError::new("(file)", format!("after the problem object: {e}")))?;
        let mut problem = Self::build(file)?;
        problem.hash = problem_hash(text);
        Ok(problem)
    }

    fn build(mut f: File) -> Result<Self, ProblemError> {
        let mut warnings = vec![];
        // Points that repeat the one before them, as real data has, are dropped with a
        // warning, except where each point has its own time.
        if !matches!(f.timing, TimingSpec::Times(_)) {
            drop_repeated(&mut f.path, "path", &mut warnings);
        }
        let robot = f.robot.robot()?;
        let limits = f.limits;
        limits
            .validate()
            .map_err(|e| ProblemError::from_lib("limits", e))?;
        let points = count_points(&f.path);
        if points > MAX_POINTS {
            return Err(ProblemError::new(
                "path",
                format!("has {points} points; at most {MAX_POINTS} are accepted"),
            ));
        }
        let path = build_path(&f.path, "path")?;
        let first = path.point(0.0);
        let position = match f.start.position {
            Some(p) => finite_pair("start.position", p)?,
            None => first,
        };
        let steering = SteeringSettings {
            eta: f.controller.eta,
            switching: f.controller.switching,
        };
        steering
            .validate()
            .map_err(|e| ProblemError::from_lib("controller", e))?;
        let heading = match f.start.heading {
            Some(h) if !(h.abs() <= MAX_HEADING) => {
                return Err(ProblemError::new(
                    "start.heading",
                    format!("must lie in [-{MAX_HEADING:e}, {MAX_HEADING:e}] rad, got {h}: an angle that large has lost its fraction of a turn"),
                ));
            }
            Some(h) => h,
            // No transient: the heading the closed loop settles to.
            None => ClosedLoopGeometry::steady_heading(path.as_ref(), position, &steering),
        };
        let mut start = Pose::new(position.x, position.y, heading)
            .map_err(|e| ProblemError::from_lib("start", e))?;
        // The refiner's rule, and positive: the simulator runs at it.
        let period = f.controller.period;
        crate::refine::check_period("controller.period", period)
            .and_then(|_| crate::error::positive("controller.period", period))
            .map_err(ProblemError::from)?;
        if let Some(moved) = ClosedLoopGeometry::condition_start(path.as_ref(), start, &steering) {
            warnings.push(Warning::StartHeadingMoved {
                from: start.heading,
                to: moved.heading,
            });
            start = moved;
        } else if ClosedLoopGeometry::turns_round(path.as_ref(), start, &steering) {
            warnings.push(Warning::StartTurnsRound {
                heading: start.heading,
                steady: ClosedLoopGeometry::steady_heading(path.as_ref(), position, &steering),
            });
        }
        let desired: Arc<dyn TimingLaw> = match (&f.timing, &f.path) {
            (TimingSpec::Speed(v), _) => Arc::new({
                crate::error::scale("speed", *v)
                    .map_err(|e| ProblemError::from_lib("timing", e))?;
                ConstantSpeed::new(*v, path.length())
                    .map_err(|e| ProblemError::from_lib("timing", e))?
            }),
            (TimingSpec::Times(times), PathSpec::Points(pts)) => {
                if times.len() != pts.len() {
                    return Err(ProblemError::new(
                        "timing.times",
                        format!(
                            "has {} entries, expected one per path point ({})",
                            times.len(),
                            pts.len()
                        ),
                    ));
                }
                let spline = Spline::new(pts).map_err(|e| ProblemError::from_lib("path", e))?;
                let s = spline.knot_arc_lengths();
                let mut s = s;
                // The first knot is at 0 by construction; the last at the length up to rounding.
                s[0] = 0.0;
                Arc::new(
                    SampledTiming::new(times.clone(), s)
                        .map_err(|e| ProblemError::from_lib("timing", e))?,
                )
            }
            (TimingSpec::Times(_), _) => {
                return Err(ProblemError::new(
                    "timing.times",
                    "needs a path given by points (one time per point)",
                ))
            }
        };
        let boundary = f.boundary.unwrap_or_default();
        let grid = match (f.grid, &f.path) {
            (Some(n), _) => n,
            (None, PathSpec::Points(pts)) => pts.len(),
            (None, _) => DEFAULT_GRID,
        };
        // The refiner's own checks of the grid and the boundary speeds, named as in the file.
        RefineSettings {
            grid: f.spacing.grid(grid),
            boundary,
            ..RefineSettings::default()
        }
        .validate()
        .map_err(|e| ProblemError::from_lib("", e))?;
        if grid < 100 {
            warnings.push(Warning::CoarseGrid { segments: grid });
        }
        Ok(Problem {
            robot,
            limits,
            start,
            steering,
            period,
            path,
            desired,
            boundary,
            objective: f.objective,
            grid,
            spacing: f.spacing,
            strict: f.strict,
            warnings,
            hash: String::new(),
        })
    }
}
