//! The discretised refinement problem: per node, the wheel path and the speed bound.

use super::settings::ROUNDING_EXCESS;
use super::timing::RefinedTiming;
use crate::geometry::{GeometrySample, WheelPath};

/// One grid node: where it is, and the rows of its wheel constraints.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stage<const R: usize = NODE_ROWS> {
    pub sigma: f64,
    /// Path arc length of the projection (for error messages and schedules).
    pub s: f64,
    /// $\bar b = (U_m / \max_k |q^\prime_k|)^2$.
    pub b_max: f64,
    /// Row coefficients $a_k$ of $|a_k u + c_k x| \le A$: per wheel and commanded direction,
    /// at the node itself and, for a segment's stage, at its middle and its end.
    pub a: [f64; R],
    /// Row coefficients $c_k$.
    pub c: [f64; R],
    pub rows: usize,
    /// Factor on the acceleration limit of this stage (below 1 where `strict` tightened it).
    pub accel_scale: f64,
}

/// Squared boundary speeds $(b_0, b_N)$ where fixed.
pub(crate) type Ends = (Option<f64>, Option<f64>);

/// Rows of a node stage of one robot: 2 wheels x 2 directions x 3 points of the segment.
pub(crate) const NODE_ROWS: usize = 12;

/// Rows of a shared-warp stage: the same for up to six robots.
pub(crate) const SHARED_ROWS: usize = 6 * NODE_ROWS;

/// A dense sample: only its own rows (2 wheels x 2 directions), so that ten per segment stay
/// small in memory.
pub(crate) type Point = Stage<4>;

impl<const R: usize> Stage<R> {
    /// The rows at a sample (its wheel path `wp`), with the speed bound for a unit limit
    /// ($U_m = 1$): solvers scale it by $U_m^2$. The wheel-speed rows and the bound are scaled
    /// by `factor`, the sampled controller's [`ClosedLoopGeometry::tick_inflation`] (1: the
    /// curve's own rows).
    pub(crate) fn at(sample: &GeometrySample, wp: &WheelPath, factor: f64) -> Self {
        let mut st = Stage {
            sigma: sample.sigma,
            s: sample.s,
            b_max: 0.0,
            a: [0.0; R],
            c: [0.0; R],
            rows: 0,
            accel_scale: 1.0,
        };
        for k in 0..wp.count {
            for (a, c) in [
                (wp.first[k].left, wp.second[k].left),
                (wp.first[k].right, wp.second[k].right),
            ] {
                st.a[st.rows] = a * factor;
                st.c[st.rows] = c;
                st.rows += 1;
            }
        }
        let rate = wp.max_rate() * factor;
        st.b_max = 1.0 / (rate * rate);
        st
    }

    /// Adds the rows of `other`, a point at fraction `f` of a segment of length `delta`
    /// from this stage: there $b = x + 2\Delta f u$, so $a u + c b = (a + 2\Delta f c) u + c x$.
    pub(crate) fn add_segment_point<const Q: usize>(
        &mut self,
        other: &Stage<Q>,
        f: f64,
        delta: f64,
    ) {
        // Callers size R for every row they add (NODE_ROWS, SHARED_ROWS).
        debug_assert!(self.rows + other.rows <= R);
        for k in 0..other.rows {
            if self.rows < R {
                self.a[self.rows] = other.a[k] + 2.0 * delta * f * other.c[k];
                self.c[self.rows] = other.c[k];
                self.rows += 1;
            }
        }
    }

    /// Largest wheel speed and wheel acceleration at squared speed `b` and path
    /// acceleration `acc`.
    fn wheel_extremes(&self, b: f64, acc: f64) -> (f64, f64) {
        let v = b.max(0.0).sqrt();
        let mut speed: f64 = 0.0;
        let mut accel: f64 = 0.0;
        // Called on points, whose rows are all their own (a node stage also holds its
        // segment's).
        for k in 0..self.rows {
            speed = speed.max((self.a[k] * v).abs());
            accel = accel.max((self.a[k] * acc + self.c[k] * b).abs());
        }
        (speed, accel)
    }

    /// The node stage of a dense sample: its own rows, room for the segment's.
    pub(crate) fn widen<const Q: usize>(&self) -> Stage<Q> {
        let mut st = Stage {
            sigma: self.sigma,
            s: self.s,
            b_max: self.b_max,
            a: [0.0; Q],
            c: [0.0; Q],
            rows: self.rows,
            accel_scale: self.accel_scale,
        };
        st.a[..self.rows].copy_from_slice(&self.a[..self.rows]);
        st.c[..self.rows].copy_from_slice(&self.c[..self.rows]);
        st
    }

    /// The largest admissible speed $\sqrt{\bar b}$.
    pub(crate) fn v_max(&self) -> f64 {
        self.b_max.sqrt()
    }
}

/// Largest wheel speed and wheel acceleration of `law` over `points` of its segment `i`:
/// what the report and `strict` measure on the dense resampling.
pub(crate) fn segment_extremes<'a, const R: usize>(
    law: &RefinedTiming,
    i: usize,
    points: impl IntoIterator<Item = &'a Stage<R>>,
) -> (f64, f64) {
    let (b, a) = law.segment_law(i);
    points.into_iter().fold((0.0f64, 0.0f64), |e, st| {
        let (u, du) = st.wheel_extremes(b(st.sigma), a);
        (e.0.max(u), e.1.max(du))
    })
}

/// `strict`'s tightening: shrinks the acceleration scale of every segment where the dense
/// resampling exceeds `limit` by more than rounding ([`ROUNDING_EXCESS`]), or where a
/// neighbouring segment does, by twice the relative excess (and a hair more); whether any
/// changed.
///
/// Why neighbours and twice: a segment's peak between its rows does not scale with its
/// limit (the $q^{\prime\prime}\dot\sigma^2$ part of the wheel acceleration does not change), so the
/// ratio alone leaves part of the excess; and slowing a segment's nodes changes its
/// neighbours' accelerations, which then exceed; tightened by the ratio alone, each segment
/// on its own, `strict` needs more solves.
pub(crate) fn tighten<'a>(
    scales: impl IntoIterator<Item = &'a mut f64>,
    peaks: &[f64],
    limit: f64,
) -> bool {
    let mut changed = false;
    for (i, scale) in scales.into_iter().enumerate().take(peaks.len()) {
        let near = &peaks[i.saturating_sub(1)..(i + 2).min(peaks.len())];
        let excess = near.iter().fold(0.0f64, |m, &p| m.max(p)) / limit - 1.0;
        if excess > ROUNDING_EXCESS {
            *scale /= (1.0 + 2.0 * excess) * (1.0 + 1e-6);
            changed = true;
        }
    }
    changed
}

/// The squared speeds fixed in advance: the given ends, and a stop where the bound is zero
/// (a corner). Solvers make them equalities: as bounds that they meet with equality they
/// would leave an interior-point method no interior.
pub(crate) fn fixed_speeds<const R: usize>(
    stages: &[Stage<R>],
    (start, end): Ends,
) -> Vec<Option<f64>> {
    let n = stages.len() - 1;
    (0..=n)
        .map(|i| match i {
            _ if stages[i].b_max <= 0.0 => Some(0.0),
            0 if start.is_some() => start,
            _ if i == n => end,
            _ => None,
        })
        .collect()
}

/// The largest finite speed bound (1 when there is none): solvers work in $b$ divided by it,
/// so that the squared speeds are of order one whatever the units of the parameter.
pub(crate) fn speed_scale<const R: usize>(stages: &[Stage<R>]) -> f64 {
    let scale = stages
        .iter()
        .map(|st| st.b_max)
        .filter(|b| b.is_finite())
        .fold(0.0, f64::max);
    if scale > 0.0 {
        scale
    } else {
        1.0
    }
}

/// A law and its dense extremes per segment (largest wheel speed, largest acceleration), with
/// the solves `strict` ran for it.
pub(crate) struct Measured<L> {
    pub law: L,
    pub extremes: Vec<(f64, f64)>,
    pub rounds: usize,
}

impl<L> Measured<L> {
    /// The largest wheel speed and acceleration over all segments.
    pub fn peaks(&self) -> (f64, f64) {
        self.extremes
            .iter()
            .fold((0.0, 0.0), |(u, a), e| (f64::max(u, e.0), f64::max(a, e.1)))
    }
}

/// `strict`'s loop, for one robot and for a shared warp alike: solve with the acceleration
/// scales per segment, measure the dense resampling, and while `strict` is on and some
/// segment exceeds `accel_limit` by more than rounding, [`tighten`] and solve again, at most
/// `max_rounds` solves. The caller judges what is left (an error under `strict`, else a
/// warning): a speed excess alone, or one at the round limit.
pub(crate) fn until_within<L>(
    strict: bool,
    accel_limit: Option<f64>,
    max_rounds: usize,
    scales: &mut [f64],
    mut solve: impl FnMut(&[f64]) -> crate::error::Result<(L, Vec<(f64, f64)>)>,
) -> crate::error::Result<Measured<L>> {
    let mut rounds = 0;
    loop {
        rounds += 1;
        let (law, extremes) = solve(scales)?;
        if strict && rounds < max_rounds {
            let peaks: Vec<f64> = extremes.iter().map(|e| e.1).collect();
            if accel_limit.is_some_and(|a| tighten(scales.iter_mut(), &peaks, a)) {
                continue;
            }
        }
        return Ok(Measured {
            law,
            extremes,
            rounds,
        });
    }
}

/// An interior point's squared speeds `b` with the bounds it meets only to the solver's
/// tolerance restored exactly: 0 <= b <= b_max, and the fixed ends (a law that should end at
/// rest does).
pub(crate) fn restore<const R: usize>(
    b: impl Iterator<Item = f64>,
    stages: &[Stage<R>],
    (start, end): Ends,
) -> Vec<f64> {
    let mut b: Vec<f64> = b
        .zip(stages)
        .map(|(x, st)| x.clamp(0.0, st.b_max))
        .collect();
    let n = b.len() - 1;
    if let Some(b0) = start {
        b[0] = b0;
    }
    if let Some(bn) = end {
        b[n] = bn;
    }
    b
}

/// Largest violation of a row or a bound of `stages` by the squared speeds `x` under the
/// acceleration limit `accel`, relative to the limit (tests of the solvers).
#[cfg(test)]
pub(crate) fn violation<const R: usize>(
    x: &[f64],
    stages: &[Stage<R>],
    sigma: &[f64],
    accel: f64,
) -> f64 {
    let mut worst = 0.0f64;
    for (k, st) in stages.iter().enumerate() {
        worst = worst.max(-x[k]).max(x[k] / st.b_max - 1.0);
        if k + 1 < stages.len() {
            let u = (x[k + 1] - x[k]) / (2.0 * (sigma[k + 1] - sigma[k]));
            for r in 0..st.rows {
                worst = worst.max((st.a[r] * u + st.c[r] * x[k]).abs() / accel - 1.0);
            }
        }
    }
    worst
}
