//! SVG figures in the spirit of the paper's Figs. 2 and 4-8.

use std::path::{Path as FsPath, PathBuf};

use diffdrive_refine::front::plot::{svg, Panel};
use diffdrive_refine::{
    robot::{ReachableSet, SpeedBound},
    sim::SimLog,
};

use crate::scenario::Run;

type Res = Result<(), Box<dyn std::error::Error>>;

/// Every how many ticks a point of a trajectory is plotted (the logs run at 1 kHz).
const DECIMATE: usize = 10;

/// `panel` with every named series of `series` added.
fn with(panel: Panel, series: impl IntoIterator<Item = (String, Vec<(f64, f64)>)>) -> Panel {
    series
        .into_iter()
        .fold(panel, |p, (name, pts)| p.series(name, pts))
}

/// One panel as an SVG file, which is added to `written`.
fn write(written: &mut Vec<PathBuf>, file: &FsPath, panel: Panel) -> Res {
    write_panels(written, file, &[panel])
}

/// Panels stacked in one SVG file, which is added to `written`.
fn write_panels(written: &mut Vec<PathBuf>, file: &FsPath, panels: &[Panel]) -> Res {
    let height = if panels.len() == 1 {
        600
    } else {
        450 * panels.len() as u32
    };
    std::fs::write(file, svg(panels, (900, height))?)?;
    written.push(file.to_path_buf());
    Ok(())
}

/// Every tick's wheel speeds (the panel draws each pixel column's range: the sign law's
/// chattering is a band, not the side a stride would land on).
fn wheel_series(logs: &[SimLog]) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut out = vec![];
    for (i, log) in logs.iter().enumerate() {
        for (w, name) in [(0, "uL"), (1, "uR")] {
            let pts = log
                .records
                .iter()
                .map(|r| {
                    (
                        r.t,
                        if w == 0 {
                            r.command.u.left
                        } else {
                            r.command.u.right
                        },
                    )
                })
                .collect();
            out.push((format!("robot {} {name}", i + 1), pts));
        }
    }
    out
}

/// Every tick's gamma of eq. (18), per robot.
fn gamma_series(logs: &[SimLog]) -> Vec<(String, Vec<(f64, f64)>)> {
    logs.iter()
        .enumerate()
        .map(|(i, log)| {
            let pts = log.records.iter().map(|r| (r.t, r.command.gamma)).collect();
            (format!("robot {} gamma", i + 1), pts)
        })
        .collect()
}

/// Writes every figure into `dir`; the files written, in order.
pub fn write_all(
    dir: &FsPath,
    set20: &ReachableSet,
    um20: &Run,
    um10: &Run,
) -> Result<Vec<PathBuf>, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let mut written = vec![];
    // Fig. 2: the rhombus at heading 0.3 rad with the three bounds.
    let beta = 0.3;
    let circle = |r: f64| {
        (0..=360)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 360.0;
                (r * a.cos(), r * a.sin())
            })
            .collect::<Vec<_>>()
    };
    let rhombus = (0..=3600)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 3600.0;
            let v = set20.max_speed(beta, a);
            (v * a.cos(), v * a.sin())
        })
        .collect();
    write(
        &mut written,
        &dir.join("fig2_reachable_set.svg"),
        with(
            Panel::new(
                "Reachable CoM velocities, Um = 20, heading 0.3 rad",
                "vx (m/s)",
                "vy (m/s)",
            ),
            [
                ("exact set (rhombus)".into(), rhombus),
                (
                    "Theorem I bound".into(),
                    circle(set20.bound(SpeedBound::TheoremI)),
                ),
                (
                    "Theorem II bound".into(),
                    circle(set20.bound(SpeedBound::TheoremII)),
                ),
                (
                    "tight disc".into(),
                    circle(set20.bound(SpeedBound::TightDisc)),
                ),
            ],
        )
        .equal_axes(),
    )?;
    // Fig. 4: the rod every 2 s, and its centre.
    let (a, b) = (&um20.logs[0].records, &um20.logs[1].records);
    let n = a.len().min(b.len());
    let mut rod = vec![(
        "rod centre".to_string(),
        (0..n)
            .step_by(DECIMATE)
            .map(|k| {
                let c = 0.5 * (a[k].pose.position() + b[k].pose.position());
                (c.x, c.y)
            })
            .collect::<Vec<_>>(),
    )];
    for k in (0..n).step_by(2000) {
        rod.push((
            format!("rod at t = {:.0} s", a[k].t),
            vec![(a[k].pose.x, a[k].pose.y), (b[k].pose.x, b[k].pose.y)],
        ));
    }
    // Only the first few rod positions get a legend entry; the rest share the colour cycle.
    write(
        &mut written,
        &dir.join("fig4_rod.svg"),
        with(
            Panel::new("Rod during load carrying (Um = 20)", "X (m)", "Y (m)"),
            rod,
        )
        .equal_axes(),
    )?;
    // Fig. 5: robot trajectories.
    let traj = |run: &Run, tag: &str| -> Vec<(String, Vec<(f64, f64)>)> {
        run.logs
            .iter()
            .enumerate()
            .map(|(i, l)| {
                (
                    format!("robot {} {tag}", i + 1),
                    l.records
                        .iter()
                        .step_by(DECIMATE)
                        .map(|r| (r.pose.x, r.pose.y))
                        .collect(),
                )
            })
            .collect()
    };
    write(
        &mut written,
        &dir.join("fig5_robots.svg"),
        with(
            Panel::new("Robot trajectories (Um = 20)", "X (m)", "Y (m)"),
            traj(um20, ""),
        )
        .equal_axes(),
    )?;
    // Figs. 6 and 7: wheel speeds with the limits.
    write(
        &mut written,
        &dir.join("fig6_wheel_speeds_um20.svg"),
        with(
            Panel::new("Wheel speeds, Um = 20", "t (s)", "u (rad/s)"),
            wheel_series(&um20.logs),
        )
        .limit(20.0)
        .limit(-20.0),
    )?;
    write_panels(
        &mut written,
        &dir.join("fig7_wheel_speeds_um10.svg"),
        &[
            with(
                Panel::new(
                    "Wheel speeds, Um = 10 (gamma of eq. 18 acting)",
                    "t (s)",
                    "u (rad/s)",
                ),
                wheel_series(&um10.logs),
            )
            .limit(10.0)
            .limit(-10.0),
            with(
                Panel::new("Online speed scaling gamma (eq. 18)", "t (s)", "gamma"),
                gamma_series(&um10.logs),
            )
            .limit(1.0),
        ],
    )?;
    // Fig. 8: the two limits compared.
    let mut both = traj(um20, "Um = 20");
    both.extend(traj(um10, "Um = 10"));
    write(
        &mut written,
        &dir.join("fig8_limits_compared.svg"),
        with(
            Panel::new("Trajectories at Um = 20 and Um = 10", "X (m)", "Y (m)"),
            both,
        )
        .equal_axes(),
    )?;
    let xt = |run: &Run, tag: &str| {
        (
            format!("robot 2 X(t), {tag}"),
            run.logs[1]
                .records
                .iter()
                .step_by(DECIMATE)
                .map(|r| (r.t, r.pose.x))
                .collect::<Vec<_>>(),
        )
    };
    write(
        &mut written,
        &dir.join("fig8_x_of_t.svg"),
        with(
            Panel::new("Robot 2: X against time at both limits", "t (s)", "X (m)"),
            [xt(um20, "Um = 20"), xt(um10, "Um = 10")],
        ),
    )?;
    Ok(written)
}
