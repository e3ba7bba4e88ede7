//! What the `diffdrive-refine` command-line tool does with a problem file, as library
//! functions: the binary only parses its arguments, writes files and draws plots, so tests
//! (and other front ends) run exactly the code a user runs.
//!
//! Every failure is a [`ProblemError`] whose path names the field of the problem file (or the
//! command-line option) it concerns, followed by the value and the bound: a library error is
//! translated here, with the context only the tool has (`controller.eta` for a closed loop that
//! does not reach the end, `timing` for a minimal-warp QP that fails, `strict` for an excess
//! it cannot remove).
//!
//! # Examples
//! ```
//! use diffdrive_refine::front::{Problem, tool};
//! let text = r#"{
//!   "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
//!   "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
//!   "start": {"heading": 3.0, "position": [0.0, 0.02]},
//!   "path": {"line": {"start": [0.0, 0.0], "end": [1.0, 0.0]}},
//!   "timing": {"speed": 0.3},
//!   "grid": 200
//! }"#;
//! let problem = Problem::from_json(text)?;
//! let done = tool::refine(&problem)?;
//! assert!(done.file.max_wheel_speed <= 10.0 && done.file.duration > 0.0);
//! assert_eq!(done.file.problem_hash, problem.hash);
//!
//! // The law read back is checked against the problem it is run on.
//! let law = tool::read_timing(&serde_json::to_string(&done.file)?, &problem, &done.geometry)?;
//! let (summary, _) =
//!     tool::simulate(&problem, &done.geometry, Some(law), tool::TimeLimit::cli(None), |_| {})?;
//! assert!(summary.arrived && summary.min_gamma == 1.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::compatibility::{check_compatibility, SufficientBound, Verdict};
use crate::controller::PathFollower;
use crate::error::Error;
use crate::front::problem::{Problem, ProblemError};
use crate::geometry::{ClosedLoopGeometry, Progress};
use crate::refine::{
    Boundary, Grid, Objective, ObjectiveKind, RefineSettings, Refined, RefinedTiming, Refiner,
    SolveStatus,
};
use crate::retime::{Goal, Retimer};
use crate::robot::{ReachableSet, SpeedBound};
use crate::sim::{simulate_stream, Record, SimSettings, SimSummary, StopReason};
use crate::sim::{validate_events, Event, EventRun, EventSettings};
use crate::steering::Switching;
use crate::timing::{SpeedLaw, SpeedSource, TimingLaw, Trajectory};
use crate::warning::Warning;

/// The refined-law file that `refine` writes and `simulate --timing` reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefinedFile {
    /// How the solver finished.
    pub status: SolveStatus,
    /// The objective.
    pub objective: ObjectiveKind,
    /// Duration of the law (s).
    pub duration: f64,
    /// Path arc length of the robot's projection at each node.
    pub s: Vec<f64>,
    /// Distance travelled by the CoM at each node: the law's own parameter.
    pub sigma: Vec<f64>,
    /// Node times (s).
    pub t: Vec<f64>,
    /// CoM speed leaving each node (the last entry: arriving at the end).
    pub speed: Vec<f64>,
    /// Largest wheel speed on the dense resampling.
    pub max_wheel_speed: f64,
    /// Largest wheel acceleration on the dense resampling, when it is limited.
    pub max_wheel_accel: Option<f64>,
    /// RMS deviation of the node times from the desired schedule, when there is one.
    pub schedule_deviation_rms: Option<f64>,
    /// Interior-point iterations of the last solve (0 for exact methods).
    pub solver_iterations: u32,
    /// Everything after parsing: heading profile, wheel path, solve and report (s).
    pub solve_seconds: f64,
    /// Things the user should know.
    pub warnings: Vec<Warning>,
    /// [`Problem::hash`] of the problem the law was computed for.
    pub problem_hash: String,
}

/// What [`refine`] computed: the closed loop, the law and its file.
#[derive(Debug, Clone)]
pub struct Refinement {
    /// The closed-loop geometry.
    pub geometry: ClosedLoopGeometry,
    /// The law and its report.
    pub refined: Refined,
    /// The file `refine` writes.
    pub file: RefinedFile,
}

/// The closed loop of the problem.
///
/// # Errors
/// A closed loop that does not reach the end names `controller.eta` (the approach angle sets
/// the progress along the path, $\cos\eta$ per metre travelled once sliding); a start that
/// projects onto the path's end names `start.position`; a path too long for the robot's scale
/// names `path` (or the boundary layer, when it is the thinner scale).
pub fn geometry(p: &Problem) -> Result<ClosedLoopGeometry, ProblemError> {
    ClosedLoopGeometry::new(p.robot, p.path.clone(), p.start, p.steering).map_err(|e| match e {
        Error::EndNotReached {
            travelled,
            s,
            length,
        } => {
            let switching = match p.steering.switching {
                Switching::Sign => "the sign law".to_string(),
                Switching::BoundaryLayer(eps) => format!("a boundary layer of {eps} m"),
            };
            ProblemError::new(
                "controller.eta",
                format!(
                    "with eta = {} rad and {switching} the robot travelled {travelled} m without reaching the end of the path (projection at s = {s} of {length} m); a smaller eta makes more progress along the path (cos(eta) per metre once on it)",
                    p.steering.eta
                ),
            )
        }
        other => ProblemError::from(other),
    })
}

fn verdict_json(v: &Verdict) -> Value {
    match v {
        Verdict::Compatible { peak, limit, .. } => json!({
            "verdict": "compatible", "peak_speed": peak.speed, "bound": limit, "t": peak.t, "s": peak.s,
        }),
        Verdict::Incompatible {
            peak,
            limit,
            excess,
        } => json!({
            "verdict": "incompatible", "peak_speed": peak.speed, "bound": limit, "excess": excess,
            "t": peak.t, "s": peak.s,
        }),
        Verdict::Undetermined {
            peak,
            sufficient,
            necessary,
        } => json!({
            "verdict": "undetermined", "peak_speed": peak.speed, "sufficient_bound": sufficient.1,
            "necessary_bound": necessary, "t": peak.t, "s": peak.s,
        }),
    }
}

/// The `check` command: the bounds of Theorems I and II and the tight disc, both verdicts and
/// the exact heading-aware check of the desired law, as JSON.
///
/// # Errors
/// As [`geometry`], and a non-finite figure (named by its key).
pub fn check(p: &Problem) -> Result<Value, ProblemError> {
    let set = ReachableSet::new(p.robot, p.limits.wheel_speed).map_err(ProblemError::from)?;
    let desired = p.schedule("check tests the desired trajectory (Theorems I and II)")?;
    let traj = Trajectory::new(p.path.clone(), desired.clone()).map_err(ProblemError::from)?;
    let geo = geometry(p)?;
    let law = SpeedLaw::new(desired.clone(), SpeedSource::PathArcLength);
    let exact = geo.check(&law, &set);
    let v = json!({
        "bounds": {
            "theorem_i": set.bound(SpeedBound::TheoremI),
            "theorem_ii": set.bound(SpeedBound::TheoremII),
            "tight_disc": set.bound(SpeedBound::TightDisc),
        },
        "theorem_ii": verdict_json(&check_compatibility(&traj, &set, SufficientBound::TheoremII)),
        "tight_disc": verdict_json(&check_compatibility(&traj, &set, SufficientBound::TightDisc)),
        "heading_aware": {
            "admissible": exact.admissible,
            "max_wheel_speed": exact.max_wheel_speed,
            "margin": exact.margin,
            "worst_s": exact.s,
            "worst_travel": exact.sigma,
            "speed_law": "desired speed by path arc length (eq. 18), no gamma",
        },
    });
    // serde_json writes a NaN or an infinity as null: refuse rather than print one.
    if let Some(key) = first_null(&v, String::new()) {
        return Err(ProblemError::new(
            key,
            "is not a finite number for this problem (the scales of robot, limits and path are too far apart)",
        ));
    }
    Ok(v)
}

/// The path of the first `null` in a JSON value.
fn first_null(v: &Value, here: String) -> Option<String> {
    match v {
        Value::Null => Some(here),
        Value::Object(m) => m.iter().find_map(|(k, x)| {
            let p = if here.is_empty() {
                k.clone()
            } else {
                format!("{here}.{k}")
            };
            first_null(x, p)
        }),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, x)| first_null(x, format!("{here}[{i}]"))),
        _ => None,
    }
}

/// A refiner's error as the tool reports it; `fastest` gives the time-optimal duration, which
/// says how far a desired timing is from what the limits allow.
fn refine_error(p: &Problem, e: Error, fastest: impl FnOnce() -> Option<f64>) -> ProblemError {
    match e {
        Error::Solver {
            problem,
            status,
            iterations,
        } if problem.is_minimal_warp() => {
            let against = fastest().map_or(String::new(), |f| {
                format!(" against the fastest admissible {f:.6e} s")
            });
            ProblemError {
                solver_status: Some(status.clone()),
                ..ProblemError::new(
                    "timing",
                    format!(
                        "the {problem} for this desired timing stopped with status {status} after {iterations} iterations (desired duration {:.6e} s{against}); a desired law closer to what the limits allow, or objective \"time_optimal\", avoids it",
                        p.desired.as_ref().map_or(f64::NAN, |d| d.duration())
                    ),
                )
            }
        }
        Error::Solver {
            problem,
            status,
            iterations,
        } => ProblemError {
            solver_status: Some(status.clone()),
            ..ProblemError::new(
                "objective",
                format!("the {problem} stopped with status {status} after {iterations} iterations"),
            )
        },
        Error::StrictNotMet {
            rounds,
            speed_excess,
            accel_excess,
        } => ProblemError::new(
            "strict",
            format!(
                "after {rounds} solves the dense resampling still exceeds the limits (wheel speed by {speed_excess:.3e}, acceleration by {accel_excess:.3e}, relative); set \"strict\": false to accept the law with a warning, or a finer \"grid\""
            ),
        ),
        Error::Infeasible { sigma, s, reason } => ProblemError::new(
            "limits",
            format!("no timing law exists: at travelled distance {sigma} m (path arc length {s} m) {reason}"),
        ),
        other => ProblemError::from(other),
    }
}

/// The problem's refiner on its closed loop `geo`: its grid, boundary speeds and `strict`.
fn refiner<'g>(p: &Problem, geo: &'g ClosedLoopGeometry) -> Result<Refiner<'g>, ProblemError> {
    let settings = RefineSettings {
        grid: p.spacing.grid(p.grid),
        boundary: p.boundary,
        strict: p.strict,
        period: p.period,
        ..RefineSettings::default()
    };
    Refiner::new(geo, p.limits, settings).map_err(|e| refine_error(p, e, || None))
}

/// The `refine` command: the closed loop, the law of the problem's objective, its file.
///
/// # Errors
/// A [`ProblemError`] naming the field: as [`geometry`], and every refinement failure (the
/// boundary speed that cannot be met with the largest admissible one, a grid with a segment
/// between two stops, `strict` that cannot remove an excess, a QP's status), and a figure that
/// is not finite.
pub fn refine(p: &Problem) -> Result<Refinement, ProblemError> {
    let start = Instant::now();
    let schedule = || p.schedule("the objective follows the desired timing");
    let objective = match p.objective {
        ObjectiveKind::TimeOptimal => Objective::TimeOptimal,
        ObjectiveKind::MinimalWarp => Objective::MinimalWarp(schedule()?.as_ref()),
        ObjectiveKind::GlobalRescale => {
            Objective::GlobalRescale(schedule()?.as_ref(), SufficientBound::TightDisc)
        }
        ObjectiveKind::OnlineGamma => Objective::OnlineGamma(schedule()?.as_ref()),
        ObjectiveKind::FlyingLap => return flying_lap(p, start),
    };
    let geometry = geometry(p)?;
    let refiner = refiner(p, &geometry)?;
    let refined = refiner.solve(objective).map_err(|e| {
        refine_error(p, e, || {
            let fastest = refiner.solve(Objective::TimeOptimal).ok()?;
            Some(fastest.report.duration)
        })
    })?;
    report(p, geometry, refined, start)
}

/// Laps of the unrolled track whose middle lap is the flying lap: the transient from the
/// start heading and the passes' free ends settle within a lap on either side.
const UNROLLED_LAPS: usize = 3;

/// The flying lap of a closed track: the speed where the lap closes is the steady one,
/// read off the time-optimal law of [`UNROLLED_LAPS`] laps with free ends at the start of
/// its middle lap; the lap is then solved with that speed at both of its ends.
fn flying_lap(p: &Problem, start: Instant) -> Result<Refinement, ProblemError> {
    let track = p.closed.as_ref().ok_or_else(|| {
        ProblemError::new(
            "objective",
            "\"flying_lap\" is the steady lap of a closed track: set path.closed to true",
        )
    })?;
    // Without an acceleration limit the speed may jump: every lap is the time-optimal lap.
    if p.limits.wheel_accel.is_none() {
        let geometry = geometry(p)?;
        let refined = refiner(p, &geometry)?
            .solve(Objective::TimeOptimal)
            .map_err(|e| refine_error(p, e, || None))?;
        return report(p, geometry, refined, start);
    }
    let unrolled = crate::path::Spline::closed(&track.points, UNROLLED_LAPS)
        .map_err(|e| ProblemError::from_lib("path", e))?;
    let lap_length = p.path.length();
    let long = Problem {
        path: Arc::new(unrolled),
        grid: p.grid * UNROLLED_LAPS,
        boundary: Boundary {
            free: true,
            ..Boundary::default()
        },
        ..p.clone()
    };
    let long_geo = geometry(&long)?;
    let long_law = refiner(&long, &long_geo)?
        .solve(Objective::TimeOptimal)
        .map_err(|e| refine_error(&long, e, || None))?;
    // The closed loop's travel where the projection passes the end of the first lap.
    let (sigma, _) = long_geo.travel_at(lap_length).ok_or_else(|| {
        ProblemError::new(
            "path",
            "the closed loop does not pass the end of the first lap (it stands still there)",
        )
    })?;
    let v = long_law.timing.speed_at(sigma);
    // The lap's own grid allows its ends a little less or more than the long one's nodes:
    // the lap is solved with the steady speed, lowered to what its ends admit.
    let mut speed = v;
    let geometry = geometry(p)?;
    for _ in 0..2 {
        let lap = Problem {
            boundary: Boundary {
                start_speed: Some(speed),
                end_speed: Some(speed),
                free: false,
            },
            ..p.clone()
        };
        match refiner(&lap, &geometry)?.solve(Objective::TimeOptimal) {
            Ok(refined) => return report(p, geometry, refined, start),
            Err(Error::BoundaryTooFast { largest, .. }) if largest < speed => speed = largest,
            Err(e) => return Err(refine_error(&lap, e, || None)),
        }
    }
    Err(ProblemError::new(
        "objective",
        format!("the flying lap's speed where the track closes ({v} m/s on {UNROLLED_LAPS} laps) is not admissible at the lap's ends: a finer grid"),
    ))
}

/// The file of a law `refined` on the problem's closed loop `geometry`.
fn report(
    p: &Problem,
    geometry: ClosedLoopGeometry,
    refined: Refined,
    start: Instant,
) -> Result<Refinement, ProblemError> {
    let r = &refined;
    let mut warnings = p.warnings.clone();
    warnings.extend(r.report.warnings.iter().cloned());
    let end = geometry.sample(geometry.travel());
    if end.offset.abs() > SimSettings::default().arrival_tolerance {
        warnings.push(Warning::EndsBesidePath {
            offset: end.offset.abs(),
        });
    }
    let file = RefinedFile {
        status: r.report.solver.status,
        objective: p.objective,
        duration: r.report.duration,
        s: r.path_arc_lengths().to_vec(),
        sigma: r.timing.nodes().to_vec(),
        t: r.timing.node_times().to_vec(),
        speed: r.timing.node_speeds(),
        max_wheel_speed: r.report.max_wheel_speed,
        max_wheel_accel: r.report.max_wheel_accel,
        schedule_deviation_rms: r.report.schedule_deviation.map(|d| d.rms),
        solver_iterations: r.report.solver.iterations,
        solve_seconds: start.elapsed().as_secs_f64(),
        warnings,
        problem_hash: p.hash.clone(),
    };
    finite_file(&file)?;
    Ok(Refinement {
        geometry,
        refined,
        file,
    })
}

/// Every number of a refined-law file is finite, or the file is not written.
fn finite_file(f: &RefinedFile) -> Result<(), ProblemError> {
    let scalars = [
        ("duration", Some(f.duration)),
        ("max_wheel_speed", Some(f.max_wheel_speed)),
        ("max_wheel_accel", f.max_wheel_accel),
        ("schedule_deviation_rms", f.schedule_deviation_rms),
    ];
    let arrays = [
        ("s", &f.s),
        ("sigma", &f.sigma),
        ("t", &f.t),
        ("speed", &f.speed),
    ];
    let bad = scalars
        .iter()
        .find(|(_, v)| v.is_some_and(|x| !x.is_finite()))
        .map(|(k, _)| k.to_string())
        .or_else(|| {
            arrays.iter().find_map(|(k, v)| {
                v.iter()
                    .position(|x| !x.is_finite())
                    .map(|i| format!("{k}[{i}]"))
            })
        });
    match bad {
        Some(key) => Err(ProblemError::new(
            "(problem)",
            format!("the refined law's {key} is not finite: the scales of robot, limits and path are too far apart for this grid"),
        )),
        None => Ok(()),
    }
}

/// Reads a refined-law file for `p`, whose closed loop is `geo`.
///
/// # Errors
/// Named by the file's key (`--timing.speed[3]`): a file that does not parse, a law for
/// another problem (its `problem_hash`), speeds that are negative or not finite, a segment
/// crossed at zero speed, nodes that do not end where this problem's robot ends, and node
/// times or speeds that give wheel speeds or accelerations above those the file reports (an
/// edited law).
pub fn read_timing(
    text: &str,
    p: &Problem,
    geo: &ClosedLoopGeometry,
) -> Result<RefinedTiming, ProblemError> {
    const AT: &str = "--timing";
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let de = &mut serde_json::Deserializer::from_str(text);
    let file: RefinedFile = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." {
            AT.to_string()
        } else {
            format!("{AT}.{path}")
        };
        ProblemError::new(path, e.into_inner().to_string())
    })?;
    de.end()
        .map_err(|e| ProblemError::new(AT, format!("after the law: {e}")))?;
    if file.problem_hash != p.hash {
        return Err(ProblemError::new(
            format!("{AT}.problem_hash"),
            format!(
                "{} is not this problem's {}: the law was refined for another problem (run refine on this file)",
                file.problem_hash, p.hash
            ),
        ));
    }
    if let Some(i) = file
        .speed
        .iter()
        .position(|v| !(*v >= 0.0 && v.is_finite()))
    {
        return Err(ProblemError::new(
            format!("{AT}.speed[{i}]"),
            format!("must be a finite speed >= 0, got {}", file.speed[i]),
        ));
    }
    if let Some(i) = file
        .speed
        .windows(2)
        .position(|w| w[0] == 0.0 && w[1] == 0.0)
    {
        return Err(ProblemError::new(
            format!("{AT}.speed[{i}]"),
            format!("segment {i} starts and ends at rest: the law would never cross it"),
        ));
    }
    let law = RefinedTiming::from_nodes(file.sigma.clone(), &file.t, &file.speed)
        .map_err(ProblemError::from)
        .map_err(|e| ProblemError::new(format!("{AT}.{}", e.path), e.message))?;
    let (end, travel) = (law.total_arc_length(), geo.travel());
    if (end - travel).abs() > 1e-6 * (1.0 + travel) {
        return Err(ProblemError::new(
            format!("{AT}.sigma"),
            format!("ends at {end} m but this problem's robot travels {travel} m: refined for another problem"),
        ));
    }
    // The law as read must do what its file says it does on this problem: times scaled or
    // speeds edited by hand show up as wheel speeds or accelerations above the reported ones.
    let settings = RefineSettings {
        grid: Grid::Nodes(file.sigma.clone()),
        period: p.period,
        ..RefineSettings::default()
    };
    let refiner = Refiner::new(geo, p.limits, settings)
        .map_err(|e| ProblemError::new(format!("{AT}.sigma"), e.to_string()))?;
    let (max_u, max_a) = refiner
        .measure(&law)
        .map_err(|e| ProblemError::new(format!("{AT}.sigma"), e.to_string()))?;
    let above = |measured: f64, reported: f64| measured > reported * (1.0 + 1e-9) + 1e-12;
    if above(max_u, file.max_wheel_speed) {
        return Err(ProblemError::new(
            format!("{AT}.t"),
            format!("the node times and speeds reach wheel speed {max_u} rad/s on this problem, above the {} the file reports: the law was edited", file.max_wheel_speed),
        ));
    }
    if let Some(reported) = file.max_wheel_accel.filter(|&a| above(max_a, a)) {
        return Err(ProblemError::new(
            format!("{AT}.t"),
            format!("the node times and speeds reach wheel acceleration {max_a} rad/s^2 on this problem, above the {reported} the file reports: the law was edited"),
        ));
    }
    // And against the problem's limits, not only the file's own figures (which an edit can
    // change too): beyond them only by the dense excess the law's own warning reports.
    let (speed_excess, accel_excess) = file
        .warnings
        .iter()
        .find_map(|w| match w {
            Warning::DenseExcess {
                speed_excess,
                accel_excess,
            } => Some((*speed_excess, *accel_excess)),
            _ => None,
        })
        .unwrap_or((0.0, 0.0));
    let over = |measured: f64, limit: f64, excess: f64| {
        above(
            measured,
            limit * (1.0 + excess.max(crate::refine::ROUNDING_EXCESS)),
        )
    };
    if over(max_u, p.limits.wheel_speed, speed_excess) {
        return Err(ProblemError::new(
            format!("{AT}.t"),
            format!("the node times and speeds reach wheel speed {max_u} rad/s on this problem, above its limit {}: the law was edited or refined for other limits", p.limits.wheel_speed),
        ));
    }
    if let Some(am) = p
        .limits
        .wheel_accel
        .filter(|&a| over(max_a, a, accel_excess))
    {
        return Err(ProblemError::new(
            format!("{AT}.t"),
            format!("the node times and speeds reach wheel acceleration {max_a} rad/s^2 on this problem, above its limit {am}: the law was edited or refined for other limits"),
        ));
    }
    Ok(law)
}

/// The duration a simulation is expected to take: the law's own, or for the desired law with
/// the online gamma, $\int d\sigma / \min(v_d, U_m / \max|q^\prime|)$ along the closed loop.
fn expected_duration(p: &Problem, geo: &ClosedLoopGeometry, law: Option<&RefinedTiming>) -> f64 {
    if let Some(l) = law {
        return l.duration();
    }
    let um = p.limits.wheel_speed;
    let mut cursor = 0;
    geo.node_sigmas()
        .zip(geo.node_sigmas().skip(1))
        .map(|(a, b)| {
            let smp = geo.sample_near(0.5 * (a + b), &mut cursor);
            let desired = p
                .desired
                .as_ref()
                .map_or(f64::INFINITY, |d| d.speed_at(smp.s));
            let v = desired.min(um / geo.wheel_path(&smp).max_rate());
            (b - a) / v
        })
        .sum()
}

/// Reads an events file (see [`crate::sim::Event`]): a JSON list, checked by
/// [`crate::sim::validate_events`].
///
/// # Errors
/// Named `--events` (with the index of the event where it helps): a file that does not
/// parse, an unknown kind or field, events out of time order or out of range.
pub fn read_events(text: &str) -> Result<Vec<Event>, ProblemError> {
    // A byte-order mark, as some editors write, is not part of the JSON (as for problems).
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let events: Vec<Event> = serde_json::from_str(text)
        .map_err(|e| ProblemError::new("--events", format!("does not parse: {e}")))?;
    validate_events(&events).map_err(|e| {
        let e = ProblemError::from(e);
        ProblemError::new(format!("--{}", e.path), e.message)
    })?;
    Ok(events)
}

/// `simulate --events`: the problem's law (its grid, boundary and `strict`; time-optimal, or
/// with objective `minimal_warp` the minimal warp of its timing), re-timed at each event by a
/// [`Retimer`] to the same goal (or, with `retime` off, only the online gamma
/// scaling to the new limits). Each record goes to `sink`; the run's re-times are in the
/// result.
///
/// # Errors
/// As [`refine`] for the law, [`Retimer::new`] (the problem needs an acceleration limit),
/// a time limit over [`crate::sim::MAX_TICKS`] periods, and the scenario's errors.
pub fn simulate_scenario<S: FnMut(&Record)>(
    p: &Problem,
    geo: &ClosedLoopGeometry,
    events: &[Event],
    (retime, max_time): (bool, Option<f64>),
    sink: S,
) -> Result<EventRun, ProblemError> {
    let refiner = refiner(p, geo)?;
    let goal = match p.objective {
        ObjectiveKind::TimeOptimal => Goal::Fastest,
        ObjectiveKind::MinimalWarp => Goal::Schedule(
            p.schedule("the re-times keep to the desired timing")?
                .clone(),
        ),
        other => {
            return Err(ProblemError::new(
                "objective",
                format!(
                    "simulate --events re-times to \"time_optimal\" or \"minimal_warp\", not {}",
                    serde_json::to_string(&other).unwrap_or_default()
                ),
            ))
        }
    };
    let mut retimer =
        Retimer::with_goal(&refiner, goal).map_err(|e| refine_error(p, e, || None))?;
    // Twice the law with every wait, plus a second, unless given.
    let waits: f64 = events
        .iter()
        .map(|e| match e {
            Event::Stop { wait, .. } => wait.unwrap_or(0.0),
            _ => 0.0,
        })
        .sum();
    let max_time_given = max_time;
    let (max_time, field) = match max_time {
        Some(t) => (t, "--max-time"),
        None => (
            2.0 * (retimer.original().report.duration + waits) + 1.0,
            "--events",
        ),
    };
    let sim = SimSettings {
        max_time,
        period: p.period,
        ..SimSettings::default()
    };
    sim.validate()
        .map_err(|e| ProblemError::new(field, ProblemError::from(e).message))?;
    let mut follower = PathFollower::new(
        p.robot,
        p.path.clone(),
        p.steering,
        retimer.original().speed_law(),
        Some(p.limits.wheel_speed),
    )
    .map_err(ProblemError::from)?;
    let settings = EventSettings {
        sim,
        retime,
        follow_law: max_time_given.is_none(),
        ..EventSettings::default()
    };
    crate::sim::simulate_events(
        &mut retimer,
        &mut follower,
        p.start,
        events,
        &settings,
        sink,
    )
    .map_err(|e| match e {
        // The event by its place in the file, as the events' validation names it.
        Error::PushTooFar { event, .. } => {
            ProblemError::new(format!("--events[{event}]"), e.message())
        }
        e => ProblemError::from(e),
    })
}

/// A simulation's time limit: `seconds` when given, else what the law in force needs; `option`
/// names the setting that gives it, in errors (`--max-time` on the command line).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeLimit {
    /// The limit (s), or `None` for twice the expected duration plus a second.
    pub seconds: Option<f64>,
    /// The setting's name.
    pub option: &'static str,
}

impl TimeLimit {
    /// The command line's `--max-time`.
    pub const fn cli(seconds: Option<f64>) -> Self {
        TimeLimit {
            seconds,
            option: "--max-time",
        }
    }
}

/// The `simulate` command: the Theorem III follower on the problem, following `law` by
/// distance travelled when given (a refined law read by [`read_timing`]), else the desired
/// timing by arc length with the online gamma of eq. (18). Each record goes to `sink`.
///
/// The time limit is `limit.seconds` when given, else twice the expected duration (the law's
/// own; for the desired law, along the closed loop at the speed gamma leaves it) plus a second.
///
/// # Errors
/// A time limit over [`crate::sim::MAX_TICKS`] control periods (named by `limit.option`, or
/// `timing` when it comes from the law), and as [`geometry`].
pub fn simulate<S: FnMut(&Record)>(
    p: &Problem,
    geo: &ClosedLoopGeometry,
    law: Option<RefinedTiming>,
    limit: TimeLimit,
    sink: S,
) -> Result<(SimSummary, StopReason), ProblemError> {
    let (max_time, field) = match limit.seconds {
        Some(t) => (t, limit.option),
        None => (
            2.0 * expected_duration(p, geo, law.as_ref()) + 1.0,
            if law.is_some() { "--timing" } else { "timing" },
        ),
    };
    let settings = SimSettings {
        max_time,
        period: p.period,
        ..SimSettings::default()
    };
    // The settings' own check (positive, at most MAX_TICKS periods), named by what set the
    // time limit.
    settings.validate().map_err(|e| {
        ProblemError::new(
            field,
            format!(
                "a simulation of {max_time:.3e} s is {:.3e} control periods of {} s: {}; pass {} to simulate a part",
                max_time / settings.period,
                settings.period,
                ProblemError::from(e).message,
                limit.option
            ),
        )
    })?;
    let by_travel = law.is_some();
    let speed_law = match law {
        Some(l) => SpeedLaw::new(Arc::new(l), SpeedSource::Travel),
        None => SpeedLaw::new(
            p.schedule("without a law (--timing) the simulation runs the desired timing")?
                .clone(),
            SpeedSource::PathArcLength,
        ),
    };
    let mut follower = PathFollower::new(
        p.robot,
        p.path.clone(),
        p.steering,
        speed_law,
        Some(p.limits.wheel_speed),
    )
    .map_err(ProblemError::from)?;
    if by_travel {
        follower.set_progress(Some(Progress::new(Arc::new(geo.clone()))));
    }
    simulate_stream(&mut follower, p.start, &settings, sink).map_err(ProblemError::from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::{ConvexFailure, ConvexProblem};

    /// A minimal-warp solver that stops is named by the desired timing, with its status, the
    /// desired duration and the fastest admissible one; any other solver by the objective.
    #[test]
    fn a_failed_minimal_warp_names_the_timing_with_its_status() {
        let text = r#"{
          "robot": {"wheel_radius": 0.0346, "com_distance": 0.05, "phi": 0.63},
          "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
          "path": {"line": {"start": [0.0, 0.0], "end": [1.0, 0.0]}},
          "timing": {"speed": 0.3}, "objective": "minimal_warp", "grid": 200
        }"#;
        let p = Problem::from_json(text).expect("valid");
        let failed = |problem| Error::Solver {
            problem,
            status: ConvexFailure::MaxIterations,
            iterations: 200,
        };
        let e = refine_error(&p, failed(ConvexProblem::MinimalWarpGaussNewton), || {
            Some(4.25)
        });
        assert_eq!(e.path, "timing", "{e}");
        assert_eq!(e.solver_status, Some(ConvexFailure::MaxIterations));
        for part in [
            "status",
            "after 200 iterations",
            "desired duration 3.333333e0 s",
            "against the fastest admissible 4.250000e0 s",
        ] {
            assert!(e.message.contains(part), "{part}: {e}");
        }
        let e = refine_error(&p, failed(ConvexProblem::TimeOptimalSocp), || None);
        assert_eq!(e.path, "objective", "{e}");
    }
}
