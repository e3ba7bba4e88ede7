//! paper-check: recomputes each claim of Zeiaee, Soltani-Zarrin and Langari with
//! diffdrive-refine and prints a table (id, claim, the paper's number, ours, tolerance,
//! PASS/FAIL). Every reproduced number is computed here; only the "paper" column is copied
//! from the paper. Exits with status 1 when a claim fails.
//!
//! Settings of the Section V runs: Table I robot, eta = 0.3 rad, control period 1 ms,
//! boundary layer eps = 0.01 m where it is compared, speed law by arc length (eq. 18), the
//! switch point with the smaller total rotation (both are printed).

mod figures;
mod scenario;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use diffdrive_refine::{
    rescale_to_bound, ReachableSet, Robot, SpeedBound, Spline, SufficientBound, Switching,
    TimingLaw, Trajectory,
};
use serde::Serialize;

use diffdrive_refine::paper::SECTION_V_END_CENTRE;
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

/// How a reproduced number is judged.
#[derive(Debug, Clone, Copy)]
enum Criterion {
    /// |reproduced - paper| <= tol.
    Near(f64),
    /// reproduced <= tol.
    AtMost,
    /// reproduced >= tol.
    AtLeast,
}

#[derive(Debug, Serialize)]
struct Row {
    id: &'static str,
    claim: String,
    paper: Option<f64>,
    reproduced: f64,
    tolerance: f64,
    criterion: &'static str,
    pass: bool,
}

#[derive(Default)]
struct Table {
    rows: Vec<Row>,
}

impl Table {
    fn add(
        &mut self,
        id: &'static str,
        claim: impl Into<String>,
        paper: Option<f64>,
        reproduced: f64,
        crit: Criterion,
        tol: f64,
    ) {
        let (pass, criterion) = match crit {
            Criterion::Near(p) => (
                (reproduced - p).abs() <= tol,
                "|reproduced - paper| <= tolerance",
            ),
            Criterion::AtMost => (reproduced <= tol, "reproduced <= tolerance"),
            Criterion::AtLeast => (reproduced >= tol, "reproduced >= tolerance"),
        };
        self.rows.push(Row {
            id,
            claim: claim.into(),
            paper,
            reproduced,
            tolerance: tol,
            criterion,
            pass: pass && reproduced.is_finite(),
        });
    }
}

fn numeric_singular_value_spread(robot: &Robot) -> f64 {
    let sv = robot.singular_values();
    let mut worst: f64 = 0.0;
    for k in 0..3600 {
        let beta = k as f64 * std::f64::consts::TAU / 3600.0;
        let mut s = nalgebra::SVD::new(robot.b_v(beta), false, false).singular_values;
        if s[0] < s[1] {
            s.swap_rows(0, 1);
        }
        worst = worst
            .max(((s[0] - sv.max) / sv.max).abs())
            .max(((s[1] - sv.min) / sv.min).abs());
    }
    worst
}

fn main() -> ExitCode {
    let args = Args::parse();
    match check(&args) {
        Ok(table) => {
            let failed = table.rows.iter().filter(|r| !r.pass).count();
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "rows": table.rows, "failed": failed })
                );
            } else {
                print_table(&table);
                println!("\n{} passed, {} failed", table.rows.len() - failed, failed);
                println!("figures: {}", args.out.display());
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

fn print_table(t: &Table) {
    println!(
        "{:<40} {:>12} {:>14} {:>11}  {:<4}  claim",
        "id", "paper", "reproduced", "tolerance", ""
    );
    for r in &t.rows {
        let paper = r.paper.map_or("-".to_string(), |p| format!("{p:.6}"));
        println!(
            "{:<40} {:>12} {:>14.6} {:>11.3e}  {:<4}  {}",
            r.id,
            paper,
            r.reproduced,
            r.tolerance,
            if r.pass { "PASS" } else { "FAIL" },
            r.claim
        );
    }
}

fn check(args: &Args) -> Result<Table, Box<dyn std::error::Error>> {
    let mut t = Table::default();
    let robot = Robot::table_i();
    let sv = robot.singular_values();
    let at20 = ReachableSet::new(robot, 20.0)?;
    let at10 = ReachableSet::new(robot, 10.0)?;
    use Criterion::*;

    t.add(
        "d_table_i",
        "Table I: d = 2 L cos(phi), phi = 0.63 rad",
        Some(0.0808),
        robot.wheel_separation(),
        Near(0.0808),
        5e-5,
    );
    t.add(
        "sigma_max",
        "eq. (10): sigma_max = r / sqrt(2)",
        Some(0.0244659),
        sv.max,
        Near(0.0244659),
        1e-7,
    );
    t.add(
        "sigma_min",
        "eq. (10): sigma_min = r tan(phi) / sqrt(2)",
        Some(0.0178384),
        sv.min,
        Near(0.0178384),
        1e-7,
    );
    t.add("sigma_beta_independence", "singular values do not depend on beta: largest relative gap, numeric SVD over 3600 headings", None, numeric_singular_value_spread(&robot), AtMost, 1e-12);
    let b2 = at20.bound(SpeedBound::TheoremII);
    t.add(
        "thm2_bound_um20",
        "Theorem II: Um sigma_min at Um = 20",
        Some(0.356),
        b2,
        Near(0.356),
        1e-3,
    );
    t.add(
        "thm2_vd_compatible",
        "V_d = 0.35 is compatible at Um = 20: margin Um sigma_min - V_d",
        Some(0.006),
        b2 - SPEED,
        AtLeast,
        0.0,
    );
    let b1 = at10.bound(SpeedBound::TheoremI);
    t.add("thm1_bound_um10", "Theorem I: sqrt(2) Um sigma_max at Um = 10; it equals r Um = 0.346 exactly, the paper's 0.3465 would need r = 0.03465", Some(0.3465), b1, Near(0.3465), 1e-3);
    t.add(
        "thm1_vd_incompatible",
        "V_d = 0.35 is incompatible at Um = 10: excess V_d - sqrt(2) Um sigma_max",
        Some(0.0035),
        SPEED - b1,
        AtLeast,
        0.0,
    );
    let disc = at20.bound(SpeedBound::TightDisc);
    let numeric_disc = (0..36000)
        .map(|k| at20.max_speed(0.3, k as f64 * std::f64::consts::TAU / 36000.0))
        .fold(f64::INFINITY, f64::min);
    t.add("tight_disc_um20", "beyond the paper: largest disc in the reachable rhombus, r Um sin(phi), against the rhombus's numeric inradius (36000 directions)", None, disc, Near(numeric_disc), 1e-6);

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
    t.add("eq15_printed_moves_the_path", "eq. (15) as printed (positions times k = Um sigma_min / V_d at Um = 10) moves the rod centre's end point by (m)", None, (printed_end - v(SECTION_V_END_CENTRE)).norm(), AtLeast, 1e-3);
    let scaled = rescale_to_bound(&traj, &at10, SufficientBound::TheoremII)?;
    let end_gap = (scaled.position(scaled.timing().duration()) - v(SECTION_V_END_CENTRE)).norm();
    t.add(
        "eq15_time_scaling_end_point",
        "eq. (15) as a time scaling keeps the path: end-point error (m)",
        None,
        end_gap,
        AtMost,
        1e-9,
    );
    t.add(
        "eq15_time_scaling_peak_speed",
        "eq. (15) as a time scaling: new peak speed equals Um sigma_min at Um = 10",
        None,
        scaled.timing().max_speed().speed,
        Near(at10.bound(SpeedBound::TheoremII)),
        1e-12,
    );

    // Section V.
    let sw = Switching::Sign;
    let bl = Switching::BoundaryLayer(EPS);
    for (i, p) in plans.iter().enumerate() {
        let sp = p.switch_point();
        t.add(if i == 0 { "sec5_switch_point_a_residual" } else { "sec5_switch_point_b_residual" },
              format!("switch point {} ({:.4}, {:.4}), rotations {:.4} and {:.4} rad{}: end-centre error (m)", i + 1, sp.x, sp.y, p.rotations[0].angle, p.rotations[1].angle, if i == used { ", used (smaller total rotation)" } else { "" }),
              None, (p.rods[2].centre() - v(SECTION_V_END_CENTRE)).norm(), AtMost, 1e-12);
    }
    let r20 = run(&plan, 20.0, sw, false)?;
    let r10 = run(&plan, 10.0, sw, false)?;
    let r10s = run(&plan, 10.0, sw, true)?;
    let r20b = run(&plan, 20.0, bl, false)?;
    let r10b = run(&plan, 10.0, bl, true)?;
    let settings = format!("(sign, eta = {ETA}, period {} ms)", PERIOD * 1e3);
    let arrived = [&r20, &r10, &r10s, &r20b, &r10b]
        .iter()
        .filter(|r| r.arrived)
        .count();
    t.add(
        "sec5_all_runs_arrive",
        "every Section V run brings both robots to the end of their paths (runs arrived, of 5)",
        None,
        arrived as f64,
        AtLeast,
        5.0,
    );
    t.add(
        "sec5_um20_max_wheel_speed",
        format!("Um = 20: the wheel speeds stay below 20 {settings}"),
        Some(20.0),
        r20.max_wheel_speed,
        AtMost,
        20.0,
    );
    t.add(
        "sec5_um20_min_gamma",
        "Um = 20: the scaling never acts (smallest gamma)",
        Some(1.0),
        r20.min_gamma,
        Near(1.0),
        0.0,
    );
    t.add(
        "sec5_um20_max_rod_error",
        "Um = 20: the distance between the robots stays 1 m: largest error (m)",
        Some(0.0),
        r20.max_rod_error,
        AtMost,
        1e-3,
    );
    t.add(
        "sec5_um20_centre_arrival",
        "Um = 20: the rod centre arrives at (-7.4, 2.9): final error (m)",
        Some(0.0),
        r20.centre_error,
        AtMost,
        1e-3,
    );
    t.add(
        "sec5_um10_max_wheel_speed",
        "Um = 10: the wheel speeds reach the limit 10 and never exceed it",
        Some(10.0),
        r10.max_wheel_speed,
        Near(10.0),
        1e-9,
    );
    t.add(
        "sec5_um10_min_gamma",
        "Um = 10: gamma of eq. (18) acts (smallest gamma)",
        None,
        r10.min_gamma,
        AtMost,
        0.99,
    );
    t.add(
        "sec5_um10_tracking_error",
        "Um = 10: the path is still tracked: largest |G| after 5 s (m)",
        Some(0.0),
        r10.tracking_error.max(r10s.tracking_error),
        AtMost,
        1e-2,
    );
    t.add(
        "sec5_um10_centre_arrival",
        "Um = 10 (shared gamma): the rod centre arrives: final error (m)",
        Some(0.0),
        r10s.centre_error,
        AtMost,
        1e-3,
    );
    t.add("sec5_um10_rod_error_per_robot_gamma", "beyond the paper: gamma per robot (the paper's) lets the rod length drift: largest error (m)", None, r10.max_rod_error, AtLeast, 1e-2);
    t.add("sec5_um10_rod_error_shared_gamma", "beyond the paper: the smallest gamma shared by both robots keeps the rod: largest error (m)", None, r10s.max_rod_error, AtMost, 1e-3);
    let nominal = plan.speed_laws(SPEED)?[0].duration();
    t.add("sec5_um20_duration_sign", format!("Um = 20, sign law: duration (s), at least the speed law's nominal {nominal:.3} s (sliding progresses at cos(eta) v)"), None, r20.duration, AtLeast, nominal);
    t.add("sec5_um10_duration_sign", "Um = 10 takes longer than Um = 20 (shared gamma, sign law): duration (s) against the Um = 20 duration", None, r10s.duration, AtLeast, r20.duration);
    t.add("sec5_um10_duration_boundary_layer", format!("beyond the paper: at Um = 10 the boundary layer (eps = {EPS} m) is faster than the sign law: duration (s) against the sign law's"), None, r10b.duration, AtMost, r10s.duration);
    t.add("sec5_um20_duration_boundary_layer", "beyond the paper: at Um = 20 the boundary layer is faster than the sign law (chattering costs cos(eta)): duration (s)", None, r20b.duration, AtMost, r20.duration);
    t.add("sec5_um20_chattering_sign", "Um = 20, sign law: sum of |delta u| over both robots, as a fraction of the steady-sliding theory sum 4 gamma v sin(eta) / (r tan(phi)) per tick", None, r20.chattering / r20.chattering_theory, Near(1.0), 0.1);
    t.add("sec5_um20_chattering_boundary_layer", "beyond the paper: the boundary layer removes chattering at Um = 20: sum |delta u| against 1 % of the sign law's", None, r20b.chattering, AtMost, 0.01 * r20.chattering);
    t.add("sec5_um10_chattering_sign", "Um = 10, sign law, shared gamma: sum of |delta u| as a fraction of the steady-sliding theory", None, r10s.chattering / r10s.chattering_theory, Near(1.0), 0.1);
    t.add("sec5_um10_chattering_boundary_layer", "beyond the paper: the boundary layer removes chattering at Um = 10: sum |delta u| against 1 % of the sign law's", None, r10b.chattering, AtMost, 0.01 * r10s.chattering);
    let rw = scenario::run_shared_warp(&plan, 10.0, None)?;
    t.add("sec5_um10_shared_warp_min_gamma", "beyond the paper: one refined law shared by both robots (time-optimal in the rotation angle) needs no online scaling at Um = 10: smallest gamma", None, rw.min_gamma, Near(1.0), 0.0);
    t.add(
        "sec5_um10_shared_warp_max_wheel_speed",
        "beyond the paper: shared warp at Um = 10: largest wheel speed over the simulation",
        Some(10.0),
        rw.max_wheel_speed,
        AtMost,
        10.0,
    );
    t.add(
        "sec5_um10_shared_warp_rod_error",
        "beyond the paper: shared warp at Um = 10 keeps the rod: largest error (m)",
        None,
        rw.max_rod_error,
        AtMost,
        1e-3,
    );
    t.add(
        "sec5_um10_shared_warp_duration",
        "beyond the paper: shared warp at Um = 10, duration (s): within 2 % of the online shared gamma (it keeps the 0.5 % margin)",
        None,
        rw.duration,
        AtMost,
        r10s.duration * 1.02,
    );
    let ra = scenario::run_shared_warp(&plan, 10.0, Some(40.0))?;
    t.add("sec5_um10_shared_warp_am40_min_gamma", "beyond the paper: the shared warp with wheel accelerations limited to 40 rad/s^2 (a stop at the switch) needs no online scaling either: smallest gamma", None, ra.min_gamma, Near(1.0), 0.0);
    t.add(
        "sec5_um10_shared_warp_am40_rod_error",
        "beyond the paper: shared warp at Um = 10, Am = 40 keeps the rod: largest error (m)",
        None,
        ra.max_rod_error,
        AtMost,
        1e-3,
    );
    t.add("sec5_um10_shared_warp_am40_duration", "beyond the paper: shared warp at Um = 10, Am = 40, duration (s): the acceleration limit and the stop cost time against the speed-limited warp", None, ra.duration, AtLeast, rw.duration);

    figures::write_all(&args.out, &at20, &r20, &r10s)?;
    Ok(t)
}
