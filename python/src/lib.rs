//! Python bindings of `diffdrive-refine`: the native module `diffdrive_refine._native`.
//!
//! The Python package (`python/diffdrive_refine/__init__.py`) builds problems from keyword
//! arguments and numpy arrays as the problem files of the command-line tool (`FORMAT.md`),
//! so the bindings go through the same code as the CLI (`diffdrive_refine::front::tool`) and give the
//! same results. Long work (refinement, simulation) runs with the interpreter detached, so
//! other Python threads go on; `refine_many` spreads a list of problems over a pool of Rust
//! threads. Errors become the package's exceptions: `ProblemError` (a `ValueError` with the
//! field path) and `SolverError` (with Clarabel's status).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use diffdrive_refine::front::tool::{self, RefinedFile, Refinement};
use diffdrive_refine::{
    front::Problem as CoreProblem,
    front::ProblemError,
    geometry::ClosedLoopGeometry,
    refine::shared_time_optimal as core_shared,
    refine::{RefinedTiming, SharedMember, SharedRefined, SharedSettings, MAX_SHARED_SEGMENTS},
    robot::Robot as CoreRobot,
    robot::{ReachableSet, SpeedBound},
    sim::{Record, SimSummary, StopReason},
    timing::TimingLaw,
    warning::Warning,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyList;

/// The extension's own allocations reuse the memory they free (glibc's malloc maps a large
/// buffer afresh each time, and every page of it faults again on first touch).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The package's exception for `e`: `SolverError(message, field, status)` when a solver
/// stopped without a usable solution, else `ProblemError(message, field)`. Both classes live
/// in the Python package, so that they subclass `ValueError` and `RuntimeError` there.
fn raise(py: Python<'_>, e: ProblemError) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let package = py.import("diffdrive_refine")?;
        let value = match &e.solver_status {
            Some(status) => package.getattr("SolverError")?.call1((
                e.message.clone(),
                e.path.clone(),
                status.to_string(),
            ))?,
            None => package
                .getattr("ProblemError")?
                .call1((e.message.clone(), e.path.clone()))?,
        };
        Ok(PyErr::from_value(value))
    })();
    made.unwrap_or_else(|err| err)
}

/// A library error outside a problem file (a constructor's argument).
fn raise_lib(py: Python<'_>, e: diffdrive_refine::Error) -> PyErr {
    raise(py, ProblemError::from(e))
}

/// `f` on a float or on each element of a 1-D array: a float or a new array.
/// `f` of a float or of each entry of a 1-D array `x` (the argument `field`), which must be
/// finite: a law has no value at NaN.
fn map_values(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    field: &str,
    f: impl Fn(f64) -> f64,
) -> PyResult<Py<PyAny>> {
    let finite = |v: f64| -> PyResult<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(raise(
                py,
                ProblemError::new(field, format!("must be finite, got {v}")),
            ))
        }
    };
    if let Ok(v) = x.extract::<f64>() {
        return Ok(f(finite(v)?).into_pyobject(py)?.into_any().unbind());
    }
    let array: PyReadonlyArray1<'_, f64> = x.extract()?;
    let out = array
        .as_array()
        .iter()
        .map(|&v| finite(v).map(&f))
        .collect::<PyResult<Vec<f64>>>()?;
    Ok(out.into_pyarray(py).into_any().unbind())
}

/// Warnings as Python dicts: the file's object (`kind` and the figures) and `message`, the
/// text.
fn warning_list(py: Python<'_>, warnings: &[Warning]) -> PyResult<Py<PyList>> {
    let loads = py.import("json")?.getattr("loads")?;
    let items = warnings
        .iter()
        .map(|w| {
            let mut v = serde_json::to_value(w)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
            if let Some(o) = v.as_object_mut() {
                o.insert("message".into(), w.to_string().into());
            }
            loads.call1((v.to_string(),))
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok(PyList::new(py, items)?.unbind())
}

/// An n x 4 numpy array.
type Matrix<'py> = Bound<'py, PyArray2<f64>>;

fn array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A differential-drive robot (eq. 1): wheel radius r, distance L from the centre of mass to
/// each wheel contact, angle phi between that line and the axle.
#[pyclass(frozen, module = "diffdrive_refine._native")]
#[derive(Clone)]
struct Robot {
    inner: CoreRobot,
}

#[pymethods]
impl Robot {
    #[new]
    fn new(py: Python<'_>, wheel_radius: f64, com_distance: f64, phi: f64) -> PyResult<Self> {
        CoreRobot::new(wheel_radius, com_distance, phi)
            .map(|inner| Robot { inner })
            .map_err(|e| raise_lib(py, e))
    }

    /// A robot from what a user measures: wheel radius, track width (between the wheels'
    /// contact points) and the distance of the controlled point ahead of the axle's midpoint
    /// (m); L = hypot(track_width / 2, point_ahead), phi = atan2(point_ahead, track_width / 2).
    #[staticmethod]
    fn from_dimensions(
        py: Python<'_>,
        wheel_radius: f64,
        track_width: f64,
        point_ahead: f64,
    ) -> PyResult<Self> {
        CoreRobot::from_dimensions(wheel_radius, track_width, point_ahead)
            .map(|inner| Robot { inner })
            .map_err(|e| raise_lib(py, e))
    }

    /// The robot of the paper's Table I (r = 0.0346 m, L = 0.05 m, phi = 0.63 rad).
    #[staticmethod]
    fn table_i() -> Self {
        Robot {
            inner: CoreRobot::table_i(),
        }
    }

    #[getter]
    fn wheel_radius(&self) -> f64 {
        self.inner.wheel_radius()
    }

    #[getter]
    fn com_distance(&self) -> f64 {
        self.inner.com_distance()
    }

    #[getter]
    fn phi(&self) -> f64 {
        self.inner.phi()
    }

    /// The singular values (smallest, largest) of B_V (eqs. 10-13), independent of the
    /// heading.
    fn singular_values(&self) -> (f64, f64) {
        let s = self.inner.singular_values();
        (s.min, s.max)
    }

    /// The CoM speed bounds of the reachable set for the wheel-speed limit `wheel_speed`
    /// (rad/s): `theorem_i` (sqrt 2 Um sigma_max, above it no heading admits a velocity),
    /// `theorem_ii` (Um sigma_min as printed) and `tight_disc` (r Um sin phi, the largest
    /// speed admissible in every direction at every heading).
    fn speed_bounds(&self, py: Python<'_>, wheel_speed: f64) -> PyResult<(f64, f64, f64)> {
        let set = ReachableSet::new(self.inner, wheel_speed).map_err(|e| raise_lib(py, e))?;
        Ok((
            set.bound(SpeedBound::TheoremI),
            set.bound(SpeedBound::TheoremII),
            set.bound(SpeedBound::TightDisc),
        ))
    }

    /// The largest CoM speed in the direction `direction` (rad) at heading `heading` (rad)
    /// with |u| <= wheel_speed: the exact reachable set (a rhombus).
    fn max_speed(
        &self,
        py: Python<'_>,
        wheel_speed: f64,
        heading: f64,
        direction: f64,
    ) -> PyResult<f64> {
        let set = ReachableSet::new(self.inner, wheel_speed).map_err(|e| raise_lib(py, e))?;
        Ok(set.max_speed(heading, direction))
    }

    /// The wheel speeds (left, right) that give the CoM velocity (vx, vy) at heading
    /// `heading`.
    fn wheel_speeds(&self, heading: f64, vx: f64, vy: f64) -> (f64, f64) {
        let u = self.inner.wheel_speeds(heading, nalgebra_vector(vx, vy));
        (u.left, u.right)
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(wheel_radius={}, com_distance={}, phi={})",
            self.inner.wheel_radius(),
            self.inner.com_distance(),
            self.inner.phi()
        )
    }
}

fn nalgebra_vector(x: f64, y: f64) -> nalgebra::Vector2<f64> {
    nalgebra::Vector2::new(x, y)
}

/// A validated problem, as a problem file of the command-line tool describes it
/// (`FORMAT.md`): robot, limits, start, controller, path, desired timing, objective, grid.
#[pyclass(frozen, module = "diffdrive_refine._native")]
struct Problem {
    inner: Arc<CoreProblem>,
}

#[pymethods]
impl Problem {
    /// Parses and validates a problem file's text; raises `ProblemError` naming the field.
    /// The files it names (`path.csv`, `path.ros_path`) are found in `directory` (default the
    /// current one).
    #[staticmethod]
    #[pyo3(signature = (text, directory=None))]
    fn from_json(
        py: Python<'_>,
        text: &str,
        directory: Option<std::path::PathBuf>,
    ) -> PyResult<Self> {
        let text = text.to_string();
        py.detach(move || CoreProblem::from_json_in(&text, directory.as_deref()))
            .map(|p| Problem { inner: Arc::new(p) })
            .map_err(|e| raise(py, e))
    }

    /// Reads and validates the problem file `path`; the files it names are found relative to
    /// its directory.
    #[staticmethod]
    fn read(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        py.detach(move || CoreProblem::read(&path))
            .map(|p| Problem { inner: Arc::new(p) })
            .map_err(|e| raise(py, e))
    }

    /// SHA-256 of the problem as parsed: a refined law carries it.
    #[getter]
    fn hash(&self) -> String {
        self.inner.hash.clone()
    }

    /// Grid segments.
    #[getter]
    fn grid(&self) -> usize {
        self.inner.grid
    }

    /// How the grid segments are spaced (`graded`, the default, or `uniform`).
    #[getter]
    fn spacing(&self) -> String {
        json_name(&self.inner.spacing)
    }

    /// The objective's name (`time_optimal`, `minimal_warp`, `global_rescale`,
    /// `online_gamma`).
    #[getter]
    fn objective(&self) -> String {
        json_name(&self.inner.objective)
    }

    /// Things the user should know about defaults that were taken.
    #[getter]
    fn warnings(&self, py: Python<'_>) -> PyResult<Py<PyList>> {
        warning_list(py, &self.inner.warnings)
    }

    /// The compatibility verdicts (Theorems I and II, the exact heading-aware check), as the
    /// CLI's `check` prints them (a JSON text).
    fn check_json(&self, py: Python<'_>) -> PyResult<String> {
        let p = self.inner.clone();
        py.detach(move || tool::check(&p))
            .map(|v| v.to_string())
            .map_err(|e| raise(py, e))
    }

    /// The refined timing law of the problem's objective, as the CLI's `refine` computes it.
    fn refine(&self, py: Python<'_>) -> PyResult<Refined> {
        let p = self.inner.clone();
        py.detach(move || tool::refine(&p))
            .map_err(|e| raise(py, e))
            .and_then(|r| Refined::new(py, r, self.inner.clone()))
    }

    /// Runs the Theorem III follower at 1 kHz, following `timing` (a law refined for this
    /// problem) by distance travelled, or the desired timing with the online gamma of eq.
    /// (18) when `timing` is None. `max_time` (s) defaults to twice the expected duration plus
    /// a second; `every` keeps every k-th tick in the log.
    #[pyo3(signature = (timing=None, max_time=None, every=1))]
    fn simulate(
        &self,
        py: Python<'_>,
        timing: Option<PyRef<'_, Refined>>,
        max_time: Option<f64>,
        every: i64,
    ) -> PyResult<SimResult> {
        if every < 1 {
            return Err(raise(
                py,
                ProblemError::new("every", format!("must be at least 1, got {every}")),
            ));
        }
        let every = every as usize;
        let p = self.inner.clone();
        let (law, geometry) = match &timing {
            Some(r) if r.file.problem_hash != p.hash => {
                return Err(raise(
                    py,
                    ProblemError::new(
                        "timing",
                        "was refined for another problem (its problem_hash differs)",
                    ),
                ))
            }
            Some(r) => (Some((*r.timing).clone()), Some(r.geometry.clone())),
            None => (None, None),
        };
        let (log, summary, reason) = py
            .detach(move || -> Result<_, ProblemError> {
                let geometry = match geometry {
                    Some(g) => g,
                    None => Arc::new(tool::geometry(&p)?),
                };
                let mut log = Log::default();
                let mut tick = 0usize;
                let limit = tool::TimeLimit {
                    seconds: max_time,
                    option: "max_time",
                };
                let (summary, reason) = tool::simulate(&p, &geometry, law, limit, |r: &Record| {
                    if tick.is_multiple_of(every) {
                        log.push(r);
                    }
                    tick += 1;
                })?;
                Ok((log, summary, reason))
            })
            .map_err(|e| raise(py, e))?;
        Ok(SimResult::new(py, &log, summary, reason))
    }

    fn __repr__(&self) -> String {
        format!(
            "Problem(objective={}, grid={}, hash={}...)",
            self.objective(),
            self.inner.grid,
            &self.inner.hash[..12]
        )
    }
}

/// The serde name of a unit enum value (`"time_optimal"`).
fn json_name(v: &impl serde::Serialize) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// A refined timing law and its report: node arrays, figures, and evaluation at times.
#[pyclass(frozen, module = "diffdrive_refine._native")]
struct Refined {
    /// Node times (s).
    #[pyo3(get)]
    t: Py<PyArray1<f64>>,
    /// Path arc length of the robot's projection at each node (m).
    #[pyo3(get)]
    s: Py<PyArray1<f64>>,
    /// Distance travelled by the centre of mass at each node (m): the law's parameter.
    #[pyo3(get)]
    sigma: Py<PyArray1<f64>>,
    /// CoM speed leaving each node (the last: arriving at the end) (m/s).
    #[pyo3(get)]
    speed: Py<PyArray1<f64>>,
    /// Duration (s).
    #[pyo3(get)]
    duration: f64,
    /// Largest wheel speed on the dense resampling (rad/s).
    #[pyo3(get)]
    max_wheel_speed: f64,
    /// Largest wheel acceleration on the dense resampling (rad/s^2), None when not limited.
    #[pyo3(get)]
    max_wheel_accel: Option<f64>,
    /// How the solver finished: `exact`, `solved` or `almost_solved`.
    #[pyo3(get)]
    status: String,
    /// The objective's name.
    #[pyo3(get)]
    objective: String,
    /// Things the user should know: dicts with `kind`, `message` and the kind's figures.
    #[pyo3(get)]
    warnings: Py<PyList>,
    /// Heading profile, wheel path, solve and report (s), as the CLI's `solve_seconds`.
    #[pyo3(get)]
    solve_seconds: f64,
    /// Interior-point iterations of the last solve (0 for exact methods).
    #[pyo3(get)]
    iterations: u32,
    /// Solves run (more than one only where `strict` tightened and re-solved).
    #[pyo3(get)]
    rounds: usize,
    /// RMS deviation of the node times from the desired schedule, when there is one (s).
    #[pyo3(get)]
    schedule_deviation_rms: Option<f64>,
    /// The problem's hash.
    #[pyo3(get)]
    problem_hash: String,
    file: RefinedFile,
    timing: Arc<RefinedTiming>,
    geometry: Arc<ClosedLoopGeometry>,
    problem: Arc<CoreProblem>,
}

impl Refined {
    fn new(py: Python<'_>, r: Refinement, problem: Arc<CoreProblem>) -> PyResult<Self> {
        let f = &r.file;
        Ok(Refined {
            t: array(py, &f.t).unbind(),
            s: array(py, &f.s).unbind(),
            sigma: array(py, &f.sigma).unbind(),
            speed: array(py, &f.speed).unbind(),
            duration: f.duration,
            max_wheel_speed: f.max_wheel_speed,
            max_wheel_accel: f.max_wheel_accel,
            status: json_name(&f.status),
            objective: json_name(&f.objective),
            warnings: warning_list(py, &f.warnings)?,
            solve_seconds: f.solve_seconds,
            iterations: f.solver_iterations,
            rounds: r.refined.report.rounds,
            schedule_deviation_rms: f.schedule_deviation_rms,
            problem_hash: f.problem_hash.clone(),
            timing: r.refined.timing.clone(),
            geometry: Arc::new(r.geometry),
            file: r.file,
            problem,
        })
    }
}

#[pymethods]
impl Refined {
    /// Distance travelled sigma(t) at time(s) `t` (float or 1-D array).
    fn sigma_of_t(&self, py: Python<'_>, t: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        map_values(py, t, "t", |t| self.timing.arc_length(t))
    }

    /// Path arc length s(t) of the robot's projection at time(s) `t` (float or 1-D array).
    fn s_of_t(&self, py: Python<'_>, t: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        map_values(py, t, "t", |t| {
            self.geometry.sample(self.timing.arc_length(t)).s
        })
    }

    /// CoM speed at time(s) `t` (float or 1-D array) (m/s).
    fn speed_at(&self, py: Python<'_>, t: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        map_values(py, t, "t", |t| self.timing.speed(t))
    }

    /// The wheel path at the law's nodes: `(first, second)`, two n x 4 arrays of q'(sigma)
    /// and q''(sigma) (rad/m and rad/m^2), columns left and right wheel for each of the two
    /// directions the sign law may command there (the same twice where there is one), so that
    /// u = sigma' q' and du/dt = sigma'' q' + sigma'^2 q''. What a TOPP solver such as toppra
    /// is given for the same problem.
    fn wheel_path<'py>(&self, py: Python<'py>) -> PyResult<(Matrix<'py>, Matrix<'py>)> {
        let (mut first, mut second) = (vec![], vec![]);
        for &sigma in &self.file.sigma {
            let wp = self.geometry.wheel_path(&self.geometry.sample(sigma));
            let row = |w: &[diffdrive_refine::robot::WheelSpeeds; 2]| {
                let b = w[wp.count - 1];
                vec![w[0].left, w[0].right, b.left, b.right]
            };
            first.push(row(&wp.first));
            second.push(row(&wp.second));
        }
        Ok((
            PyArray2::from_vec2(py, &first)?,
            PyArray2::from_vec2(py, &second)?,
        ))
    }

    /// The law sampled in time for a wheel controller, as the CLI's `refine --trajectory`
    /// writes it: a dict of 1-D arrays `t, s, x, y, heading, v, omega, u_left, u_right`
    /// (wheel speeds, rad/s), `a_left, a_right` (rad/s^2) and `theta_left, theta_right` (wheel
    /// angles from the start, rad), at `rate` samples per second (default one per control
    /// period) and at the law's end.
    #[pyo3(signature = (rate=None))]
    fn trajectory<'py>(
        &self,
        py: Python<'py>,
        rate: Option<f64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (p, law) = (self.problem.clone(), self.timing.clone());
        let rate = rate.unwrap_or(1.0 / p.period);
        let traj = py
            .detach(move || diffdrive_refine::front::trajectory::sample(&p, &law, rate))
            .map_err(|e| {
                let field = if e.path == "--rate" {
                    "rate".to_string()
                } else {
                    e.path.clone()
                };
                raise(py, ProblemError { path: field, ..e })
            })?;
        let out = pyo3::types::PyDict::new(py);
        for (name, column) in traj.columns() {
            out.set_item(name, array(py, column))?;
        }
        Ok(out)
    }

    /// The refined-law file the CLI's `refine` writes (JSON text); `simulate --timing` reads
    /// it.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.file)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Refined(objective={}, duration={:.6} s, nodes={}, status={})",
            self.objective,
            self.duration,
            self.file.t.len(),
            self.status
        )
    }
}

/// The log a simulation collects with the interpreter detached.
#[derive(Default)]
struct Log {
    columns: [Vec<f64>; 8],
}

impl Log {
    fn push(&mut self, r: &Record) {
        // The log's columns but the arc length.
        for (col, v) in self.columns.iter_mut().zip(r.row()) {
            col.push(v);
        }
    }
}

/// A simulation log (numpy arrays, one entry per kept tick) and its summary.
#[pyclass(frozen, get_all, module = "diffdrive_refine._native")]
struct SimResult {
    /// Tick times (s).
    time: Py<PyArray1<f64>>,
    /// CoM x (m).
    x: Py<PyArray1<f64>>,
    /// CoM y (m).
    y: Py<PyArray1<f64>>,
    /// Heading beta (rad).
    heading: Py<PyArray1<f64>>,
    /// Applied left wheel speed (rad/s).
    u_left: Py<PyArray1<f64>>,
    /// Applied right wheel speed (rad/s).
    u_right: Py<PyArray1<f64>>,
    /// The online scaling gamma of eq. (18) at each tick (1: no scaling).
    gamma: Py<PyArray1<f64>>,
    /// Signed lateral distance from the path (m).
    lateral_error: Py<PyArray1<f64>>,
    /// Whether the robot stopped within 1 cm of the path's end.
    arrived: bool,
    /// Distance from the final CoM position to the path's end (m).
    distance_to_end: f64,
    /// Time at which the robot stopped, or the time limit (s).
    duration: f64,
    /// Control ticks run (all of them, whatever `every`).
    ticks: usize,
    /// Largest lateral distance from the path (m).
    max_lateral_error: f64,
    /// Smallest gamma.
    min_gamma: f64,
    /// Largest applied wheel speed (rad/s).
    max_wheel_speed: f64,
    /// Largest tick-to-tick change of an applied wheel speed over the period (rad/s^2).
    max_wheel_accel: f64,
    /// `arrived`, `stopped_away` or `time_limit`.
    stop_reason: String,
}

impl SimResult {
    fn new(py: Python<'_>, log: &Log, s: SimSummary, reason: StopReason) -> Self {
        let [time, x, y, heading, u_left, u_right, gamma, lateral_error] =
            log.columns.each_ref().map(|c| array(py, c).unbind());
        SimResult {
            time,
            x,
            y,
            heading,
            u_left,
            u_right,
            gamma,
            lateral_error,
            arrived: s.arrived,
            distance_to_end: s.distance_to_end,
            duration: s.duration,
            ticks: s.ticks,
            max_lateral_error: s.max_lateral_error,
            min_gamma: s.min_gamma,
            max_wheel_speed: s.max_wheel_speed,
            max_wheel_accel: s.max_wheel_accel,
            // The name the CLI's summary uses.
            stop_reason: serde_json::to_value(reason)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        }
    }
}

#[pymethods]
impl SimResult {
    fn __repr__(&self) -> String {
        format!(
            "SimResult({}, duration={:.3} s, min_gamma={}, ticks={})",
            self.stop_reason, self.duration, self.min_gamma, self.ticks
        )
    }
}

/// The problems of a Python list (a `TypeError` for anything else).
fn problem_list(problems: &Bound<'_, PyList>) -> PyResult<Vec<Arc<CoreProblem>>> {
    problems
        .iter()
        .map(|p| {
            p.cast::<Problem>()
                .map(|p| p.get().inner.clone())
                .map_err(PyErr::from)
        })
        .collect()
}

/// Refines every problem of `problems` on `threads` Rust threads (default: the machine's
/// cores), with the interpreter detached; the results in order. The first failure (in the
/// list's order) is raised.
#[pyfunction]
#[pyo3(signature = (problems, threads=None))]
fn refine_many(
    py: Python<'_>,
    problems: &Bound<'_, PyList>,
    threads: Option<i64>,
) -> PyResult<Vec<Refined>> {
    if let Some(t) = threads.filter(|&t| t < 1) {
        return Err(raise(
            py,
            ProblemError::new("threads", format!("must be at least 1, got {t}")),
        ));
    }
    let threads = threads.map(|t| t as usize);
    let list = problem_list(problems)?;
    let workers = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, list.len().max(1));
    let results = py.detach(|| {
        let next = AtomicUsize::new(0);
        let mut slots: Vec<Option<Result<Refinement, ProblemError>>> =
            (0..list.len()).map(|_| None).collect();
        let done: Vec<Vec<(usize, Result<Refinement, ProblemError>)>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers)
                .map(|_| {
                    s.spawn(|| {
                        let mut mine = vec![];
                        loop {
                            let i = next.fetch_add(1, Ordering::Relaxed);
                            if i >= list.len() {
                                break mine;
                            }
                            mine.push((i, tool::refine(&list[i])));
                        }
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_default())
                .collect()
        });
        for (i, r) in done.into_iter().flatten() {
            slots[i] = Some(r);
        }
        slots
    });
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| match r {
            Some(Ok(r)) => Refined::new(py, r, list[i].clone()),
            Some(Err(e)) => Err(raise(
                py,
                ProblemError {
                    path: format!("problems[{i}].{}", e.path),
                    ..e
                },
            )),
            None => Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "problems[{i}]: a worker thread panicked"
            ))),
        })
        .collect()
}

/// One law for several robots that must move in step (eqs. 24-28: carrying a rod), as a
/// common parameter p in [0, 1] with each robot at the fraction p of its own path
/// (`s_j = p L_j`): every robot's wheel speed and acceleration limits hold (the first
/// problem's limits, which the others must share), and the robots stop together where a path
/// turns. Each problem gives its robot, start, controller and path; `segments` of p
/// (nodes at corners and breaks added), `strict` as for one robot.
#[pyfunction]
#[pyo3(signature = (problems, segments=1000, strict=false))]
fn shared_time_optimal(
    py: Python<'_>,
    problems: &Bound<'_, PyList>,
    segments: i64,
    strict: bool,
) -> PyResult<SharedLaw> {
    // A negative count is a range error by name, as the settings give it, not an
    // OverflowError.
    let Ok(segments) = usize::try_from(segments) else {
        return Err(raise(
            py,
            ProblemError::new(
                "segments",
                format!("must lie in [1, {MAX_SHARED_SEGMENTS}] segments, got {segments}"),
            ),
        ));
    };
    let list = problem_list(problems)?;
    let Some(first) = list.first() else {
        return Err(raise(
            py,
            ProblemError::new("problems", "needs at least two problems"),
        ));
    };
    let limits = first.limits;
    if let Some(i) = list.iter().position(|p| p.limits != limits) {
        return Err(raise(
            py,
            ProblemError::new(
                format!("problems[{i}].limits"),
                "differ from problems[0].limits: the shared law takes one set of limits",
            ),
        ));
    }
    // The followers' period, and the settings checked before any closed loop is integrated.
    let settings = SharedSettings {
        segments,
        strict,
        period: first.period,
        ..SharedSettings::default()
    };
    settings
        .validate()
        .map_err(|e| raise(py, ProblemError::from(e)))?;
    if let Some(i) = list.iter().position(|p| p.period != first.period) {
        return Err(raise(
            py,
            ProblemError::new(
                format!("problems[{i}].controller.period"),
                "differs from problems[0].controller.period: the robots share one control period",
            ),
        ));
    }
    py.detach(move || -> Result<SharedRefined, ProblemError> {
        let geometries = list
            .iter()
            .enumerate()
            .map(|(i, p)| {
                tool::geometry(p).map_err(|e| ProblemError {
                    path: format!("problems[{i}].{}", e.path),
                    ..e
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let members: Vec<SharedMember<'_>> = geometries
            .iter()
            .zip(&list)
            .map(|(g, p)| {
                let length = p.path.length();
                SharedMember {
                    geometry: g,
                    path_arc_length: Box::new(move |q: f64| (q * length, length)),
                }
            })
            .collect();
        core_shared(&members, 1.0, limits, settings).map_err(ProblemError::from)
    })
    .map_err(|e| raise(py, e))
    .and_then(|law| SharedLaw::new(py, law))
}

/// The shared law of several robots: node times, the common parameter, and per robot its
/// travelled distance and CoM speed at the nodes.
#[pyclass(frozen, get_all, module = "diffdrive_refine._native")]
struct SharedLaw {
    /// Node times (s), common to every robot.
    t: Py<PyArray1<f64>>,
    /// The common parameter p at the nodes, from 0 to 1.
    p: Py<PyArray1<f64>>,
    /// Per robot, its travelled distance at the nodes (m): a list of arrays.
    sigma: Py<PyList>,
    /// Per robot, its CoM speed leaving each node (m/s): a list of arrays.
    speed: Py<PyList>,
    /// Duration (s).
    duration: f64,
    /// Largest wheel speed of any robot on the dense resampling (rad/s).
    max_wheel_speed: f64,
    /// Largest wheel acceleration of any robot, when limited (rad/s^2).
    max_wheel_accel: Option<f64>,
    /// Things the user should know: dicts with `kind`, `message` and the kind's figures.
    warnings: Py<PyList>,
    /// Solves run.
    rounds: usize,
}

impl SharedLaw {
    fn new(py: Python<'_>, law: SharedRefined) -> PyResult<Self> {
        let arrays = |f: &dyn Fn(&RefinedTiming) -> Vec<f64>| -> PyResult<Py<PyList>> {
            let items: Vec<_> = law.members.iter().map(|m| array(py, &f(m))).collect();
            Ok(PyList::new(py, items)?.unbind())
        };
        Ok(SharedLaw {
            t: array(py, law.parameter.node_times()).unbind(),
            p: array(py, law.parameter.nodes()).unbind(),
            sigma: arrays(&|m| m.nodes().to_vec())?,
            speed: arrays(&|m| m.node_speeds())?,
            duration: law.duration,
            max_wheel_speed: law.max_wheel_speed,
            max_wheel_accel: law.max_wheel_accel,
            warnings: warning_list(py, &law.warnings)?,
            rounds: law.rounds,
        })
    }
}

/// The problem file's JSON Schema, as JSON text (`diffdrive-refine schema` prints it).
#[pyfunction]
fn schema_json() -> String {
    diffdrive_refine::front::schema().to_string()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Robot>()?;
    m.add_class::<Problem>()?;
    m.add_class::<Refined>()?;
    m.add_class::<SimResult>()?;
    m.add_class::<SharedLaw>()?;
    m.add_function(wrap_pyfunction!(refine_many, m)?)?;
    m.add_function(wrap_pyfunction!(shared_time_optimal, m)?)?;
    m.add_function(wrap_pyfunction!(schema_json, m)?)?;
    Ok(())
}
