//! `diffdrive-refine`: check, refine and simulate from a JSON problem file.
//!
//! Every error is one line on stderr naming the field by its path, with exit status 2; no
//! output file is written unless the whole command succeeds.

use std::io::Write;
use std::path::{Path as FsPath, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use clap::{Parser, Subcommand};
use diffdrive_refine::{
    check_compatibility, simulate, ClosedLoopGeometry, Grid, Objective, ObjectiveName,
    PathFollower, Problem, ReachableSet, RefineSettings, Refined, RefinedTiming, Refiner, SimLog,
    SimSettings, SpeedBound, SpeedLaw, SpeedSource, SufficientBound, TimingLaw, Trajectory,
    Verdict,
};
use serde_json::{json, Value};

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
    },
    /// Run the controller on the problem, with a refined law when given, and write the log.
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
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}

type Res<T> = Result<T, String>;

fn read_problem(file: &FsPath) -> Res<Problem> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| format!("{}: cannot read: {e}", file.display()))?;
    Problem::from_json(&text).map_err(|e| e.to_string())
}

fn geometry(p: &Problem) -> Res<ClosedLoopGeometry> {
    ClosedLoopGeometry::new(p.robot, p.path.clone(), p.start, p.steering).map_err(|e| e.to_string())
}

/// Outputs are written only when the command has succeeded, each through a temporary file
/// renamed into place, so a failure never leaves a partial file.
fn write_all(outputs: Vec<(Option<PathBuf>, String)>) -> Res<()> {
    for (path, text) in outputs {
        match path {
            Some(path) => {
                let tmp = path.with_file_name(format!(
                    ".{}.tmp{}",
                    path.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    std::process::id()
                ));
                std::fs::write(&tmp, text.as_bytes())
                    .and_then(|_| std::fs::rename(&tmp, &path))
                    .map_err(|e| {
                        let _ = std::fs::remove_file(&tmp);
                        format!("{}: cannot write: {e}", path.display())
                    })?;
            }
            None => {
                let mut out = std::io::stdout().lock();
                out.write_all(text.as_bytes())
                    .and_then(|_| out.write_all(b"\n"))
                    .map_err(|e| format!("stdout: {e}"))?;
            }
        }
    }
    Ok(())
}

fn run(cmd: Command) -> Res<()> {
    match cmd {
        Command::Check { problem } => {
            let p = read_problem(&problem)?;
            write_all(vec![(None, check(&p)?.to_string())])
        }
        Command::Refine {
            problem,
            output,
            csv,
            plot,
        } => {
            let p = read_problem(&problem)?;
            let start = Instant::now();
            let geo = geometry(&p)?;
            let refined = refine(&p, &geo)?;
            let seconds = start.elapsed().as_secs_f64();
            let mut outputs = vec![(output, refined_json(&p, &refined, seconds).to_string())];
            if let Some(csv) = csv {
                outputs.push((Some(csv), refined_csv(&refined)));
            }
            if let Some(plot) = plot {
                outputs.push((Some(plot), plots::refined(&p, &geo, &refined)?));
            }
            write_all(outputs)
        }
        Command::Simulate {
            problem,
            timing,
            output,
            plot,
        } => {
            let p = read_problem(&problem)?;
            let geo = geometry(&p)?;
            let law = match timing {
                Some(file) => {
                    SpeedLaw::new(Arc::new(read_refined(&file, &geo)?), SpeedSource::Travel)
                }
                None => SpeedLaw::new(p.desired.clone(), SpeedSource::PathArcLength),
            };
            let mut follower = PathFollower::new(
                p.robot,
                p.path.clone(),
                p.steering,
                law,
                Some(p.limits.wheel_speed),
            )
            .map_err(|e| e.to_string())?;
            let duration = p.desired.duration();
            let settings = SimSettings {
                max_time: (20.0 * duration).max(60.0),
                ..SimSettings::default()
            };
            let (log, _) =
                simulate(&mut follower, p.start, &settings).map_err(|e| e.to_string())?;
            let mut outputs = vec![(output, log_csv(&log))];
            if let Some(plot) = plot {
                outputs.push((Some(plot), plots::simulation(&p, &log)?));
            }
            write_all(outputs)
        }
    }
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

fn check(p: &Problem) -> Res<Value> {
    let set = ReachableSet::new(p.robot, p.limits.wheel_speed).map_err(|e| e.to_string())?;
    let traj = Trajectory::new(p.path.clone(), p.desired.clone()).map_err(|e| e.to_string())?;
    let geo = geometry(p)?;
    let law = SpeedLaw::new(p.desired.clone(), SpeedSource::PathArcLength);
    let exact = geo.check(&law, &set);
    Ok(json!({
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
    }))
}

fn refine(p: &Problem, geo: &ClosedLoopGeometry) -> Res<Refined> {
    let settings = RefineSettings {
        grid: Grid::Uniform(p.grid),
        boundary: p.boundary,
        strict: p.strict,
        ..RefineSettings::default()
    };
    let refiner = Refiner::new(geo, p.limits, settings).map_err(|e| e.to_string())?;
    let d: &dyn TimingLaw = p.desired.as_ref();
    let objective = match p.objective {
        ObjectiveName::TimeOptimal => Objective::TimeOptimal,
        ObjectiveName::MinimalWarp => Objective::MinimalWarp(d),
        ObjectiveName::GlobalRescale => Objective::GlobalRescale(d, SufficientBound::TightDisc),
        ObjectiveName::OnlineGamma => Objective::OnlineGamma(d),
    };
    refiner.solve(objective).map_err(|e| e.to_string())
}

fn refined_json(p: &Problem, r: &Refined, seconds: f64) -> Value {
    let mut warnings = p.warnings.clone();
    warnings.extend(r.report.warnings.iter().cloned());
    json!({
        "status": r.report.solver.status,
        "objective": p.objective,
        "duration": r.report.duration,
        "s": r.path_arc_lengths(),
        "sigma": r.timing.nodes(),
        "t": r.timing.node_times(),
        "speed": r.timing.node_speeds(),
        "max_wheel_speed": r.report.max_wheel_speed,
        "max_wheel_accel": r.report.max_wheel_accel,
        "schedule_deviation_rms": r.report.schedule_deviation.map(|d| d.rms),
        "solver_iterations": r.report.solver.iterations,
        "solve_seconds": seconds,
        "warnings": warnings,
    })
}

fn refined_csv(r: &Refined) -> String {
    let mut out = String::from("s,sigma,t,speed\n");
    let (s, sigma, t, v) = (
        r.path_arc_lengths(),
        r.timing.nodes(),
        r.timing.node_times(),
        r.timing.node_speeds(),
    );
    for i in 0..sigma.len() {
        out.push_str(&format!("{},{},{},{}\n", s[i], sigma[i], t[i], v[i]));
    }
    out
}

fn read_refined(file: &FsPath, geo: &ClosedLoopGeometry) -> Res<RefinedTiming> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{name}: {e}"))?;
    let array = |key: &str| -> Res<Vec<f64>> {
        v.get(key)
            .and_then(Value::as_array)
            .ok_or_else(|| {
                format!("{name}: {key}: missing (expected an array written by `refine`)")
            })?
            .iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64()
                    .ok_or_else(|| format!("{name}: {key}[{i}]: expected a number"))
            })
            .collect()
    };
    let law = RefinedTiming::from_nodes(array("sigma")?, &array("t")?, &array("speed")?)
        .map_err(|e| format!("{name}: {e}"))?;
    let (end, travel) = (law.total_arc_length(), geo.travel());
    if (end - travel).abs() > 1e-6 * (1.0 + travel) {
        return Err(format!(
            "{name}: sigma: ends at {end} m but this problem's robot travels {travel} m: refined for another problem"
        ));
    }
    Ok(law)
}

fn log_csv(log: &SimLog) -> String {
    let mut out = String::from("time,X,Y,beta,uL,uR,gamma,lateral_error,s\n");
    for r in &log.records {
        let c = &r.command;
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            r.t, r.pose.x, r.pose.y, r.pose.heading, c.u.left, c.u.right, c.gamma, c.offset, c.s
        ));
    }
    out
}

mod plots {
    use diffdrive_refine::{ClosedLoopGeometry, Path, Problem, Refined, SimLog};
    use plotters::prelude::*;

    type Series = Vec<(String, Vec<(f64, f64)>, RGBColor)>;

    const BLUE: RGBColor = RGBColor(31, 119, 180);
    const ORANGE: RGBColor = RGBColor(255, 127, 14);
    const GREY: RGBColor = RGBColor(120, 120, 120);

    fn range(series: &Series, extra_y: &[f64]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
        let pts = series.iter().flat_map(|s| s.1.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        for &y in extra_y {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let (px, py) = (0.03 * (x1 - x0).max(1e-9), 0.05 * (y1 - y0).max(1e-9));
        (x0 - px..x1 + px, y0 - py..y1 + py)
    }

    fn panel<DB: DrawingBackend>(
        area: &DrawingArea<DB, plotters::coord::Shift>,
        title: &str,
        labels: (&str, &str),
        series: &Series,
        limits: &[f64],
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: &dyn std::fmt::Display| format!("plot: {e}");
        let (xr, yr) = range(series, limits);
        let mut ch = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(|e| err(&e))?;
        ch.configure_mesh()
            .x_desc(labels.0)
            .y_desc(labels.1)
            .draw()
            .map_err(|e| err(&e))?;
        for &l in limits {
            ch.draw_series(LineSeries::new(
                vec![(xr.start, l), (xr.end, l)],
                GREY.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
        }
        for (name, pts, color) in series {
            let c = *color;
            ch.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1)))
                .map_err(|e| err(&e))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        Ok(())
    }

    fn two_panels(
        top: (&str, (&str, &str), Series, Vec<f64>),
        bottom: (&str, (&str, &str), Series, Vec<f64>),
    ) -> Result<String, String> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (1000, 900)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| format!("plot: {e}"))?;
            let (a, b) = root.split_vertically(450);
            panel(&a, top.0, top.1, &top.2, &top.3)?;
            panel(&b, bottom.0, bottom.1, &bottom.2, &bottom.3)?;
            root.present().map_err(|e| format!("plot: {e}"))?;
        }
        Ok(svg)
    }

    pub fn refined(p: &Problem, geo: &ClosedLoopGeometry, r: &Refined) -> Result<String, String> {
        let len = p.path.length();
        let desired: Vec<(f64, f64)> = (0..=1000)
            .map(|k| {
                let s = len * k as f64 / 1000.0;
                (s, p.desired.speed_at(s))
            })
            .collect();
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
            // Per wheel, the larger of the two chattering directions (with its sign).
            let wp = geo.wheel_path(&geo.sample(sigma));
            let pick = |a: f64, b: f64| if a.abs() >= b.abs() { a } else { b };
            ul.push((t, v * pick(wp.first[0].left, wp.first[1].left)));
            ur.push((t, v * pick(wp.first[0].right, wp.first[1].right)));
        }
        let um = p.limits.wheel_speed;
        two_panels(
            (
                "CoM speed along the path",
                ("path arc length s (m)", "speed (m/s)"),
                vec![
                    ("desired".into(), desired, GREY),
                    ("refined".into(), refined, BLUE),
                ],
                vec![],
            ),
            (
                "Wheel speeds of the refined law (limits in grey)",
                ("t (s)", "rad/s"),
                vec![("uL".into(), ul, BLUE), ("uR".into(), ur, ORANGE)],
                vec![um, -um],
            ),
        )
    }

    pub fn simulation(p: &Problem, log: &SimLog) -> Result<String, String> {
        let len = p.path.length();
        let path: Vec<(f64, f64)> = (0..=1000)
            .map(|k| {
                let q = p.path.point(len * k as f64 / 1000.0);
                (q.x, q.y)
            })
            .collect();
        let step = (log.records.len() / 5000).max(1);
        let robot: Vec<(f64, f64)> = log
            .records
            .iter()
            .step_by(step)
            .map(|r| (r.pose.x, r.pose.y))
            .collect();
        let ul = log
            .records
            .iter()
            .step_by(step)
            .map(|r| (r.t, r.command.u.left))
            .collect();
        let ur = log
            .records
            .iter()
            .step_by(step)
            .map(|r| (r.t, r.command.u.right))
            .collect();
        let um = p.limits.wheel_speed;
        two_panels(
            (
                "Path and CoM trajectory",
                ("X (m)", "Y (m)"),
                vec![("path".into(), path, GREY), ("robot".into(), robot, BLUE)],
                vec![],
            ),
            (
                "Wheel speeds (limits in grey)",
                ("t (s)", "rad/s"),
                vec![("uL".into(), ul, BLUE), ("uR".into(), ur, ORANGE)],
                vec![um, -um],
            ),
        )
    }
}
