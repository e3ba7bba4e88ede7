//! Line charts as SVG text (feature `cli`): the figures of the command-line tool, paper-check
//! and the examples, drawn one way.
//!
//! # Examples
//! ```
//! use diffdrive_refine::front::plot::{svg, Panel};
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
    ) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: &dyn std::fmt::Display| PlotError(e.to_string());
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
        // About one column per pixel of the plotting area (the label area and margins off).
        let columns = (size.0 as usize).saturating_sub(90).max(1);
        for (i, (name, pts)) in self.series.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let pts = envelope(pts, xr.clone(), columns);
            let drawn = ch
                .draw_series(LineSeries::new(pts, c.stroke_width(1)))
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

/// A signal against a non-decreasing x with more points than `columns` (a pixel column
/// each) reduced to its envelope: per column its smallest and largest value, in the order
/// they came, so that a chattering signal draws as the band it fills rather than as whichever
/// side a stride happens to land on. Other series (a trajectory in the plane) as they are.
fn envelope(points: &[(f64, f64)], x: Range<f64>, columns: usize) -> Vec<(f64, f64)> {
    let monotone = points.windows(2).all(|w| w[0].0 <= w[1].0);
    if !monotone || points.len() <= 2 * columns || !(x.end > x.start) {
        return points.to_vec();
    }
    let column = |px: f64| ((px - x.start) / (x.end - x.start) * columns as f64).floor() as i64;
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut k = 0;
    while k < points.len() {
        let c = column(points[k].0);
        let (mut lo, mut hi) = (points[k], points[k]);
        let mut order = (k, k);
        let mut j = k + 1;
        while j < points.len() && column(points[j].0) == c {
            let p = points[j];
            if p.1 < lo.1 {
                (lo, order.0) = (p, j);
            }
            if p.1 > hi.1 {
                (hi, order.1) = (p, j);
            }
            j += 1;
        }
        if order.0 <= order.1 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
        k = j;
    }
    out
}

/// The extremes of a long signal in bounded memory, for a plot of a run whose length is not
/// known in advance: samples fall into buckets of consecutive samples, each keeping its
/// smallest and largest value; when `cap` buckets are full, neighbours merge and a bucket
/// takes twice the samples. Every sample's value stays inside its bucket's range, which is
/// what a pixel column of the plot shows ([`Panel`] draws each column's range).
///
/// # Examples
/// ```
/// use diffdrive_refine::front::plot::Envelope;
/// let mut e = Envelope::new(100);
/// for k in 0..100_000 {
///     // The sign law's chattering: a stride of any even step would see only +1.
///     e.push(k as f64, if k % 2 == 0 { 1.0 } else { -1.0 });
/// }
/// let pts = e.points();
/// assert!(pts.len() <= 200);
/// assert!(pts.iter().any(|p| p.1 == -1.0) && pts.iter().any(|p| p.1 == 1.0));
/// ```
#[derive(Debug, Clone)]
pub struct Envelope {
    cap: usize,
    /// Samples per bucket.
    width: usize,
    /// Samples in the last bucket.
    filled: usize,
    /// Per bucket, its smallest and largest sample (x, y), in the order they came.
    buckets: Vec<[(f64, f64); 2]>,
}

impl Envelope {
    /// At most `cap` buckets (rounded up to an even number, at least 2), so at most twice
    /// that many points.
    pub fn new(cap: usize) -> Self {
        Envelope {
            cap: (cap + cap % 2).max(2),
            width: 1,
            filled: 0,
            buckets: Vec::new(),
        }
    }

    /// Adds the next sample.
    pub fn push(&mut self, x: f64, y: f64) {
        if let Some(b) = self.buckets.last_mut() {
            if self.filled < self.width {
                *b = merge(*b, [(x, y), (x, y)]);
                self.filled += 1;
                return;
            }
        }
        if self.buckets.len() == self.cap {
            // `cap` is even: the merged buckets are all full at the doubled width.
            self.buckets = self
                .buckets
                .chunks_exact(2)
                .map(|c| merge(c[0], c[1]))
                .collect();
            self.width *= 2;
        }
        self.buckets.push([(x, y), (x, y)]);
        self.filled = 1;
    }

    /// Each bucket's two extremes, in the order they came.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.buckets
            .iter()
            .flat_map(|b| b.iter().copied())
            .collect()
    }
}

/// Two buckets' extremes as one (the earlier first): the smaller minimum and the larger
/// maximum, each with its x, ordered by x.
fn merge(a: [(f64, f64); 2], b: [(f64, f64); 2]) -> [(f64, f64); 2] {
    let all = [a[0], a[1], b[0], b[1]];
    let lo = all
        .iter()
        .copied()
        .fold(all[0], |m, p| if p.1 < m.1 { p } else { m });
    let hi = all
        .iter()
        .copied()
        .fold(all[0], |m, p| if p.1 > m.1 { p } else { m });
    if lo.0 <= hi.0 {
        [lo, hi]
    } else {
        [hi, lo]
    }
}

/// A drawing failure of the plotting backend, with its message (`Display`: `plot: ...`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

/// The panels stacked top to bottom in one SVG of `size` pixels.
///
/// # Errors
/// A drawing failure of the backend ([`PlotError`]).
pub fn svg(panels: &[Panel], size: (u32, u32)) -> Result<String, PlotError> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| PlotError(e.to_string()))?;
        let rows = panels.len().max(1) as u32;
        let each = (size.0, size.1 / rows);
        for (panel, area) in panels
            .iter()
            .zip(root.split_evenly((panels.len().max(1), 1)))
        {
            panel.draw(&area, each)?;
        }
        root.present().map_err(|e| PlotError(e.to_string()))?;
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chattering signal with a slow trend: per pixel column the envelope keeps exactly the
    /// smallest and largest sample (against a direct pass over each column), in at most two
    /// points per column; a curve in the plane is left as it is.
    #[test]
    fn the_envelope_keeps_each_columns_extremes() {
        let pts: Vec<(f64, f64)> = (0..100_003)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let chatter = if (k * 7919) % 3 == 0 { 0.5 } else { -0.5 };
                (t, t.sin() + chatter)
            })
            .collect();
        let x = 0.0..100.1;
        let columns = 910;
        let out = envelope(&pts, x.clone(), columns);
        assert!(out.len() <= 2 * columns, "{}", out.len());
        let col = |px: f64| ((px - x.start) / (x.end - x.start) * columns as f64).floor() as i64;
        for c in 0..columns as i64 {
            let direct = pts.iter().filter(|p| col(p.0) == c).map(|p| p.1);
            let kept = out.iter().filter(|p| col(p.0) == c).map(|p| p.1);
            let range = |v: &mut dyn Iterator<Item = f64>| {
                v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                    (a.min(y), b.max(y))
                })
            };
            assert_eq!(
                range(&mut direct.into_iter()),
                range(&mut kept.into_iter()),
                "column {c}"
            );
        }
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
        let circle: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (f64::from(k).cos(), f64::from(k).sin()))
            .collect();
        assert_eq!(envelope(&circle, -1.0..1.0, 10), circle);
    }

    /// Streamed through an `Envelope`, the buckets are the signal's consecutive runs of the
    /// smallest power-of-two width that fits the cap (`n <= cap * width`), and each keeps
    /// exactly its run's smallest and largest sample (against a direct pass over the runs).
    #[test]
    fn a_streamed_envelope_keeps_the_extremes_of_each_run() {
        for (n, cap) in [
            (1usize, 4usize),
            (7, 4),
            (4096, 64),
            (100_001, 100),
            (54_321, 7),
        ] {
            let y = |k: usize| ((k * 2_654_435_761) % 1000) as f64 / 1000.0 - 0.5 * (k % 2) as f64;
            let mut e = Envelope::new(cap);
            for k in 0..n {
                e.push(k as f64, y(k));
            }
            let cap = cap + cap % 2;
            let mut width = 1;
            while n > cap * width {
                width *= 2;
            }
            let pts = e.points();
            let runs: Vec<Vec<usize>> = (0..n)
                .collect::<Vec<_>>()
                .chunks(width)
                .map(<[usize]>::to_vec)
                .collect();
            assert_eq!(pts.len(), 2 * runs.len(), "{n} {cap}");
            for (run, kept) in runs.iter().zip(pts.chunks(2)) {
                let lo = run.iter().map(|&k| y(k)).fold(f64::INFINITY, f64::min);
                let hi = run.iter().map(|&k| y(k)).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(kept[0].1.min(kept[1].1), lo, "{n} {cap}");
                assert_eq!(kept[0].1.max(kept[1].1), hi, "{n} {cap}");
                assert!(kept[0].0 <= kept[1].0);
                assert!(run.contains(&(kept[0].0 as usize)) && run.contains(&(kept[1].0 as usize)));
            }
        }
    }
}
