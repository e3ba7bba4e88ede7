//! `diffdrive-refine`: check, refine and simulate from a JSON problem file.
//!
//! Every error is one line on stderr naming the field by its path, with exit status 2; no
//! output file is written unless the whole command succeeds (every output path is checked
//! before any work, each output goes to a temporary file beside it, and all are renamed into
//! place at the end). `simulate` exits 3 when the robot did not arrive.
//!
//! The work itself is the library's [`diffdrive_refine::front::tool`]; this file parses arguments,
//! writes files and draws plots.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path as FsPath, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use clap::{Parser, Subcommand};
use diffdrive_refine::front::plot::{Envelope, PlotError};
use diffdrive_refine::{
    front::{tool, Problem, ProblemError},
    sim::{Event, Record, StopReason},
    steering::Switching,
    warning::Warning,
};

/// A one-shot run reuses the memory it frees (glibc's malloc maps a large buffer afresh each
/// time, and every page of it faults again on first touch).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

const EXAMPLES: &str = "Examples:
  diffdrive-refine check examples/data/section_v_robot2.json
  diffdrive-refine refine examples/data/section_v_robot2.json -o refined.json --plot refined.svg
  diffdrive-refine simulate examples/data/section_v_robot2.json --timing refined.json -o log.csv

The problem file format is described in FORMAT.md.";

/// Compatibility checks, time-warp refinement and closed-loop simulation for
/// differential-drive robots with hard wheel-speed limits.
#[derive(Parser, Debug)]
#[command(name = "diffdrive-refine", version, about, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the compatibility verdicts (Theorems I and II, and the exact heading-aware check)
    /// as JSON.
    #[command(
        after_help = "Example:\n  diffdrive-refine check examples/data/section_v_robot2.json"
    )]
    Check {
        /// The problem file.
        problem: PathBuf,
    },
    /// Print the problem file's JSON Schema (generated from the parser's own types), for
    /// editors and for validation in other tools.
    #[command(after_help = "Example:\n  diffdrive-refine schema > problem.schema.json")]
    Schema,
    /// Compute the refined timing law of the problem's objective.
    #[command(
        after_help = "Example:\n  diffdrive-refine refine examples/data/figure_eight.json -o refined.json --csv refined.csv --plot refined.svg"
    )]
    Refine {
        /// The problem file.
        problem: PathBuf,
        /// Write the refined law (JSON) here instead of to stdout.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Also write the law as CSV (s, sigma, t, speed).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Also draw speed against arc length and the wheel speeds against time (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Also write the law sampled in time for a wheel controller: `.csv` gives t, s, x, y,
        /// heading, v, omega, u_left, u_right; `.yaml` (or `.yml`) a ROS
        /// trajectory_msgs/JointTrajectory of the two wheel joints.
        #[arg(long)]
        trajectory: Option<PathBuf>,
        /// Samples per second of --trajectory (default: one per control period).
        #[arg(long, requires = "trajectory")]
        rate: Option<f64>,
        /// The wheel joints' names in the JointTrajectory, left then right.
        #[arg(long, requires = "trajectory", value_delimiter = ',', default_values_t = ["left_wheel_joint".to_string(), "right_wheel_joint".to_string()])]
        joints: Vec<String>,
    },
    /// Run the controller on the problem, with a refined law when given, and write the log.
    /// Prints a one-line JSON summary (on stdout when the log goes to a file, else on
    /// stderr) and exits 3 when the robot did not arrive.
    #[command(
        after_help = "Example:\n  diffdrive-refine simulate examples/data/section_v_robot2.json --timing refined.json -o log.csv --plot log.svg"
    )]
    Simulate {
        /// The problem file.
        problem: PathBuf,
        /// A refined law written by `refine` for this problem; without it the desired timing
        /// runs by arc length with the online gamma of eq. (18).
        #[arg(long)]
        timing: Option<PathBuf>,
        /// Write the log (CSV: time, X, Y, beta, uL, uR, gamma, lateral_error, s) here instead
        /// of to stdout.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Also draw the trajectory and the wheel speeds (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Stop the simulation after this many seconds (default: twice the expected duration
        /// of the law followed, plus one second).
        #[arg(long)]
        max_time: Option<f64>,
        /// Events while the robot runs (JSON: limit changes, speed zones, stops and holds at
        /// given times): the problem's time-optimal law is re-timed at each, and the summary
        /// lists every re-time with its cost. Needs an acceleration limit.
        #[arg(long, conflicts_with = "timing")]
        events: Option<PathBuf>,
        /// With --events: do not re-time; limit changes then only move the limit the online
        /// gamma scales to (the baseline).
        #[arg(long, requires = "events")]
        no_retime: bool,
        /// Write every k-th control tick to the log (the first, then every k-th after it); the
        /// summary and the plot still see every tick.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        every: u64,
    },
}

/// Temporary files of the outputs not yet renamed into place: removed when a signal ends the
/// process ([`guard_signals`]) as when a command fails ([`Outputs`]'s drop).
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn pending() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // A panic while holding the list leaves it as valid as before.
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

/// On SIGINT, SIGTERM and SIGHUP, removes the temporary files and exits as the signal would
/// have (status 128 + its number). A file-size limit (SIGXFSZ) no longer kills the process:
/// the write fails (EFBIG) and the command fails with it, which removes them too.
fn guard_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    let _ = signal_hook::flag::register(SIGXFSZ, Arc::new(AtomicBool::new(false)));
    if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        std::thread::spawn(move || {
            if let Some(signal) = signals.forever().next() {
                for tmp in pending().drain(..) {
                    let _ = std::fs::remove_file(tmp);
                }
                std::process::exit(128 + signal);
            }
        });
    }
}

fn main() -> ExitCode {
    guard_signals();
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(code) => code,
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}

/// Why the tool stops with exit status 2; its `Display` is the line printed after `error: `.
#[derive(Debug)]
enum CliError {
    /// A problem, law or events file that does not hold, naming its field.
    Problem(ProblemError),
    /// A file that cannot be read or written (or two outputs to one file), a stream that
    /// cannot be written, a value that cannot be written out: the place and why.
    At { place: String, reason: String },
    /// A figure that cannot be drawn.
    Plot(PlotError),
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Problem(e) => write!(f, "{e}"),
            CliError::At { place, reason } => write!(f, "{place}: {reason}"),
            CliError::Plot(e) => write!(f, "{e}"),
        }
    }
}

impl From<ProblemError> for CliError {
    fn from(e: ProblemError) -> Self {
        CliError::Problem(e)
    }
}

impl From<PlotError> for CliError {
    fn from(e: PlotError) -> Self {
        CliError::Plot(e)
    }
}

/// [`CliError::At`] `place` with the reason formatted from the rest.
macro_rules! err_at {
    ($place:expr, $($reason:tt)*) => {
        CliError::At {
            place: $place.to_string(),
            reason: format!($($reason)*),
        }
    };
}

type Res<T> = Result<T, CliError>;

fn read_problem(file: &FsPath) -> Res<Problem> {
    Ok(Problem::read(file)?)
}

/// A file's text, refusing one too large to be a problem or a law (a file is read whole,
/// and the bound holds while reading: a device or a pipe has no size to check first).
fn read_text(file: &FsPath) -> Res<String> {
    Ok(diffdrive_refine::front::path_files::read_text(
        file,
        &file.display().to_string(),
    )?)
}

/// Output files, all checked before any work is done. A regular file (or a new path) is
/// written atomically: a temporary file beside it, renamed into place only when the whole
/// command has succeeded, and removed when the set is dropped. A symlink is followed and its
/// target written so (the link stays a link). A device, FIFO or socket (`/dev/null`,
/// `/dev/stdout`) is written through as every Unix tool does: it cannot be renamed over, and
/// replacing it would clobber the system's file.
struct Outputs {
    pending: Vec<(PathBuf, PathBuf)>,
    /// Where each output lands (symlinks resolved), with the option that named it, so that two
    /// outputs to one file, or an output over an input, are refused before anything is written.
    claimed: Vec<(PathBuf, String)>,
}

/// What one output path is, once symlinks are followed.
enum Target {
    /// A regular file or a path that does not exist yet: written atomically at `PathBuf`.
    File(PathBuf),
    /// A device, FIFO or socket: written through.
    Special(PathBuf),
}

impl Target {
    fn of(path: &FsPath) -> Res<Target> {
        let name = path.display();
        let cannot = |e: std::io::Error| err_at!(name, "cannot write: {e}");
        match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => Err(err_at!(name, "is a directory")),
            // The kernel follows the links (`/dev/stdout` leads to a pipe with no path).
            Ok(m) if !m.is_file() => Ok(Target::Special(path.to_path_buf())),
            Ok(_) => Ok(Target::File(std::fs::canonicalize(path).map_err(cannot)?)),
            Err(_) => {
                // A new path, or a dangling symlink: then the file it names is created.
                let mut real = path.to_path_buf();
                for _ in 0..40 {
                    match std::fs::symlink_metadata(&real) {
                        Ok(m) if m.file_type().is_symlink() => {
                            let link = std::fs::read_link(&real).map_err(cannot)?;
                            real = real.parent().map_or(link.clone(), |dir| dir.join(&link));
                        }
                        _ => return Ok(Target::File(real)),
                    }
                }
                Err(err_at!(
                    name,
                    "cannot write: too many levels of symbolic links"
                ))
            }
        }
    }
}

/// A path made absolute with its folder resolved, to compare two paths that may be written
/// differently (`./a`, `dir/../a`, a symlink to the folder).
fn identity(path: &FsPath) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(file)) => {
            let dir = if dir.as_os_str().is_empty() {
                FsPath::new(".")
            } else {
                dir
            };
            std::fs::canonicalize(dir).map_or_else(|_| path.to_path_buf(), |d| d.join(file))
        }
        _ => path.to_path_buf(),
    }
}

impl Outputs {
    /// `inputs`: the files the command reads, with their options; no output may be one of them.
    fn new(inputs: &[(&FsPath, &str)]) -> Self {
        Outputs {
            pending: vec![],
            claimed: inputs
                .iter()
                .map(|(p, opt)| (identity(p), format!("the input {opt}")))
                .collect(),
        }
    }

    /// Opens the file that `option` writes to `target` (a temporary file beside a regular one,
    /// which proves the folder exists and is writable).
    fn open(&mut self, target: &FsPath, option: &str) -> Res<File> {
        let name = target.display();
        let resolved = Target::of(target)?;
        if let Target::File(real) = &resolved {
            let id = identity(real);
            if let Some((_, other)) = self.claimed.iter().find(|(c, _)| *c == id) {
                return Err(err_at!(name, "{option} names the same file as {other}"));
            }
            self.claimed.push((id, option.to_string()));
        }
        match resolved {
            Target::Special(real) => std::fs::OpenOptions::new()
                .write(true)
                .open(real)
                .map_err(|e| err_at!(name, "cannot write: {e}")),
            Target::File(real) => {
                let file_name = real
                    .file_name()
                    .ok_or_else(|| err_at!(name, "names no file"))?
                    .to_string_lossy()
                    .into_owned();
                let tmp = real.with_file_name(format!(".{file_name}.{}.tmp", std::process::id()));
                // Listed before it exists, so that a signal in between still removes it.
                pending().push(tmp.clone());
                let file = File::create(&tmp).map_err(|e| err_at!(name, "cannot write: {e}"))?;
                self.pending.push((tmp, real));
                Ok(file)
            }
        }
    }

    /// Renames every temporary file into place.
    fn commit(mut self) -> Res<()> {
        while !self.pending.is_empty() {
            let (tmp, target) = self.pending.remove(0);
            let renamed = std::fs::rename(&tmp, &target);
            pending().retain(|p| *p != tmp);
            if let Err(e) = renamed {
                // This one and, when `self` drops, the rest.
                let _ = std::fs::remove_file(&tmp);
                return Err(err_at!(target.display(), "cannot write: {e}"));
            }
        }
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        let mut listed = pending();
        for (tmp, _) in &self.pending {
            let _ = std::fs::remove_file(tmp);
            listed.retain(|p| p != tmp);
        }
    }
}

fn write_to(file: &mut File, target: &FsPath, text: &str) -> Res<()> {
    file.write_all(text.as_bytes())
        .and_then(|_| file.write_all(b"\n"))
        // A device or a pipe has nothing to sync (and fsync refuses it).
        .and_then(|_| match file.metadata() {
            Ok(m) if m.is_file() => file.sync_all(),
            _ => Ok(()),
        })
        .map_err(|e| err_at!(target.display(), "cannot write: {e}"))
}

/// Every warning on stderr, one per line, besides the files that carry them.
fn warn(warnings: &[Warning]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

fn print(text: &str) -> Res<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.write_all(b"\n"))
        .map_err(|e| err_at!("stdout", "{e}"))
}

fn run(cmd: Command) -> Res<ExitCode> {
    match cmd {
        Command::Check { problem } => {
            let p = read_problem(&problem)?;
            warn(&p.warnings);
            print(&tool::check(&p)?.to_string())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Schema => {
            let text = serde_json::to_string_pretty(&diffdrive_refine::front::schema())
                .map_err(|e| err_at!("schema", "{e}"))?;
            print(&text)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Refine {
            problem,
            output,
            csv,
            plot,
            trajectory,
            rate,
            joints,
        } => {
            let p = read_problem(&problem)?;
            let yaml = match trajectory.as_ref().map(|t| t.extension().and_then(|e| e.to_str())) {
                None | Some(Some("csv")) => false,
                Some(Some("yaml" | "yml")) => true,
                Some(_) => {
                    return Err(err_at!(
                        "--trajectory",
                        "names its format by its extension: .csv, or .yaml (.yml) for a JointTrajectory"
                    ))
                }
            };
            if joints.len() != 2 {
                return Err(err_at!(
                    "--joints",
                    "needs two joint names, left,right; got {}",
                    joints.len()
                ));
            }
            let mut outs = Outputs::new(&[(&problem, "problem")]);
            let mut files = vec![];
            for (target, option) in [
                (&output, "-o"),
                (&csv, "--csv"),
                (&plot, "--plot"),
                (&trajectory, "--trajectory"),
            ] {
                if let Some(target) = target {
                    files.push((outs.open(target, option)?, target.clone()));
                }
            }
            let done = tool::refine(&p)?;
            // The problem's warnings are among the law's.
            warn(&done.file.warnings);
            let law = serde_json::to_string(&done.file).map_err(|e| err_at!("output", "{e}"))?;
            let mut texts = vec![];
            let to_stdout = output.is_none();
            if !to_stdout {
                texts.push(law.clone());
            }
            if csv.is_some() {
                texts.push(refined_csv(&done.file));
            }
            if plot.is_some() {
                texts.push(plots::refined(&p, &done)?);
            }
            if trajectory.is_some() {
                let traj = diffdrive_refine::front::trajectory::sample(
                    &p,
                    &done.refined.timing,
                    rate.unwrap_or(1.0 / p.period),
                )?;
                let text = if yaml {
                    diffdrive_refine::front::trajectory::joint_trajectory_yaml(
                        &traj,
                        [&joints[0], &joints[1]],
                    )?
                } else {
                    diffdrive_refine::front::trajectory::csv(&traj)
                };
                // write_to ends the file with the one newline.
                texts.push(text.trim_end_matches('\n').to_string());
            }
            for ((file, target), text) in files.iter_mut().zip(&texts) {
                write_to(file, target, text)?;
            }
            outs.commit()?;
            if to_stdout {
                print(&law)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Simulate {
            problem,
            timing,
            output,
            plot,
            max_time,
            events,
            no_retime,
            every,
        } => {
            let p = read_problem(&problem)?;
            let mut inputs = vec![(problem.as_path(), "problem")];
            inputs.extend(timing.as_deref().map(|t| (t, "--timing")));
            inputs.extend(events.as_deref().map(|t| (t, "--events")));
            let mut outs = Outputs::new(&inputs);
            let log_file = output.as_ref().map(|t| outs.open(t, "-o")).transpose()?;
            let plot_file = plot.as_ref().map(|t| outs.open(t, "--plot")).transpose()?;
            warn(&p.warnings);
            let geo = tool::geometry(&p)?;
            let law = match &timing {
                Some(file) => Some(tool::read_timing(&read_text(file)?, &p, &geo)?),
                None => None,
            };
            let events = match &events {
                Some(file) => Some(tool::read_events(&read_text(file)?)?),
                None => None,
            };
            let stride = usize::try_from(every).unwrap_or(usize::MAX);
            let mut log = Log::new(log_file, plot.is_some(), stride);
            log.header();
            let (summary, reason, retimes) = match &events {
                Some(events) => {
                    let run =
                        tool::simulate_scenario(&p, &geo, events, (!no_retime, max_time), |r| {
                            log.record(r)
                        })?;
                    (run.summary, run.reason, Some(run.retimes))
                }
                None => {
                    let (summary, reason) =
                        tool::simulate(&p, &geo, law, tool::TimeLimit::cli(max_time), |r| {
                            log.record(r)
                        })?;
                    (summary, reason, None)
                }
            };
            let kept = log.finish(output.as_deref())?;
            if let (Some(mut file), Some(target)) = (plot_file, plot.as_ref()) {
                write_to(&mut file, target, &plots::simulation(&p, &kept)?)?;
            }
            outs.commit()?;
            let far = summary.distance_to_end;
            match reason {
                StopReason::Arrived => {}
                StopReason::StoppedAway => eprintln!(
                    "not arrived: the robot stopped {far} m from the end of the path (stopped_away)"
                ),
                StopReason::TimeLimit => eprintln!(
                    "not arrived: the time limit of {} s passed with the robot {far} m from the end of the path (time_limit; --max-time sets it)",
                    summary.duration
                ),
            }
            if summary.min_gamma < 1.0 {
                eprintln!(
                    "warning: the online scaling gamma acted (down to {}): the law asked more of the wheels than their limit",
                    summary.min_gamma
                );
            }
            // The highest acceleration limit ever in force: an excess over it is one.
            let highest = events
                .iter()
                .flatten()
                .filter_map(|e| match e {
                    Event::Limits { wheel_accel, .. } => *wheel_accel,
                    _ => None,
                })
                .chain(p.limits.wheel_accel)
                .reduce(f64::max);
            if let Some(am) = highest.filter(|&am| summary.max_wheel_accel > am * (1.0 + 1e-6)) {
                let why = match p.steering.switching {
                    Switching::Sign => ": the sign law switches between its two commanded directions from tick to tick while it slides, and the wheel speeds jump between them (the law keeps the limit along each); controller.switching {\"boundary_layer\": WIDTH} gives commands that keep it",
                    _ => "",
                };
                eprintln!(
                    "warning: the applied wheel speeds changed by up to {} rad/s^2 between ticks, over wheel_accel {am}{why}",
                    summary.max_wheel_accel
                );
            }
            let mut line = serde_json::to_value(summary).map_err(|e| err_at!("summary", "{e}"))?;
            line["stop"] = serde_json::to_value(reason).map_err(|e| err_at!("stop", "{e}"))?;
            if let Some(retimes) = retimes {
                line["retimes"] =
                    serde_json::to_value(retimes).map_err(|e| err_at!("retimes", "{e}"))?;
            }
            if output.is_some() {
                print(&line.to_string())?;
            } else {
                eprintln!("{line}");
            }
            Ok(if summary.arrived {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(3)
            })
        }
    }
}

/// The simulation log, streamed as CSV to its file (or stdout) as the records come, with at
/// most a few thousand records kept for a plot.
struct Log {
    out: Box<dyn Write>,
    error: Option<std::io::Error>,
    keep: bool,
    kept: Kept,
    every: usize,
    seen: usize,
    /// The log keeps every `stride`-th tick; `ticks` counts them all.
    stride: usize,
    ticks: usize,
}

/// What a plot of the run keeps: the poses at a stride (a trajectory), and the wheel speeds
/// and gamma as envelopes, so that the sign law's per-tick chattering shows as the band it
/// fills, not as whichever side a stride lands on.
struct Kept {
    records: Vec<Record>,
    left: Envelope,
    right: Envelope,
    gamma: Envelope,
}

/// Records a plot keeps at most (every second one is dropped when it fills up).
const PLOT_RECORDS: usize = 8192;

impl Log {
    fn new(file: Option<File>, keep: bool, stride: usize) -> Self {
        let out: Box<dyn Write> = match file {
            Some(f) => Box::new(BufWriter::new(f)),
            None => Box::new(BufWriter::new(std::io::stdout())),
        };
        Log {
            out,
            error: None,
            keep,
            kept: Kept {
                records: vec![],
                left: Envelope::new(PLOT_RECORDS),
                right: Envelope::new(PLOT_RECORDS),
                gamma: Envelope::new(PLOT_RECORDS),
            },
            every: 1,
            seen: 0,
            stride,
            ticks: 0,
        }
    }

    fn write(&mut self, text: std::fmt::Arguments) {
        if self.error.is_none() {
            if let Err(e) = self.out.write_fmt(text) {
                self.error = Some(e);
            }
        }
    }

    fn header(&mut self) {
        let header = Record::COLUMNS.join(",");
        self.write(format_args!("{header}\n"));
    }

    fn record(&mut self, r: &Record) {
        let c = &r.command;
        if self.ticks.is_multiple_of(self.stride) {
            let [t, x, y, beta, left, right, gamma, offset, s] = r.row();
            self.write(format_args!(
                "{t},{x},{y},{beta},{left},{right},{gamma},{offset},{s}\n"
            ));
        }
        if self.keep {
            let kept = &mut self.kept;
            kept.left.push(r.t, c.u.left);
            kept.right.push(r.t, c.u.right);
            kept.gamma.push(r.t, c.gamma);
            if self.seen.is_multiple_of(self.every) {
                kept.records.push(*r);
                if kept.records.len() == PLOT_RECORDS {
                    let mut k = 0;
                    kept.records.retain(|_| {
                        k += 1;
                        k % 2 == 1
                    });
                    self.every *= 2;
                }
            }
            self.seen += 1;
        }
        self.ticks += 1;
    }

    fn finish(mut self, target: Option<&FsPath>) -> Res<Kept> {
        let name = target.map_or("stdout".to_string(), |t| t.display().to_string());
        if let Some(e) = self.error.take() {
            return Err(err_at!(name, "cannot write: {e}"));
        }
        self.out
            .flush()
            .map_err(|e| err_at!(name, "cannot write: {e}"))?;
        Ok(self.kept)
    }
}

fn refined_csv(f: &tool::RefinedFile) -> String {
    let mut out = String::from("s,sigma,t,speed");
    for i in 0..f.sigma.len() {
        out.push_str(&format!(
            "\n{},{},{},{}",
            f.s[i], f.sigma[i], f.t[i], f.speed[i]
        ));
    }
    out
}

mod plots {
    use diffdrive_refine::front::plot::{svg, Panel, PlotError};
    use diffdrive_refine::{
        front::{tool::Refinement, Problem},
        path::Path,
        refine::ObjectiveKind,
    };

    /// Size of the two-panel figures.
    const SIZE: (u32, u32) = (1000, 900);

    pub fn refined(p: &Problem, done: &Refinement) -> Result<String, PlotError> {
        let (geo, r) = (&done.geometry, &done.refined);
        let len = p.path.length();
        // The schedule is drawn only when there is one (and only where the objective uses it:
        // the time-optimal law does not look at it).
        let desired: Option<Vec<(f64, f64)>> = p
            .desired
            .as_ref()
            .filter(|_| {
                !matches!(
                    p.objective,
                    ObjectiveKind::TimeOptimal | ObjectiveKind::FlyingLap
                )
            })
            .map(|d| {
                (0..=1000)
                    .map(|k| {
                        let s = len * k as f64 / 1000.0;
                        (s, d.speed_at(s))
                    })
                    .collect()
            });
        let speeds = r.timing.node_speeds();
        let refined: Vec<(f64, f64)> = r
            .path_arc_lengths()
            .iter()
            .copied()
            .zip(speeds.iter().copied())
            .collect();
        let (mut ul, mut ur) = (vec![], vec![]);
        for ((&sigma, &t), &v) in r
            .timing
            .nodes()
            .iter()
            .zip(r.timing.node_times())
            .zip(&speeds)
        {
            // Both directions the sign law chatters between: the plot draws their range.
            let wp = geo.wheel_path(&geo.sample(sigma));
            for side in &wp.first {
                ul.push((t, v * side.left));
                ur.push((t, v * side.right));
            }
        }
        let um = p.limits.wheel_speed;
        let mut speed = Panel::new(
            "CoM speed along the path",
            "path arc length s (m)",
            "speed (m/s)",
        );
        if let Some(desired) = desired {
            speed = speed.series("desired", desired);
        }
        let speed = speed.series("refined", refined);
        let wheels = Panel::new(
            "Wheel speeds of the refined law, both sides of the chattering (limits in grey)",
            "t (s)",
            "rad/s",
        )
        .series("uL", ul)
        .series("uR", ur)
        .limit(um)
        .limit(-um);
        svg(&[speed, wheels], SIZE)
    }

    pub fn simulation(p: &Problem, kept: &super::Kept) -> Result<String, PlotError> {
        let records = &kept.records;
        let len = p.path.length();
        let path: Vec<(f64, f64)> = (0..=1000)
            .map(|k| {
                let q = p.path.point(len * k as f64 / 1000.0);
                (q.x, q.y)
            })
            .collect();
        let robot: Vec<(f64, f64)> = records.iter().map(|r| (r.pose.x, r.pose.y)).collect();
        let um = p.limits.wheel_speed;
        let track = Panel::new("Path and CoM trajectory", "X (m)", "Y (m)")
            .series("path", path)
            .series("robot", robot)
            .equal_axes();
        let wheels = Panel::new(
            "Wheel speeds, each tick's range (limits in grey)",
            "t (s)",
            "rad/s",
        )
        .series("uL", kept.left.points())
        .series("uR", kept.right.points())
        .limit(um)
        .limit(-um);
        let gamma = kept.gamma.points();
        if gamma.iter().all(|g| g.1 >= 1.0) {
            return svg(&[track, wheels], SIZE);
        }
        // Where the law asked more than the wheels have, how much the commands were scaled.
        let scaling = Panel::new("Online speed scaling gamma (eq. 18)", "t (s)", "gamma")
            .series("gamma", gamma)
            .limit(1.0);
        svg(&[track, wheels, scaling], (SIZE.0, SIZE.1 * 3 / 2))
    }
}
