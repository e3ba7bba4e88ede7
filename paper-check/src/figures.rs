//! SVG figures in the spirit of the paper's Figs. 2 and 4-8.

use std::path::Path as FsPath;

use diffdrive_refine::{ReachableSet, SimLog, SpeedBound};
use plotters::prelude::*;

use crate::scenario::Run;

type Res = Result<(), Box<dyn std::error::Error>>;

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
/// Every how many ticks a point is plotted (the logs run at 1 kHz).
const DECIMATE: usize = 10;

fn bounds(
    points: impl Iterator<Item = (f64, f64)>,
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let px = 0.05 * (x1 - x0).max(1e-9);
    let py = 0.05 * (y1 - y0).max(1e-9);
    (x0 - px..x1 + px, y0 - py..y1 + py)
}

/// A chart of named (x, y) series; `hlines` are drawn dashed-grey (limits).
fn chart(
    file: &FsPath,
    title: &str,
    xl: &str,
    yl: &str,
    series: &[(String, Vec<(f64, f64)>)],
    hlines: &[f64],
    equal: bool,
) -> Res {
    let root = SVGBackend::new(file, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (mut xr, mut yr) = bounds(series.iter().flat_map(|s| s.1.iter().copied()));
    for &h in hlines {
        let pad = 0.05 * (yr.end - yr.start);
        yr = yr.start.min(h - pad)..yr.end.max(h + pad);
    }
    if equal {
        // Same scale on both axes, so circles look like circles.
        let (w, h) = (xr.end - xr.start, yr.end - yr.start);
        let k = (w / 800.0).max(h / 520.0);
        let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
        xr = cx - 400.0 * k..cx + 400.0 * k;
        yr = cy - 260.0 * k..cy + 260.0 * k;
    }
    let mut ch = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.clone(), yr)?;
    ch.configure_mesh().x_desc(xl).y_desc(yl).draw()?;
    for &h in hlines {
        ch.draw_series(LineSeries::new(
            vec![(xr.start, h), (xr.end, h)],
            ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2),
        ))?;
    }
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let drawn = ch.draw_series(LineSeries::new(
            pts.iter().copied(),
            ShapeStyle::from(&c).stroke_width(1),
        ))?;
        // Unnamed series (the repeated rod positions) stay out of the legend.
        if !name.is_empty() {
            drawn
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
    }
    ch.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

fn wheel_series(logs: &[SimLog]) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut out = vec![];
    for (i, log) in logs.iter().enumerate() {
        for (w, name) in [(0, "uL"), (1, "uR")] {
            let pts = log
                .records
                .iter()
                .step_by(DECIMATE)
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

pub fn write_all(dir: &FsPath, set20: &ReachableSet, um20: &Run, um10: &Run) -> Res {
    std::fs::create_dir_all(dir)?;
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
    chart(
        &dir.join("fig2_reachable_set.svg"),
        "Reachable CoM velocities, Um = 20, heading 0.3 rad",
        "vx (m/s)",
        "vy (m/s)",
        &[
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
        &[],
        true,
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
    chart(
        &dir.join("fig4_rod.svg"),
        "Rod during load carrying (Um = 20)",
        "X (m)",
        "Y (m)",
        &rod,
        &[],
        true,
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
    chart(
        &dir.join("fig5_robots.svg"),
        "Robot trajectories (Um = 20)",
        "X (m)",
        "Y (m)",
        &traj(um20, ""),
        &[],
        true,
    )?;
    // Figs. 6 and 7: wheel speeds with the limits.
    chart(
        &dir.join("fig6_wheel_speeds_um20.svg"),
        "Wheel speeds, Um = 20",
        "t (s)",
        "u (rad/s)",
        &wheel_series(&um20.logs),
        &[20.0, -20.0],
        false,
    )?;
    chart(
        &dir.join("fig7_wheel_speeds_um10.svg"),
        "Wheel speeds, Um = 10 (gamma of eq. 18 acting)",
        "t (s)",
        "u (rad/s)",
        &wheel_series(&um10.logs),
        &[10.0, -10.0],
        false,
    )?;
    // Fig. 8: the two limits compared.
    let mut both = traj(um20, "Um = 20");
    both.extend(traj(um10, "Um = 10"));
    chart(
        &dir.join("fig8_limits_compared.svg"),
        "Trajectories at Um = 20 and Um = 10",
        "X (m)",
        "Y (m)",
        &both,
        &[],
        true,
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
    chart(
        &dir.join("fig8_x_of_t.svg"),
        "Robot 2: X against time at both limits",
        "t (s)",
        "X (m)",
        &[xt(um20, "Um = 20"), xt(um10, "Um = 10")],
        &[],
        false,
    )?;
    Ok(())
}
