//! Timing strategies compared: the desired timing, global rescaling (eq. 15, paper's and
//! tight bound), the online gamma of eq. (18), the minimal warp and the time-optimal law, on
//! the Section V path of the faster robot at Um = 10 and on a figure-eight. Prints duration,
//! largest wheel speed and acceleration, and schedule deviation; draws speed against arc
//! length for all of them into `target/compare_timing/`.
//!
//! `cargo run --release --example compare_timing`

use std::error::Error;
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use diffdrive_refine::front::paper::section_v_plan;
use diffdrive_refine::front::plot::{svg, Panel};
use diffdrive_refine::{
    carry::plan_paths,
    compatibility::SufficientBound,
    geometry::ClosedLoopGeometry,
    path::{Parametric, Path},
    refine::{Limits, Objective, RefineSettings, Refined, Refiner},
    robot::{ReachableSet, Robot},
    steering::{Pose, SteeringSettings, Switching},
    timing::{ConstantSpeed, SpeedLaw, SpeedSource, TimingLaw},
};

const UM: f64 = 10.0;
const AM: f64 = 40.0;

struct Scenario {
    name: &'static str,
    steering: SteeringSettings,
    path: Arc<dyn Path>,
    start: Pose,
    desired: Arc<dyn TimingLaw>,
}

fn scenarios() -> Result<Vec<Scenario>, Box<dyn Error>> {
    // The plan paper-check uses (smaller total rotation); robot 2 is the faster one.
    let plan = section_v_plan()?;
    let paths = plan_paths(&plan)?;
    let laws = plan.speed_laws(0.35)?;
    // Figure-eight (lemniscate of Gerono), 3 m across, started on the path driving backwards.
    let eight = Parametric::new(
        |t: f64| 1.5 * t.sin(),
        |t: f64| 1.5 * t.sin() * t.cos(),
        0.0,
        2.0 * PI,
    )?;
    let f0 = eight.frame(0.0);
    let eight_len = eight.length();
    Ok(vec![
        Scenario {
            name: "section_v_robot2",
            // The paper's sign law.
            steering: SteeringSettings::default(),
            path: paths[1].clone(),
            start: Pose::new(3.0, 1.0, FRAC_PI_2)?,
            desired: Arc::new(laws[1].clone()),
        },
        Scenario {
            name: "figure_eight",
            // A boundary layer, and a desired speed the robot can hold where it drives straight
            // but not through the turns: where the warp has room to catch up.
            steering: SteeringSettings {
                eta: 0.3,
                switching: Switching::BoundaryLayer(0.01),
            },
            path: Arc::new(eight),
            start: Pose::new(f0.point.x, f0.point.y, f0.tangent_angle + PI)?,
            desired: Arc::new(ConstantSpeed::new(0.335, eight_len)?),
        },
    ])
}

fn main() -> Result<(), Box<dyn Error>> {
    let robot = Robot::table_i();
    let out = std::path::Path::new("target/compare_timing");
    std::fs::create_dir_all(out)?;
    for sc in scenarios()? {
        let geo = ClosedLoopGeometry::new(robot, sc.path.clone(), sc.start, sc.steering)?;
        let speed_only = Refiner::new(&geo, Limits::new(UM), RefineSettings::default())?;
        let strict = RefineSettings {
            strict: true,
            ..RefineSettings::default()
        };
        let with_accel = Refiner::new(&geo, Limits::new(UM).with_accel(AM), strict)?;
        let d = sc.desired.as_ref();
        let runs: Vec<(&str, Refined)> = vec![
            (
                "global rescale (paper)",
                speed_only.solve(Objective::GlobalRescale(d, SufficientBound::TheoremII))?,
            ),
            (
                "global rescale (tight)",
                speed_only.solve(Objective::GlobalRescale(d, SufficientBound::TightDisc))?,
            ),
            ("online gamma", speed_only.solve(Objective::OnlineGamma(d))?),
            ("minimal warp", speed_only.solve(Objective::MinimalWarp(d))?),
            ("time optimal", speed_only.solve(Objective::TimeOptimal)?),
            (
                "minimal warp, Am = 40 (strict)",
                with_accel.solve(Objective::MinimalWarp(d))?,
            ),
            (
                "time optimal, Am = 40 (strict)",
                with_accel.solve(Objective::TimeOptimal)?,
            ),
        ];
        // The desired law itself, by path arc length as eq. (18) runs it, checked on the loop.
        let desired_law = SpeedLaw::new(sc.desired.clone(), SpeedSource::PathArcLength);
        let verdict = geo.check(&desired_law, &ReachableSet::new(robot, UM)?);
        println!(
            "\n{} ({:.2} m of path, {:.2} m travelled), Um = {UM}",
            sc.name,
            sc.path.length(),
            geo.travel()
        );
        println!(
            "{:<32} {:>10} {:>12} {:>12} {:>12}",
            "timing", "duration s", "max |u|", "max |du/dt|", "sched. rms s"
        );
        println!(
            "{:<32} {:>10.3} {:>12.3} {:>12} {:>12}",
            "desired",
            sc.desired.duration(),
            verdict.max_wheel_speed,
            "-",
            "0"
        );
        for (name, r) in &runs {
            let acc = r
                .report
                .max_wheel_accel
                .map_or("-".to_string(), |a| format!("{a:.3}"));
            let dev = r
                .report
                .schedule_deviation
                .map_or("-".to_string(), |d| format!("{:.3}", d.rms));
            println!(
                "{:<32} {:>10.3} {:>12.3} {:>12} {:>12}",
                name, r.report.duration, r.report.max_wheel_speed, acc, dev
            );
        }
        plot(
            &out.join(format!("{}.svg", sc.name)),
            sc.name,
            sc.desired.as_ref(),
            sc.path.length(),
            &runs,
        )?;
    }
    println!("\nfigures: {}", out.display());
    Ok(())
}

fn plot(
    file: &std::path::Path,
    title: &str,
    desired: &dyn TimingLaw,
    len: f64,
    runs: &[(&str, Refined)],
) -> Result<(), Box<dyn Error>> {
    let desired_pts: Vec<(f64, f64)> = (0..=1000)
        .map(|k| {
            let s = len * k as f64 / 1000.0;
            (s, desired.speed_at(s))
        })
        .collect();
    let panel = runs.iter().fold(
        Panel::new(
            format!("{title}: CoM speed along the path, Um = {UM}"),
            "path arc length s (m)",
            "speed (m/s)",
        )
        .series("desired", desired_pts),
        |panel, (name, r)| {
            let pts = r
                .path_arc_lengths()
                .iter()
                .copied()
                .zip(r.timing.node_speeds())
                .collect();
            panel.series(*name, pts)
        },
    );
    std::fs::write(file, svg(&[panel], (1000, 600))?)?;
    Ok(())
}
