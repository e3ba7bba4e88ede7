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

/// A problem for `diffdrive-refine`: a differential-drive robot, its wheel limits, a path and
/// what to compute (FORMAT.md explains every key).
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "diffdrive-refine problem")]
struct File {
    /// The robot: the paper's `com_distance` and `phi`, or its `track_width` and `point_ahead`.
    robot: RobotFields,
    /// Wheel limits (rad/s, rad/s^2) and the safety margin.
    limits: Limits,
    /// The start pose (default: the path's first point, in the steady heading).
    #[serde(default)]
    start: StartFields,
    /// The direction law of Theorem III and the control period.
    #[serde(default)]
    controller: ControllerFields,
    /// The path.
    path: PathFields,
    /// The desired timing: needed by the objectives that keep or scale a schedule.
    #[serde(default)]
    timing: Option<TimingSpec>,
    /// Speeds at the ends (default: at rest under an acceleration limit).
    #[serde(default)]
    boundary: Option<Boundary>,
    /// What `refine` computes (default `time_optimal`).
    #[serde(default)]
    objective: ObjectiveKind,
    /// Grid segments (default: one per path point, or 1000).
    #[serde(default)]
    grid: Option<usize>,
    /// How the grid's segments are spaced (default `graded`).
    #[serde(default)]
    spacing: Spacing,
    /// Re-solve until the dense resampling shows no excess over the limits (default true).
    #[serde(default = "default_strict")]
    strict: bool,
}

/// The problem file's JSON Schema (draft 2020-12), generated from the types the parser reads
/// it with, so the two cannot drift apart. It states the keys, their types and which are
/// required; the checks of values (ranges, one path kind) are the parser's.
pub fn schema() -> serde_json::Value {
    schemars::schema_for!(File).to_value()
}

fn default_strict() -> bool {
    true
}

/// The robot as the paper gives it (`com_distance`, `phi`) or by its dimensions
/// (`track_width`, `point_ahead`, see [`Robot::from_dimensions`]).
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct RobotFields {
    /// Wheel radius r (m).
    wheel_radius: f64,
    /// The paper's L: distance from the wheels' midpoint to the controlled point (m).
    #[serde(default)]
    com_distance: Option<f64>,
    /// The paper's phi (rad, in (0, pi/2)).
    #[serde(default)]
    phi: Option<f64>,
    /// Distance between the wheels' contact points (m).
    #[serde(default)]
    track_width: Option<f64>,
    /// Distance of the controlled point ahead of the axle (m).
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

#[derive(Debug, Clone, Default, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct StartFields {
    /// Heading beta (rad; default the steady heading, or a ROS path's first orientation).
    #[serde(default)]
    heading: Option<f64>,
    /// Position [x, y] (m; default the path's first point).
    #[serde(default)]
    position: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct ControllerFields {
    /// The approach angle eta (rad, in (0, pi/2)).
    #[serde(default = "default_eta")]
    eta: f64,
    /// `"sign"` (the paper's) or `{"boundary_layer": eps}`.
    #[serde(default)]
    switching: Switching,
    /// The control period (s).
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

/// A path in the problem file: exactly one of its kinds (`points`, `csv`, `ros_path`, `line`,
/// `arc`, `composite`), with `closed` and `laps` for a track of points.
#[derive(Debug, Clone, Default, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct PathFields {
    /// Points `[x, y]` (m) that a cubic spline interpolates.
    #[serde(default)]
    points: Option<Vec<[f64; 2]>>,
    /// A CSV file of points (relative to the problem file): columns by header.
    #[serde(default)]
    csv: Option<String>,
    /// The CSV's x and y columns (default `["x", "y"]`).
    #[serde(default)]
    columns: Option<[String; 2]>,
    /// A ROS `nav_msgs/Path` as YAML (`ros2 topic echo --once`), relative to the problem file.
    #[serde(default)]
    ros_path: Option<String>,
    /// A straight segment.
    #[serde(default)]
    line: Option<LineFields>,
    /// A circular arc.
    #[serde(default)]
    arc: Option<ArcFields>,
    /// Pieces joined end to start.
    #[serde(default)]
    composite: Option<Vec<PathFields>>,
    /// The points make a closed track: a periodic spline, back to the first point.
    #[serde(default)]
    closed: bool,
    /// Laps of a closed track (default 1).
    #[serde(default)]
    laps: Option<usize>,
}

#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct LineFields {
    start: [f64; 2],
    end: [f64; 2],
}

#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct ArcFields {
    centre: [f64; 2],
    radius: f64,
    start_angle: f64,
    sweep: f64,
}

/// A path spec once its files are read: what the path is built from.
#[derive(Debug, Clone)]
enum PathSpec {
    Points {
        points: Vec<[f64; 2]>,
        /// `Some(laps)` for a closed track.
        laps: Option<usize>,
    },
    Line(LineFields),
    Arc(ArcFields),
    Composite(Vec<PathSpec>),
}

/// A closed track: its points (once) and laps, from which the objectives that need a lap
/// build theirs.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedTrack {
    /// The track's points, once round (the closing chord back to the first is implied).
    pub points: Arc<[[f64; 2]]>,
    /// Laps the path runs.
    pub laps: usize,
}

/// Where relative file names in a problem are found, and what the files held (hashed with
/// the problem, so a law is bound to the data it was computed from).
struct Sources<'a> {
    dir: Option<&'a std::path::Path>,
    /// What the files gave (the points and heading, not the columns not read), hashed.
    texts: Vec<String>,
    /// The first pose's heading of a ROS path at the top level.
    heading: Option<f64>,
}

impl Sources<'_> {
    fn read(&mut self, name: &str, field: &str) -> Result<String, ProblemError> {
        let file = std::path::Path::new(name);
        let file = match self.dir {
            Some(dir) if file.is_relative() => dir.join(file),
            _ => file.to_path_buf(),
        };
        super::path_files::read_text(&file, field)
    }
}

/// Most laps times points a closed track may have.
fn check_laps(points: usize, laps: usize, at: &str) -> Result<(), ProblemError> {
    if laps == 0 {
        return Err(ProblemError::new(
            format!("{at}.laps"),
            "must be at least 1",
        ));
    }
    if points.saturating_mul(laps) > MAX_POINTS {
        return Err(ProblemError::new(
            format!("{at}.laps"),
            format!("{laps} laps of {points} points make more than {MAX_POINTS} points, the most accepted"),
        ));
    }
    Ok(())
}

/// The spec of `fields` (at `at`), its files read.
fn resolve(
    fields: &PathFields,
    at: &str,
    sources: &mut Sources<'_>,
    top: bool,
) -> Result<PathSpec, ProblemError> {
    // The kinds given, each with its value: exactly one is allowed.
    let given: Vec<(&str, Kind<'_>)> = [
        fields
            .points
            .as_deref()
            .map(|p| ("points", Kind::Points(p))),
        fields.csv.as_deref().map(|f| ("csv", Kind::Csv(f))),
        fields
            .ros_path
            .as_deref()
            .map(|f| ("ros_path", Kind::RosPath(f))),
        fields.line.as_ref().map(|l| ("line", Kind::Line(l))),
        fields.arc.as_ref().map(|a| ("arc", Kind::Arc(a))),
        fields
            .composite
            .as_deref()
            .map(|c| ("composite", Kind::Composite(c))),
    ]
    .into_iter()
    .flatten()
    .collect();
    let all = "points, csv, ros_path, line, arc or composite";
    let (_, value) = match &given[..] {
        [one] => *one,
        [] => return Err(ProblemError::new(at, format!("needs one of {all}"))),
        _ => {
            let names: Vec<&str> = given.iter().map(|g| g.0).collect();
            return Err(ProblemError::new(
                at,
                format!("gives {}: one of {all}, not several", names.join(" and ")),
            ));
        }
    };
    let of_points = matches!(value, Kind::Points(_) | Kind::Csv(_) | Kind::RosPath(_));
    if fields.columns.is_some() && !matches!(value, Kind::Csv(_)) {
        return Err(ProblemError::new(
            format!("{at}.columns"),
            "names the columns of a csv path; there is none here",
        ));
    }
    if fields.closed && !of_points {
        return Err(ProblemError::new(
            format!("{at}.closed"),
            "closes a track of points (points, csv or ros_path), not a line, arc or composite",
        ));
    }
    if fields.closed && !top {
        return Err(ProblemError::new(
            format!("{at}.closed"),
            "a piece of a composite path cannot be closed: the track is the whole path",
        ));
    }
    if fields.laps.is_some() && !fields.closed {
        return Err(ProblemError::new(
            format!("{at}.laps"),
            "runs a closed track: set closed to true",
        ));
    }
    let read = |points: Vec<[f64; 2]>, field: String, sources: &mut Sources<'_>| {
        if points.len() < 2 {
            return Err(ProblemError::new(
                field,
                format!("holds {} point(s); a path needs at least 2", points.len()),
            ));
        }
        sources.texts.push(format!("{points:?}"));
        Ok(points)
    };
    let points = |points: Vec<[f64; 2]>| -> Result<PathSpec, ProblemError> {
        let laps = fields.closed.then_some(fields.laps.unwrap_or(1));
        if let Some(laps) = laps {
            check_laps(points.len(), laps, at)?;
        }
        Ok(PathSpec::Points { points, laps })
    };
    match value {
        Kind::Points(pts) => points(pts.to_vec()),
        Kind::Csv(name) => {
            let field = format!("{at}.csv");
            let text = sources.read(name, &field)?;
            let default = ["x".to_string(), "y".to_string()];
            let cols = fields.columns.as_ref().unwrap_or(&default);
            let pts = super::path_files::read_csv(&text, [&cols[0], &cols[1]], &field)?;
            points(read(pts, field, sources)?)
        }
        Kind::RosPath(name) => {
            let field = format!("{at}.ros_path");
            let text = sources.read(name, &field)?;
            let ros = super::path_files::read_ros_path(&text, &field)?;
            if top {
                sources.heading = ros.heading;
            }
            sources.texts.push(format!("{:?}", ros.heading));
            points(read(ros.points, field, sources)?)
        }
        Kind::Line(line) => Ok(PathSpec::Line(line.clone())),
        Kind::Arc(arc) => Ok(PathSpec::Arc(arc.clone())),
        Kind::Composite(pieces) => {
            let mut out = Vec::with_capacity(pieces.len());
            for (i, piece) in pieces.iter().enumerate() {
                out.push(resolve(
                    piece,
                    &format!("{at}.composite[{i}]"),
                    sources,
                    false,
                )?);
            }
            Ok(PathSpec::Composite(out))
        }
    }
}

/// One path kind of a [`PathFields`], with its value.
#[derive(Clone, Copy)]
enum Kind<'a> {
    Points(&'a [[f64; 2]]),
    Csv(&'a str),
    RosPath(&'a str),
    Line(&'a LineFields),
    Arc(&'a ArcFields),
    Composite(&'a [PathFields]),
}

#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum TimingSpec {
    /// A constant speed along the path (m/s).
    Speed(f64),
    /// A time for each path point (s), from 0.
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
    /// The desired timing law along the path (the file's `timing`; only the objectives that
    /// keep or scale a schedule need one).
    pub desired: Option<Arc<dyn TimingLaw>>,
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
    /// The closed track, when the path is one (`path.closed`).
    pub closed: Option<ClosedTrack>,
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
        PathSpec::Points { points: pts, laps } => {
            // A closed track's last point may repeat its first: the track closes there anyway.
            if laps.is_some() && pts.len() > 1 {
                if let (Some(&a), Some(&b)) = (pts.first(), pts.last()) {
                    if crate::path::chord_parameter(0.0, b, a).is_none() {
                        pts.pop();
                    }
                }
            }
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
        PathSpec::Points { points, laps } => points.len() * laps.unwrap_or(1),
        PathSpec::Composite(pieces) => pieces.iter().map(count_points).sum(),
        _ => 1,
    }
}

fn build_path(spec: &PathSpec, at: &str) -> Result<Arc<dyn Path>, ProblemError> {
    let lib = |e: Error| ProblemError::from_lib(at, e);
    Ok(match spec {
        PathSpec::Points { points, laps: None } => Arc::new(Spline::new(points).map_err(lib)?),
        PathSpec::Points {
            points,
            laps: Some(laps),
        } => Arc::new(Spline::closed(points, *laps).map_err(lib)?),
        PathSpec::Line(LineFields { start, end }) => {
            let a = finite_pair(&format!("{at}.line.start"), *start)?;
            let b = finite_pair(&format!("{at}.line.end"), *end)?;
            Arc::new(Line::new(a, b).map_err(lib)?)
        }
        PathSpec::Arc(ArcFields {
            centre,
            radius,
            start_angle,
            sweep,
        }) => {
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
    // The root is ".", and "?" where the text ends or breaks before any key (also inside an
    // object: `controller.?` is the object `controller`).
    let path = path.strip_suffix(".?").unwrap_or(path);
    let parent = if path == "." || path == "?" { "" } else { path };
    if let Some(rest) = message.strip_prefix("EOF while parsing") {
        let at = if parent.is_empty() { "(file)" } else { parent };
        return ProblemError::new(
            at,
            format!("the file ends before this is complete (EOF while parsing{rest})"),
        );
    }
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
    // A JSON syntax error where a value should be (an unquoted word, a trailing comma):
    // serde says "expected value"; say what a value is.
    if let Some(rest) = message.strip_prefix("expected value") {
        return ProblemError::new(
            path,
            format!("is not a JSON value{rest}: a string needs double quotes (\"time_optimal\"), a number is plain (0.3), an object braces"),
        );
    }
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
fn problem_hash(text: &str, files: &[String]) -> String {
    use sha2::{Digest, Sha256};
    // Keys sorted and numbers in shortest form: the same problem always hashes the same.
    let canonical = serde_json::from_str::<serde_json::Value>(text)
        .map(|v| v.to_string())
        .unwrap_or_else(|_| text.to_string());
    let mut hasher = Sha256::new();
    hasher.update(canonical.as_bytes());
    // The files the problem names, each after its length: a law is bound to the data too.
    for f in files {
        hasher.update((f.len() as u64).to_le_bytes());
        hasher.update(f.as_bytes());
    }
    let digest = hasher.finalize();
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

impl Problem {
    /// Parses and validates a problem file; the files it names (`path.csv`, `path.ros_path`)
    /// are found relative to the current directory. See [`Problem::from_json_in`].
    ///
    /// # Errors
    /// A [`ProblemError`] naming the field: unknown fields, wrong types, missing fields,
    /// numbers that are not finite, and every check of the library's constructors.
    pub fn from_json(text: &str) -> Result<Self, ProblemError> {
        Self::from_json_in(text, None)
    }

    /// Reads and validates the problem file `file` (at most
    /// [`MAX_FILE_BYTES`](super::path_files::MAX_FILE_BYTES)); the files it names are found
    /// relative to its directory.
    ///
    /// # Errors
    /// As [`Problem::from_json`], and a file that cannot be read, named by its path.
    pub fn read(file: &std::path::Path) -> Result<Self, ProblemError> {
        let text = super::path_files::read_text(file, &file.display().to_string())?;
        Self::from_json_in(&text, file.parent())
    }

    /// Parses and validates a problem file whose relative file names are found in `dir`
    /// (the current directory when `None`). Its [`hash`](Problem::hash) covers those files'
    /// contents too.
    ///
    /// # Errors
    /// As [`Problem::from_json`]; a file named in it that cannot be read or does not hold a
    /// path is named by its field (`path.csv`).
    pub fn from_json_in(text: &str, dir: Option<&std::path::Path>) -> Result<Self, ProblemError> {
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
        let mut sources = Sources {
            dir: dir.filter(|d| !d.as_os_str().is_empty()),
            texts: vec![],
            heading: None,
        };
        let spec = resolve(&file.path, "path", &mut sources, true)?;
        let mut problem = Self::build(file, spec, sources.heading)?;
        problem.hash = problem_hash(text, &sources.texts);
        Ok(problem)
    }

    fn build(f: File, mut spec: PathSpec, ros_heading: Option<f64>) -> Result<Self, ProblemError> {
        let mut warnings = vec![];
        // Points that repeat the one before them, as real data has, are dropped with a
        // warning, except where each point has its own time.
        if !matches!(f.timing, Some(TimingSpec::Times(_))) {
            drop_repeated(&mut spec, "path", &mut warnings);
        }
        let closed = match &spec {
            PathSpec::Points {
                points,
                laps: Some(laps),
            } => Some(ClosedTrack {
                points: points.clone().into(),
                laps: *laps,
            }),
            _ => None,
        };
        check_objective(&f, closed.as_ref())?;
        let robot = f.robot.robot()?;
        let limits = f.limits;
        limits
            .validate()
            .map_err(|e| ProblemError::from_lib("limits", e))?;
        let points = count_points(&spec);
        if points > MAX_POINTS {
            return Err(ProblemError::new(
                "path",
                format!("has {points} points; at most {MAX_POINTS} are accepted"),
            ));
        }
        let path = build_path(&spec, "path")?;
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
        let heading = match f.start.heading.or(ros_heading) {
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
        let desired: Option<Arc<dyn TimingLaw>> = match (&f.timing, &spec) {
            (None, _) => None,
            (Some(TimingSpec::Speed(v)), _) => Some(Arc::new({
                crate::error::scale("speed", *v)
                    .map_err(|e| ProblemError::from_lib("timing", e))?;
                ConstantSpeed::new(*v, path.length())
                    .map_err(|e| ProblemError::from_lib("timing", e))?
            })),
            (
                Some(TimingSpec::Times(times)),
                PathSpec::Points {
                    points: pts,
                    laps: None,
                },
            ) => {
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
                Some(Arc::new(
                    SampledTiming::new(times.clone(), s)
                        .map_err(|e| ProblemError::from_lib("timing", e))?,
                ))
            }
            (Some(TimingSpec::Times(_)), _) => {
                return Err(ProblemError::new(
                    "timing.times",
                    "needs an open path given by points (one time per point); a closed track runs its points more than once",
                ))
            }
        };
        let boundary = f.boundary.unwrap_or_default();
        let grid = match (f.grid, &spec) {
            (Some(n), _) => n,
            (None, PathSpec::Points { points, laps }) => points.len() * laps.unwrap_or(1),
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
            closed,
            warnings,
            hash: String::new(),
        })
    }

    /// The desired timing, which `use_` (what needs it, for the message) cannot do without.
    ///
    /// # Errors
    /// `timing: missing` with `use_`, when the problem has no `timing`.
    pub fn schedule(&self, use_: &str) -> Result<&Arc<dyn TimingLaw>, ProblemError> {
        self.desired.as_ref().ok_or_else(|| {
            ProblemError::new(
                "timing",
                format!("missing: {use_}; give timing.speed or timing.times"),
            )
        })
    }
}

/// The objective's needs: a schedule for those that keep or scale one, a closed track of one
/// lap (and no boundary speeds, which the lap sets) for the flying lap.
fn check_objective(f: &File, closed: Option<&ClosedTrack>) -> Result<(), ProblemError> {
    let name = |k: ObjectiveKind| {
        serde_json::to_value(k)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    };
    match f.objective {
        ObjectiveKind::MinimalWarp | ObjectiveKind::GlobalRescale | ObjectiveKind::OnlineGamma
            if f.timing.is_none() =>
        {
            Err(ProblemError::new(
                "timing",
                format!(
                    "missing: objective \"{}\" follows the desired timing; give timing.speed or timing.times",
                    name(f.objective)
                ),
            ))
        }
        ObjectiveKind::FlyingLap => match closed {
            None => Err(ProblemError::new(
                "objective",
                "\"flying_lap\" is the steady lap of a closed track: set path.closed to true",
            )),
            Some(track) if track.laps != 1 => Err(ProblemError::new(
                "path.laps",
                format!("the flying lap is one lap, got {}; \"time_optimal\" runs several from the start", track.laps),
            )),
            Some(_) if f.boundary.is_some() => Err(ProblemError::new(
                "boundary",
                "the flying lap starts and ends at the speed of the steady lap: no boundary speeds",
            )),
            Some(_) => Ok(()),
        },
        _ => Ok(()),
    }
}
