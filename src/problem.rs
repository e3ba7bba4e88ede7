//! The JSON problem file of the `diffdrive-refine` command-line tool, and its translation
//! into the library's objects. The format is documented in `FORMAT.md`.
//!
//! Every error names the offending field by its path in the file (`robot.phi`,
//! `path.composite[1].arc.radius`, `timing.times`), as [`ProblemError`].
//!
//! # Examples
//! ```
//! use diffdrive_refine::Problem;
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
//! # Ok::<(), diffdrive_refine::ProblemError>(())
//! ```

use std::sync::Arc as Shared;

use nalgebra::Vector2;
use serde::Deserialize;

use crate::error::Error;
use crate::path::{CircularArc, Composite, Line, Path, Spline};
use crate::refine::{Boundary, Limits, DEFAULT_MARGIN};
use crate::robot::{Robot, RobotSpec};
use crate::steering::{Pose, SteeringSettings, Switching};
use crate::timing::{ConstantSpeed, SampledTiming, TimingLaw};

/// A bad problem file: where (the field's path in the file) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ProblemError {
    /// The field's path, e.g. `robot.phi`.
    pub path: String,
    /// What was wrong with it.
    pub message: String,
}

impl ProblemError {
    fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        ProblemError {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A library error under `prefix`, unless its field already carries it.
    fn from_lib(prefix: &str, err: Error) -> Self {
        let text = err.to_string();
        match text.split_once(": ") {
            Some((field, rest)) if !field.contains(' ') => {
                let path = if field.starts_with(prefix) || prefix.is_empty() {
                    field.to_string()
                } else {
                    format!("{prefix}.{field}")
                };
                ProblemError::new(path, rest)
            }
            _ => ProblemError::new(prefix, text),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    robot: RobotSpec,
    limits: LimitsFields,
    start: StartFields,
    #[serde(default)]
    controller: ControllerFields,
    path: PathSpec,
    timing: TimingSpec,
    #[serde(default)]
    boundary: Option<Boundary>,
    #[serde(default)]
    objective: ObjectiveName,
    #[serde(default)]
    grid: Option<usize>,
    #[serde(default = "default_strict")]
    strict: bool,
}

fn default_strict() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitsFields {
    wheel_speed: f64,
    #[serde(default)]
    wheel_accel: Option<f64>,
    #[serde(default)]
    margin: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartFields {
    heading: f64,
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
}

fn default_eta() -> f64 {
    SteeringSettings::default().eta
}

impl Default for ControllerFields {
    fn default() -> Self {
        ControllerFields {
            eta: default_eta(),
            switching: Switching::default(),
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

/// What the `refine` command optimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveName {
    /// Minimum time.
    #[default]
    TimeOptimal,
    /// Closest to the desired schedule.
    MinimalWarp,
    /// Eq. (15) as a time scaling to the tight disc bound.
    GlobalRescale,
    /// The online scaling of eq. (18).
    OnlineGamma,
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
    /// The path.
    pub path: Shared<dyn Path>,
    /// The desired timing law along the path.
    pub desired: Shared<dyn TimingLaw>,
    /// Boundary speeds.
    pub boundary: Boundary,
    /// The objective of `refine`.
    pub objective: ObjectiveName,
    /// Grid segments.
    pub grid: usize,
    /// Re-solve until the dense resampling shows no excess (default on in files).
    pub strict: bool,
    /// Things the user should know about defaults that were taken.
    pub warnings: Vec<String>,
}

/// Segments used when the path is not given by points and `grid` is absent.
const DEFAULT_GRID: usize = 1000;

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

fn build_path(spec: &PathSpec, at: &str) -> Result<Shared<dyn Path>, ProblemError> {
    let lib = |e: Error| ProblemError::from_lib(at, e);
    Ok(match spec {
        PathSpec::Points(pts) => Shared::new(Spline::new(pts).map_err(lib)?),
        PathSpec::Line { start, end } => {
            let a = finite_pair(&format!("{at}.line.start"), *start)?;
            let b = finite_pair(&format!("{at}.line.end"), *end)?;
            Shared::new(Line::new(a, b).map_err(lib)?)
        }
        PathSpec::Arc {
            centre,
            radius,
            start_angle,
            sweep,
        } => {
            let c = finite_pair(&format!("{at}.arc.centre"), *centre)?;
            Shared::new(CircularArc::new(c, *radius, *start_angle, *sweep).map_err(lib)?)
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
            Shared::new(Composite::with_tolerance(built, 1e-6).map_err(|e| match e {
                Error::Discontinuous { index, gap, .. } => ProblemError::new(
                    format!("{at}.composite[{}]", index + 1),
                    format!("starts {gap} m away from where piece {index} ends"),
                ),
                other => lib(other),
            })?)
        }
    })
}

impl Problem {
    /// Parses and validates a problem file.
    ///
    /// # Errors
    /// A [`ProblemError`] naming the field: unknown fields, wrong types, missing fields,
    /// numbers that are not finite, and every check of the library's constructors.
    pub fn from_json(text: &str) -> Result<Self, ProblemError> {
        if !text.trim_start().starts_with('{') {
            return Err(ProblemError::new("(file)", "expected a JSON object"));
        }
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: File = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let path = if path == "." {
                "(file)".to_string()
            } else {
                path
            };
            ProblemError::new(path, e.into_inner().to_string())
        })?;
        Self::build(file)
    }

    fn build(f: File) -> Result<Self, ProblemError> {
        let mut warnings = vec![];
        let robot = Robot::try_from(f.robot).map_err(|e| ProblemError::from_lib("robot", e))?;
        let limits = Limits {
            wheel_speed: f.limits.wheel_speed,
            wheel_accel: f.limits.wheel_accel,
            margin: f.limits.margin.unwrap_or(DEFAULT_MARGIN),
        };
        limits
            .validate()
            .map_err(|e| ProblemError::from_lib("limits", e))?;
        let path = build_path(&f.path, "path")?;
        let first = path.point(0.0);
        let position = match f.start.position {
            Some(p) => finite_pair("start.position", p)?,
            None => first,
        };
        let start = Pose::new(position.x, position.y, f.start.heading)
            .map_err(|e| ProblemError::from_lib("start", e))?;
        let steering = SteeringSettings {
            eta: f.controller.eta,
            switching: f.controller.switching,
        };
        steering
            .validate()
            .map_err(|e| ProblemError::from_lib("controller", e))?;
        let desired: Shared<dyn TimingLaw> = match (&f.timing, &f.path) {
            (TimingSpec::Speed(v), _) => Shared::new(
                ConstantSpeed::new(*v, path.length())
                    .map_err(|e| ProblemError::from_lib("timing", e))?,
            ),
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
                Shared::new(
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
        for (name, v) in [
            ("boundary.start_speed", boundary.start_speed),
            ("boundary.end_speed", boundary.end_speed),
        ] {
            if let Some(v) = v {
                if !v.is_finite() || v < 0.0 {
                    return Err(ProblemError::new(
                        name,
                        format!("must be a finite speed >= 0, got {v}"),
                    ));
                }
            }
        }
        let grid = match (f.grid, &f.path) {
            (Some(n), _) => n,
            (None, PathSpec::Points(pts)) => pts.len(),
            (None, _) => DEFAULT_GRID,
        };
        if grid < 1 {
            return Err(ProblemError::new("grid", "needs at least 1 segment, got 0"));
        }
        if grid < 100 {
            warnings.push(format!(
                "grid: {grid} segments make a coarse timing law; set \"grid\" (e.g. 1000) for a finer one"
            ));
        }
        Ok(Problem {
            robot,
            limits,
            start,
            steering,
            path,
            desired,
            boundary,
            objective: f.objective,
            grid,
            strict: f.strict,
            warnings,
        })
    }
}
