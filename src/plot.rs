//! Line charts as SVG text (feature `cli`): the figures of the command-line tool, paper-check
//! and the examples, drawn one way.
//!
//! # Examples
//! ```
//! use diffdrive_refine::plot::{svg, Panel};
//! let panel = Panel::new("speed", "s (m)", "v (m/s)")
//!     .series("law", vec![(0.0, 0.0), (1.0, 0.3), (2.0, 0.0)])
//!     .limit(0.35);
//! let text = svg(&[panel], (600, 400)).expect("drawn");
//! assert!(text.starts_with("<svg") && text.contains("law"));
//! ```

use std::ops::Range;

use plotters::prelude::*;

/// Series colours, in order (the first is black: a reference such as the desired law).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// The colour of limit lines.
const GREY: RGBColor = RGBColor(120, 120, 120);

/// One chart: named series of (x, y) points, horizontal limit lines, labels.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    title: String,
    labels: (String, String),
    series: Vec<(String, Vec<(f64, f64)>)>,
    limits: Vec<f64>,
    equal_axes: bool,
}

impl Panel {
    /// An empty chart with its title and axis labels.
    pub fn new(title: impl Into<String>, x: impl Into<String>, y: impl Into<String>) -> Self {
        Panel {
            title: title.into(),
            labels: (x.into(), y.into()),
            ..Panel::default()
        }
    }

    /// Adds a series; an empty name keeps it out of the legend.
    pub fn series(mut self, name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.series.push((name.into(), points));
        self
    }

    /// Adds a horizontal line at `y` (a limit), drawn grey.
    pub fn limit(mut self, y: f64) -> Self {
        self.limits.push(y);
        self
    }

    /// The same scale on both axes (circles look round).
    pub fn equal_axes(mut self) -> Self {
        self.equal_axes = true;
        self
    }

    /// The axis ranges: every point and limit, padded; equal scales fitted to `size`.
    fn ranges(&self, size: (u32, u32)) -> (Range<f64>, Range<f64>) {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in self.series.iter().flat_map(|s| s.1.iter()) {
            if x.is_finite() && y.is_finite() {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
        for &y in &self.limits {
            (y0, y1) = (y0.min(y), y1.max(y));
        }
        if !(x0 <= x1 && y0 <= y1) {
            return (0.0..1.0, 0.0..1.0);
        }
        let (px, py) = (0.03 * (x1 - x0).max(1e-9), 0.05 * (y1 - y0).max(1e-9));
        let (mut xr, mut yr) = (x0 - px..x1 + px, y0 - py..y1 + py);
        if self.equal_axes {
            let (w, h) = (f64::from(size.0) - 100.0, f64::from(size.1) - 80.0);
            let k = ((xr.end - xr.start) / w).max((yr.end - yr.start) / h);
            let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
            xr = cx - 0.5 * w * k..cx + 0.5 * w * k;
            yr = cy - 0.5 * h * k..cy + 0.5 * h * k;
        }
        (xr, yr)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
        size: (u32, u32),
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: &dyn std::fmt::Display| format!("plot: {e}");
        let (xr, yr) = self.ranges(size);
        let mut ch = ChartBuilder::on(area)
            .caption(&self.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(|e| err(&e))?;
        ch.configure_mesh()
            .x_desc(&self.labels.0)
            .y_desc(&self.labels.1)
            .draw()
            .map_err(|e| err(&e))?;
        for &l in &self.limits {
            ch.draw_series(LineSeries::new(
                vec![(xr.start, l), (xr.end, l)],
                GREY.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
        }
        for (i, (name, pts)) in self.series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let drawn = ch
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1)))
                .map_err(|e| err(&e))?;
            if !name.is_empty() {
                drawn
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            }
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        Ok(())
    }
}

/// The panels stacked top to bottom in one SVG of `size` pixels.
///
/// # Errors
/// A drawing failure, as text (`plot: ...`).
pub fn svg(panels: &[Panel], size: (u32, u32)) -> Result<String, String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| format!("plot: {e}"))?;
        let rows = panels.len().max(1) as u32;
        let each = (size.0, size.1 / rows);
        for (panel, area) in panels
            .iter()
            .zip(root.split_evenly((panels.len().max(1), 1)))
        {
            panel.draw(&area, each)?;
        }
        root.present().map_err(|e| format!("plot: {e}"))?;
    }
    Ok(text)
}
