//! paper-check: recomputes each claim of Zeiaee, Soltani-Zarrin and Langari with
//! diffdrive-refine and prints a table (id, the paper's number where it prints one, ours,
//! tolerance, PASS/FAIL, verdict, claim). Every reproduced number is computed here, and
//! checked against an independent computation or a bound it can miss; only the "paper" column
//! is copied from the paper. The verdict says what a row found: `reproduced`, `paper slip`
//! (the corrected value; the printed one must miss it by more than its printing precision) or
//! `beyond the paper`. Exits with status 1 when a claim fails.
//!
//! Settings of the Section V runs: Table I robot, eta = 0.3 rad, control period 1 ms,
//! boundary layer eps = 0.01 m where it is compared, speed law by arc length (eq. 18); both
//! switch points are run, the rest of Section V on the one with the smaller total rotation.

mod figures;
mod scenario;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use diffdrive_refine::{
    compatibility::{rescale_to_bound, SufficientBound},
    path::Spline,
    robot::{ReachableSet, Robot, SpeedBound},
    steering::Switching,
    timing::{TimingLaw, Trajectory},
};
use serde::Serialize;

use diffdrive_refine::front::paper::SECTION_V_END_CENTRE;
use scenario::{plans, run, v, EPS, ETA, PERIOD, SPEED};

/// Reproduce and check the claims of the paper.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Args {
    /// Folder for the SVG figures.
    #[arg(long, default_value = "target/paper-check")]
    out: PathBuf,
    /// Print one JSON object with a `rows` array instead of the table.
    #[arg(long)]
    json: bool,
}

/// What a row found, against the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    /// The paper's claim (and its number, where it prints one) holds.
    Reproduced,
    /// The paper's number (or formula) is wrong: the row holds the corrected value, and
    /// passes only where the printed number differs from it by more than its printing
    /// precision.
    Slip,
    /// A check the paper does not make.
    Beyond,
}

#[derive(Debug, Serialize)]
struct Row {
    id: String,
    claim: String,
    /// The number the paper prints, where it prints one.
    paper: Option<f64>,
    reproduced: f64,
    tolerance: f64,
    /// How `reproduced` is compared with `tolerance` (and the target, for `near`).
    #[serde(flatten)]
    criterion: Criterion,
    verdict: String,
    pass: bool,
}

/// A row's test, in the JSON as its rule (`criterion`) and, for `near`, its `target`.
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(tag = "criterion")]
enum Criterion {
    #[serde(rename = "|reproduced - target| <= tolerance")]
    Near { target: f64 },
    #[serde(rename = "reproduced <= tolerance")]
    AtMost,
    #[serde(rename = "reproduced >= tolerance")]
    AtLeast,
}

#[derive(Default)]
struct Table {
    rows: Vec<Row>,
}

/// One row being described: `t.claim(id, text)` then optionally `.printed(p)`, `.slip(p,
/// precision)` or `.beyond()`, and one of `.near`, `.at_most`, `.at_least` adds it.
struct Claim<'t> {
    table: &'t mut Table,
    id: String,
    claim: String,
    paper: Option<f64>,
    verdict: Verdict,
    /// For a slip: the printing precision the printed number must miss the value by.
    precision: f64,
}

impl Table {
    fn claim(&mut self, id: impl Into<String>, claim: impl Into<String>) -> Claim<'_> {
        Claim {
            table: self,
            id: id.into(),
            claim: claim.into(),
            paper: None,
            verdict: Verdict::Reproduced,
            precision: 0.0,
        }
    }
}

impl Claim<'_> {
    /// The number the paper prints.
    fn printed(mut self, p: f64) -> Self {
        self.paper = Some(p);
        self
    }

    /// The paper prints `p`, which is off: the value must differ from it by more than
    /// `precision` (half a unit of its last printed digit).
    fn slip(mut self, p: f64, precision: f64) -> Self {
        self.paper = Some(p);
        self.verdict = Verdict::Slip;
        self.precision = precision;
        self
    }

    /// A slip of a formula, with no number printed.
    fn slip_formula(mut self) -> Self {
        self.verdict = Verdict::Slip;
        self
    }

    fn beyond(mut self) -> Self {
        self.verdict = Verdict::Beyond;
        self
    }

    /// |value - target| <= tol.
    fn near(self, value: f64, target: f64, tol: f64) {
        let ok = (value - target).abs() <= tol;
        self.push(value, tol, Criterion::Near { target }, ok);
    }

    /// value <= bound.
    fn at_most(self, value: f64, bound: f64) {
        self.push(value, bound, Criterion::AtMost, value <= bound);
    }

    /// value >= bound.
    fn at_least(self, value: f64, bound: f64) {
        self.push(value, bound, Criterion::AtLeast, value >= bound);
    }

    fn push(self, value: f64, tolerance: f64, criterion: Criterion, ok: bool) {
        let slip_shown = match (self.verdict, self.paper) {
            (Verdict::Slip, Some(p)) => (value - p).abs() > self.precision,
            _ => true,
        };
        let verdict = match (self.verdict, self.paper) {
            (Verdict::Reproduced, _) => "reproduced".to_string(),
            (Verdict::Slip, Some(p)) => format!("paper slip: {value:.6} (printed {p})"),
            (Verdict::Slip, None) => "paper slip (formula)".to_string(),
            (Verdict::Beyond, _) => "beyond the paper".to_string(),
        };
        self.table.rows.push(Row {
            id: self.id,
            claim: self.claim,
            paper: self.paper,
            reproduced: value,
            tolerance,
            criterion,
            verdict,
            pass: ok && slip_shown && value.is_finite(),
        });
    }
}

/// $B_V(\beta)$ of eq. (4) as the paper prints it, with $d = 2L\cos\phi$: an independent
/// transcription against the library's `b_v` (a rotation of the body-frame matrix).
fn b_v_as_printed(robot: &Robot, beta: f64) -> nalgebra::Matrix2<f64> {
    let (r, l, phi) = (robot.wheel_radius(), robot.com_distance(), robot.phi());
    let d = 2.0 * l * phi.cos();
    let a = r * l * (beta + phi).cos() / d;
    let b = r * l * (beta - phi).sin() / d;
    nalgebra::Matrix2::new(a, r * beta.cos() - a, r * beta.sin() - b, b)
}

/// Over 3600 headings: the largest entry difference between eq. (4) as printed and the
/// library's `b_v`, and the largest relative spread of the printed matrix's singular values
/// (numeric SVD) about the closed forms of eq. (10).
fn eq4_checks(robot: &Robot) -> (f64, f64) {
    let sv = robot.singular_values();
    let (mut diff, mut spread): (f64, f64) = (0.0, 0.0);
    for k in 0..3600 {
        let beta = k as f64 * std::f64::consts::TAU / 3600.0;
        let printed = b_v_as_printed(robot, beta);
        diff = diff.max((printed - robot.b_v(beta)).amax());
        let mut s = nalgebra::SVD::new(printed, false, false).singular_values;
        if s[0] < s[1] {
            s.swap_rows(0, 1);
        }
        spread = spread
            .max(((s[0] - sv.max) / sv.max).abs())
            .max(((s[1] - sv.min) / sv.min).abs());
    }
    (diff, spread)
}

/// The largest wheel speed `trajectory` needs at any heading (720 headings at 2000 times),
/// from the wheel speeds of its velocity: whether it is admissible everywhere.
fn largest_wheel_speed_needed(robot: &Robot, trajectory: &Trajectory) -> f64 {
    let t_end = trajectory.timing().duration();
    let mut worst: f64 = 0.0;
    for i in 0..=2000 {
        let v = trajectory.velocity(t_end * i as f64 / 2000.0);
        for k in 0..720 {
            let beta = k as f64 * std::f64::consts::TAU / 720.0;
            worst = worst.max(robot.wheel_speeds(beta, v).max_abs());
        }
    }
    worst
}

fn main() -> ExitCode {
    let args = Args::parse();
    match check(&args) {
        Ok((table, figures)) => {
            let failed = table.rows.iter().filter(|r| !r.pass).count();
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "rows": table.rows, "failed": failed, "figures": figures })
                );
            } else {
                print_table(&table);
                println!("\n{} passed, {} failed", table.rows.len() - failed, failed);
                println!("figures written:");
                for f in &figures {
                    println!("  {}", f.display());
                }
            }
            if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("paper-check: {e}");
            ExitCode::from(2)
        }
    }
}

/// Width of the table: it fits a 100-column terminal.
const WIDTH: usize = 100;

/// A number as the table shows it: six decimals in a readable range, else three digits and
/// an exponent (a tolerance of 1e-15 is not `0.000000`).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".to_string()
    } else if (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.3e}")
    }
}

/// The row's criterion in words: `within 5e-5 of 0.0808`, `at most 10`, `at least 0.99`.
fn criterion_text(r: &Row) -> String {
    match r.criterion {
        Criterion::Near { target } => format!("within {:.1e} of {}", r.tolerance, num(target)),
        Criterion::AtMost => format!("at most {}", num(r.tolerance)),
        Criterion::AtLeast => format!("at least {}", num(r.tolerance)),
    }
}

/// `text` broken into lines of at most `width` characters after `indent` spaces.
fn wrapped(text: &str, indent: usize, width: usize) -> Vec<String> {
    let mut lines = vec![];
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && indent + line.len() + 1 + word.len() > width {
            lines.push(format!("{:indent$}{line}", ""));
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(format!("{:indent$}{line}", ""));
    }
    lines
}

fn print_table(t: &Table) {
    println!("{:<4}  {:<44} {:>14}  criterion", "", "id", "reproduced");
    println!("{:6}verdict: the claim", "");
    println!("{}", "-".repeat(WIDTH));
    for r in &t.rows {
        println!(
            "{:<4}  {:<44} {:>14}  {}",
            if r.pass { "PASS" } else { "FAIL" },
            r.id,
            num(r.reproduced),
            criterion_text(r)
        );
        let paper = r
            .paper
            .map_or(String::new(), |p| format!(" (paper prints {p})"));
        for line in wrapped(&format!("{}{paper}: {}", r.verdict, r.claim), 6, WIDTH) {
            println!("{line}");
        }
    }
}

fn check(args: &Args) -> Result<(Table, Vec<PathBuf>), Box<dyn std::error::Error>> {
    let mut t = Table::default();
    let robot = Robot::table_i();
    let sv = robot.singular_values();
    let at20 = ReachableSet::new(robot, 20.0)?;
    let at10 = ReachableSet::new(robot, 10.0)?;
    let (r, phi) = (robot.wheel_radius(), robot.phi());

    // Table I and eqs. (4), (10).
    t.claim("d_table_i", "Table I: d = 2 L cos(phi), phi = 0.63 rad")
        .printed(0.0808)
        .near(robot.wheel_separation(), 0.0808, 5e-5);
    let (eq4_gap, spread) = eq4_checks(&robot);
    t.claim("eq4_as_printed", "eq. (4) as printed (with d = 2 L cos phi) is the library's B_V: largest entry difference over 3600 headings")
        .at_most(eq4_gap, 1e-15);
    let at_07 = nalgebra::SVD::new(b_v_as_printed(&robot, 0.7), false, false).singular_values;
    t.claim("sigma_max", "eq. (10): sigma_max = r / sqrt(2), against the numeric SVD of eq. (4) as printed at beta = 0.7")
        .near(sv.max, at_07.max(), 1e-12 * sv.max);
    t.claim(
        "sigma_min",
        "eq. (10): sigma_min = r tan(phi) / sqrt(2), against the same SVD",
    )
    .near(sv.min, at_07.min(), 1e-12 * sv.min);
    t.claim("sigma_beta_independence", "the singular values of eq. (4) as printed do not depend on beta: largest relative gap to eq. (10), numeric SVD over 3600 headings")
        .at_most(spread, 1e-12);

    // Theorems I and II, against closed forms computed here.
    let b2 = at20.bound(SpeedBound::TheoremII);
    let thm2_closed = 20.0 * r * phi.tan() / std::f64::consts::SQRT_2;
    t.claim("thm2_bound_um20", format!("Theorem II: Um sigma_min at Um = 20 is 20 r tan(phi) / sqrt(2) = {thm2_closed:.5}; the printed 0.356 truncates it"))
        .slip(0.356, 5e-4)
        .near(b2, thm2_closed, 1e-12);
    t.claim("thm2_vd_compatible", "V_d = 0.35 is compatible at Um = 20: margin Um sigma_min - V_d (the printed 0.006 follows the truncated bound)")
        .printed(0.006)
        .at_least(b2 - SPEED, 0.0);
    let b1 = at10.bound(SpeedBound::TheoremI);
    let (thm1_printed, thm1_closed) = (0.3465, r * 10.0);
    t.claim("thm1_bound_um10", format!("Theorem I: sqrt(2) Um sigma_max at Um = 10 is r Um = {thm1_closed} exactly; the printed {thm1_printed} would need r = {}", thm1_printed / 10.0))
        .slip(thm1_printed, 5e-5)
        .near(b1, thm1_closed, 1e-15);
    t.claim("thm1_vd_incompatible", "V_d = 0.35 is incompatible at Um = 10: excess V_d - sqrt(2) Um sigma_max (the printed 0.0035 follows the slip above)")
        .printed(0.0035)
        .at_least(SPEED - b1, 0.0);
    let disc = at20.bound(SpeedBound::TightDisc);
    let numeric_disc = (0..36000)
        .map(|k| at20.max_speed(0.3, k as f64 * std::f64::consts::TAU / 36000.0))
        .fold(f64::INFINITY, f64::min);
    t.claim("tight_disc_um20", "largest disc in the reachable rhombus, r Um sin(phi), against the rhombus's numeric inradius (36000 directions)")
        .beyond()
        .near(disc, numeric_disc, 1e-6);

    // Eq. (15): as printed it scales positions; as intended, time.
    let (plans, used) = plans()?;
    let plan = plans[used];
    let centre_path = Spline::new(&[
        [plan.rods[0].centre().x, plan.rods[0].centre().y],
        [plan.rods[1].centre().x, plan.rods[1].centre().y],
        SECTION_V_END_CENTRE,
    ])?;
    let traj = Trajectory::constant_speed(Arc::new(centre_path), SPEED)?;
    let k = b1.min(at10.bound(SpeedBound::TheoremII)) / SPEED;
    let printed_end = v(SECTION_V_END_CENTRE) * k;
    t.claim("eq15_printed_moves_the_path", "eq. (15) as printed (positions times k = Um sigma_min / V_d at Um = 10) moves the rod centre's end point by (m)")
        .slip_formula()
        .at_least((printed_end - v(SECTION_V_END_CENTRE)).norm(), 1e-3);
    let scaled = rescale_to_bound(&traj, &at10, SufficientBound::TheoremII)?;
    t.claim("eq15_time_scaling_admissible", "eq. (15) as a time scaling at Um = 10: the largest wheel speed the rescaled trajectory needs at any heading (2000 times x 720 headings), at most Um")
        .at_most(largest_wheel_speed_needed(&robot, &scaled), 10.0);
    t.claim("eq15_unscaled_inadmissible", "and the trajectory before rescaling needs more than Um = 10 at some heading (so the rescaling is needed)")
        .at_least(largest_wheel_speed_needed(&robot, &traj), 10.0);

    // Section V, both switch points.
    let sw = Switching::Sign;
    let bl = Switching::BoundaryLayer(EPS);
    let mut runs = vec![];
    for (i, p) in plans.iter().enumerate() {
        let sp = p.switch_point();
        let tag = if i == 0 { "a" } else { "b" };
        let name = |what: &str| format!("sec5_plan_{tag}_{what}");
        let head = format!(
            "switch point {} ({:.4}, {:.4}), rotations {:.4} and {:.4} rad{}",
            i + 1,
            sp.x,
            sp.y,
            p.rotations[0].angle,
            p.rotations[1].angle,
            if i == used {
                ", the library's (smaller total rotation)"
            } else {
                ""
            }
        );
        t.claim(
            name("residual"),
            format!("{head}: end-centre error of the plan (m)"),
        )
        .at_most((p.rods[2].centre() - v(SECTION_V_END_CENTRE)).norm(), 1e-12);
        let a = run(p, 20.0, sw, false, PERIOD)?;
        let b = run(p, 10.0, sw, false, PERIOD)?;
        let c = run(p, 10.0, sw, true, PERIOD)?;
        let [cx, cy] = SECTION_V_END_CENTRE;
        t.claim(name("um20_arrives"), format!("{head}, Um = 20: both robots arrive and the rod centre ends at ({cx}, {cy}): final error (m)"))
            .at_most(if a.arrived { a.centre_error } else { f64::INFINITY }, 1e-3);
        let nominal = p.speed_laws(SPEED)?[0].duration();
        t.claim(name("um20_duration"), format!("{head}, Um = 20: duration (s), the nominal {nominal:.3} s / cos(eta) within 0.1 % (sliding progresses at cos(eta) v)"))
            .near(a.duration, nominal / ETA.cos(), 1e-3 * a.duration);
        t.claim(name("um20_switch_wait"), format!("{head}, Um = 20: time between the robots reaching the switch point (s): neither waits for the other"))
            .at_most(a.switch_wait, 0.05);
        t.claim(name("um10_rod_error_per_robot_gamma"), format!("{head}, Um = 10: gamma per robot (the paper's) lets the rod length drift: largest error (m)"))
            .beyond()
            .at_least(b.max_rod_error, 1e-2);
        t.claim(name("um10_rod_error_shared_gamma"), format!("{head}, Um = 10: the smallest gamma shared by both robots keeps the rod: largest error (m)"))
            .beyond()
            .at_most(c.max_rod_error, 1e-3);
        t.claim(
            name("um10_duration_shared_gamma"),
            format!("{head}, Um = 10, shared gamma: duration (s), longer than at Um = 20"),
        )
        .at_least(c.duration, a.duration);
        runs.push((a, b, c));
    }
    // The rest of Section V on the library's plan, whose three sign-law runs are above.
    let (r20, r10, r10s) = runs.swap_remove(used);
    let r20b = run(&plan, 20.0, bl, false, PERIOD)?;
    let r10b = run(&plan, 10.0, bl, true, PERIOD)?;
    let arrived = [&r20, &r10, &r10s, &r20b, &r10b]
        .iter()
        .filter(|r| r.arrived)
        .count();
    t.claim("sec5_all_runs_arrive", "every Section V run (the library's plan) brings both robots to the end of their paths (runs arrived, of 5)")
        .at_least(arrived as f64, 5.0);
    t.claim("sec5_um20_max_unscaled_wheel_speed", format!("Um = 20: the wheel speeds the law asks (the command before gamma) stay below 20 (sign, eta = {ETA}, period {} ms)", PERIOD * 1e3))
        .at_most(r20.max_unscaled, 20.0);
    t.claim(
        "sec5_um20_min_gamma",
        "Um = 20: the scaling never acts (smallest gamma)",
    )
    .near(r20.min_gamma, 1.0, 0.0);
    // The rod error comes from the sign law's chattering under the zero-order hold, so it
    // depends on the control period, which the paper does not give.
    let mut errors = vec![];
    for (id, period) in [
        ("sec5_um20_rod_error_period_0.1ms", 1e-4),
        ("sec5_um20_rod_error_period_1ms", 1e-3),
        ("sec5_um20_rod_error_period_2ms", 2e-3),
    ] {
        let e = if period == PERIOD {
            r20.max_rod_error
        } else {
            run(&plan, 20.0, sw, false, period)?.max_rod_error
        };
        errors.push(e);
        t.claim(id, format!("Um = 20: the distance between the robots stays 1 m at a control period of {} ms: largest error (m), at most 1 mm per ms of period", period * 1e3))
            .at_most(e, 1.0 * period);
    }
    t.claim("sec5_um20_rod_error_grows_with_period", "Um = 20: the rod error grows with the control period: ratio of the error at 2 ms to that at 0.1 ms")
        .beyond()
        .at_least(errors[2] / errors[0], 10.0);
    t.claim("sec5_um10_max_unscaled_wheel_speed", "Um = 10: the law asks more than 10 of the wheels (the command before gamma), so gamma must act")
        .at_least(r10.max_unscaled, 10.0);
    t.claim(
        "sec5_um10_min_gamma",
        "Um = 10: gamma of eq. (18) acts (smallest gamma)",
    )
    .at_most(r10.min_gamma, 0.99);
    t.claim(
        "sec5_um10_tracking_error",
        "Um = 10: the path is still tracked: largest |G| after 5 s (m)",
    )
    .at_most(r10.tracking_error.max(r10s.tracking_error), 1e-2);
    t.claim(
        "sec5_um10_centre_arrival",
        "Um = 10 (shared gamma): the rod centre arrives: final error (m)",
    )
    .at_most(r10s.centre_error, 1e-3);
    t.claim("sec5_um10_duration_boundary_layer", format!("at Um = 10 the boundary layer (eps = {EPS} m) is faster than the sign law: duration (s) against the sign law's"))
        .beyond()
        .at_most(r10b.duration, r10s.duration);
    t.claim("sec5_um20_duration_boundary_layer", "at Um = 20 the boundary layer is faster than the sign law (chattering costs cos(eta)): duration (s)")
        .beyond()
        .at_most(r20b.duration, r20.duration);
    t.claim("sec5_um20_chattering_sign", "Um = 20, sign law: sum of |delta u| over both robots, as a fraction of the steady-sliding theory sum 4 gamma v sin(eta) / (r tan(phi)) per tick")
        .near(r20.chattering / r20.chattering_theory, 1.0, 0.1);
    t.claim("sec5_um20_chattering_boundary_layer", "the boundary layer removes chattering at Um = 20: sum |delta u| against 1 % of the sign law's")
        .beyond()
        .at_most(r20b.chattering, 0.01 * r20.chattering);
    t.claim("sec5_um10_chattering_sign", "Um = 10, sign law, shared gamma: sum of |delta u| as a fraction of the steady-sliding theory")
        .near(r10s.chattering / r10s.chattering_theory, 1.0, 0.1);
    t.claim("sec5_um10_chattering_boundary_layer", "the boundary layer removes chattering at Um = 10: sum |delta u| against 1 % of the sign law's")
        .beyond()
        .at_most(r10b.chattering, 0.01 * r10s.chattering);
    let rw = scenario::run_shared_warp(&plan, 10.0, None)?;
    t.claim("sec5_um10_shared_warp_min_gamma", "one refined law shared by both robots (time-optimal in the rotation angle) needs no online scaling at Um = 10: smallest gamma")
        .beyond()
        .near(rw.min_gamma, 1.0, 0.0);
    t.claim("sec5_um10_shared_warp_max_unscaled_wheel_speed", "shared warp at Um = 10: the largest wheel speed the law asks (the command before gamma) over the simulation")
        .beyond()
        .at_most(rw.max_unscaled, 10.0);
    t.claim(
        "sec5_um10_shared_warp_rod_error",
        "shared warp at Um = 10 keeps the rod: largest error (m)",
    )
    .beyond()
    .at_most(rw.max_rod_error, 1e-3);
    t.claim("sec5_um10_shared_warp_duration", "shared warp at Um = 10, duration (s): within 2 % of the online shared gamma (it keeps the 0.5 % margin)")
        .beyond()
        .at_most(rw.duration, r10s.duration * 1.02);
    let ra = scenario::run_shared_warp(&plan, 10.0, Some(40.0))?;
    t.claim("sec5_um10_shared_warp_am40_min_gamma", "the shared warp with wheel accelerations limited to 40 rad/s^2 (a stop at the switch) needs no online scaling either: smallest gamma")
        .beyond()
        .near(ra.min_gamma, 1.0, 0.0);
    t.claim(
        "sec5_um10_shared_warp_am40_rod_error",
        "shared warp at Um = 10, Am = 40 keeps the rod: largest error (m)",
    )
    .beyond()
    .at_most(ra.max_rod_error, 1e-3);
    t.claim("sec5_um10_shared_warp_am40_duration", "shared warp at Um = 10, Am = 40, duration (s): the acceleration limit and the stop cost time against the speed-limited warp")
        .beyond()
        .at_least(ra.duration, rw.duration);

    // Beyond the paper: the battery sags at t = 10 s and the limit drops from 20 to 10 rad/s.
    let drop = ((20.0, 40.0), (10.0, 10.0));
    let (rr, retimes) = scenario::run_limit_drop(&plan, drop.0, drop.1, true)?;
    let (rn, _) = scenario::run_limit_drop(&plan, drop.0, drop.1, false)?;
    t.claim("sec5_um20_drop_retimes", "Um 20 -> 10 rad/s at t = 10 s (Am = 40, shared warp): the common law is re-timed once, for both robots, at the drop: re-times")
        .beyond()
        .near(retimes.len() as f64, 1.0, 0.0);
    t.claim("sec5_um20_drop_retimed_min_gamma", "with the re-time no online scaling acts before or after the drop: smallest gamma over the run")
        .beyond()
        .near(rr.min_gamma, 1.0, 0.0);
    t.claim(
        "sec5_um20_drop_retimed_rod_error",
        "with the re-time the rod holds: largest error (m)",
    )
    .beyond()
    .at_most(rr.max_rod_error, 1e-3);
    t.claim(
        "sec5_um20_drop_retimed_arrived",
        "with the re-time both robots arrive (1 = yes)",
    )
    .beyond()
    .near(f64::from(u8::from(rr.arrived)), 1.0, 0.0);
    t.claim(
        "sec5_um20_drop_gamma_min_gamma",
        "without re-timing the shared online gamma acts after the drop: smallest gamma",
    )
    .beyond()
    .at_most(rn.min_gamma, 0.99);
    t.claim(
        "sec5_um20_drop_gamma_rod_error",
        "without re-timing, the shared gamma: largest rod error (m)",
    )
    .beyond()
    .at_most(rn.max_rod_error, 1e-2);
    // The re-timed law keeps the bounds sampled for the controller at 20 rad/s, whose wheels
    // turn twice as far per tick: it gives up the 0.5 % margin and that sampled-loop
    // allowance, the largest F - 1 of `tick_inflation` on the pair's loops at 20 rad/s.
    let pair = diffdrive_refine::front::paper::SectionVPair::new(
        &plan,
        diffdrive_refine::steering::SteeringSettings::default(),
    )?;
    let step = drop.0 .0 * (1.0 - diffdrive_refine::refine::DEFAULT_MARGIN) * PERIOD;
    let allowance = pair
        .geometries
        .iter()
        .flat_map(|g| {
            (0..=20_000).map(move |k| {
                let s = g.sample(g.travel() * k as f64 / 20_000.0);
                g.tick_inflation(&s, step).factor - 1.0
            })
        })
        .fold(0.0, f64::max);
    t.claim("sec5_um20_drop_retimed_duration", "duration with the re-time (s): no longer than with the shared gamma (which exceeds the acceleration limit where it cuts in) by more than the 0.5 % margin and the sampled-loop allowance kept from 20 rad/s")
        .beyond()
        .at_most(rr.duration, rn.duration * 1.005 * (1.0 + allowance));
    t.claim("sec5_um20_drop_gamma_duration", "duration with the shared gamma (s): within 1 % of the re-timed law's (both follow the lower limit from the drop on)")
        .beyond()
        .near(rn.duration, rr.duration, 0.01 * rr.duration);

    let figures = figures::write_all(&args.out, &at20, &r20, &r10s)?;
    Ok((t, figures))
}
