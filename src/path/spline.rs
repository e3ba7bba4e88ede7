//! The interpolating cubic spline through points.
//!
//! Natural cubic splines $x(u)$, $y(u)$ in the cumulative chord length $u$ (zero second
//! derivative at both ends), then re-parameterised by arc length. Through collinear points
//! the spline is exactly the straight line.

use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector2;

use super::curve::{ArcLength, Curve, CurvePoint};
use super::{Frame, Path, Projection};

use crate::error::{finite, Error, Result};

#[derive(Debug)]
struct Cubic {
    /// Knots in the chord-length parameter.
    u: Vec<f64>,
    /// Per piece, the power-form coefficients of x and y in $t = u - u_k$: evaluation
    /// (three per projection step) then needs no division.
    cx: Vec<[f64; 4]>,
    cy: Vec<[f64; 4]>,
    /// The piece of the last evaluation, tried first: evaluations come in runs on one piece
    /// (a quadrature's nodes, a Newton iteration, the next step of an integrator), where a
    /// binary search over a 1000-knot spline cost more than the cubic. Only a hint, so a
    /// relaxed atomic (the path is shared between threads).
    last: AtomicUsize,
}

impl Clone for Cubic {
    fn clone(&self) -> Self {
        Cubic {
            u: self.u.clone(),
            cx: self.cx.clone(),
            cy: self.cy.clone(),
            last: AtomicUsize::new(self.last.load(Ordering::Relaxed)),
        }
    }
}

/// Second derivatives of the natural cubic spline through (u_i, f_i), by the Thomas algorithm.
fn natural_moments(u: &[f64], f: &[f64]) -> Vec<f64> {
    let n = u.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Interior equations: h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = rhs_i.
    let mut diag = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for i in 1..n - 1 {
        let h0 = u[i] - u[i - 1];
        let h1 = u[i + 1] - u[i];
        diag[i] = 2.0 * (h0 + h1);
        rhs[i] = 6.0 * ((f[i + 1] - f[i]) / h1 - (f[i] - f[i - 1]) / h0);
    }
    for i in 2..n - 1 {
        let h0 = u[i] - u[i - 1];
        let w = h0 / diag[i - 1];
        diag[i] -= w * h0;
        rhs[i] -= w * rhs[i - 1];
    }
    for i in (1..n - 1).rev() {
        let h1 = u[i + 1] - u[i];
        m[i] = (rhs[i] - h1 * m[i + 1]) / diag[i];
    }
    m
}

/// The power-form coefficients of each piece of the spline through (u_i, f_i) with second
/// derivatives m_i: $f(u_k + t) = c_0 + c_1 t + c_2 t^2 + c_3 t^3$.
fn power_form(u: &[f64], f: &[f64], m: &[f64]) -> Vec<[f64; 4]> {
    (0..u.len() - 1)
        .map(|k| {
            let h = u[k + 1] - u[k];
            [
                f[k],
                (f[k + 1] - f[k]) / h - h * (2.0 * m[k] + m[k + 1]) / 6.0,
                0.5 * m[k],
                (m[k + 1] - m[k]) / (6.0 * h),
            ]
        })
        .collect()
}

/// First derivative of $c_0 + c_1 t + c_2 t^2 + c_3 t^3$.
fn slope(c: &[f64; 4], t: f64) -> f64 {
    c[1] + t * (2.0 * c[2] + t * 3.0 * c[3])
}

/// Value, first and second derivative of $c_0 + c_1 t + c_2 t^2 + c_3 t^3$.
fn horner(c: &[f64; 4], t: f64) -> (f64, f64, f64) {
    (
        c[0] + t * (c[1] + t * (c[2] + t * c[3])),
        slope(c, t),
        2.0 * c[2] + t * 6.0 * c[3],
    )
}

impl Cubic {
    /// The piece holding `v` and the offset from its start.
    fn piece(&self, v: f64) -> (usize, f64) {
        let last = self.u.len() - 2;
        let hint = self.last.load(Ordering::Relaxed).min(last);
        // The piece [u_k, u_{k+1}) holds v (the last piece also its end and beyond, the
        // first also what is before it), as the search below finds it.
        let holds = |k: usize| (k == 0 || self.u[k] <= v) && (k == last || v < self.u[k + 1]);
        let k = if holds(hint) {
            hint
        } else {
            let k = crate::intervals::interval(&self.u, |&b| b <= v);
            self.last.store(k, Ordering::Relaxed);
            k
        };
        (k, v - self.u[k])
    }
}

impl Curve for Cubic {
    fn domain(&self) -> (f64, f64) {
        (self.u[0], self.u[self.u.len() - 1])
    }

    fn eval(&self, v: f64) -> CurvePoint {
        let (k, t) = self.piece(v);
        let (x, dx, ddx) = horner(&self.cx[k], t);
        let (y, dy, ddy) = horner(&self.cy[k], t);
        CurvePoint {
            p: Vector2::new(x, y),
            d1: Vector2::new(dx, dy),
            d2: Vector2::new(ddx, ddy),
        }
    }

    fn speed(&self, v: f64) -> f64 {
        self.velocity(v).norm()
    }

    fn velocity(&self, v: f64) -> Vector2<f64> {
        let (k, t) = self.piece(v);
        Vector2::new(slope(&self.cx[k], t), slope(&self.cy[k], t))
    }

    fn breaks(&self) -> Vec<f64> {
        self.u.clone()
    }

    /// Where $\Vert c^\prime\Vert$ has a minimum below [`CUSP_SPEED`]: on each piece at its
    /// start, at the zeros of $\tfrac12 (\Vert c^\prime\Vert^2)^\prime = c^\prime\cdot
    /// c^{\prime\prime}$ (a cubic: bracketed on a sampling of the piece, then bisected), and at
    /// the spline's end.
    fn cusps(&self) -> Vec<f64> {
        const SAMPLES: usize = 16;
        let last = self.cx.len() - 1;
        let mut out = vec![];
        for k in 0..=last {
            let h = self.u[k + 1] - self.u[k];
            let (cx, cy) = (&self.cx[k], &self.cy[k]);
            let speed = |t: f64| slope(cx, t).hypot(slope(cy, t));
            // On [0, h] c' moves from c'(0) by at most (|2 c_2| + |3 c_3| h) h per axis: a
            // piece whose speed cannot come near zero needs no search (nearly all of them).
            let reach = |c: &[f64; 4]| (2.0 * c[2].abs() + 3.0 * c[3].abs() * h) * h;
            if speed(0.0) - reach(cx).hypot(reach(cy)) > CUSP_SPEED {
                continue;
            }
            let turn = |t: f64| {
                let (_, dx, ddx) = horner(cx, t);
                let (_, dy, ddy) = horner(cy, t);
                dx * ddx + dy * ddy
            };
            let mut candidates = vec![0.0];
            if k == last {
                candidates.push(h);
            }
            let mut a = 0.0;
            let mut fa = turn(a);
            for i in 1..=SAMPLES {
                let b = h * i as f64 / SAMPLES as f64;
                let fb = turn(b);
                if fa < 0.0 && fb >= 0.0 {
                    let (mut lo, mut hi) = (a, b);
                    for _ in 0..60 {
                        let m = 0.5 * (lo + hi);
                        if turn(m) < 0.0 {
                            lo = m;
                        } else {
                            hi = m;
                        }
                    }
                    candidates.push(0.5 * (lo + hi));
                }
                (a, fa) = (b, fb);
            }
            out.extend(
                candidates
                    .into_iter()
                    .filter(|&t| speed(t) < CUSP_SPEED)
                    .map(|t| self.u[k] + t),
            );
        }
        // A minimum at an interior knot is found from both of its pieces: kept once.
        out.dedup_by(|b, a| *b - *a <= 1e-9 * (1.0 + a.abs()));
        out
    }
}

/// The spline's speed $\Vert c^\prime(u)\Vert$ in its chord-length parameter (one on a
/// straight piece, at least one on average over any piece) below which it turns back on
/// itself: the tangent reverses over an arc length too short for any controller.
pub const CUSP_SPEED: f64 = 1e-6;

/// The natural cubic spline through `points`, parameterised by arc length.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{Path, Spline};
/// let s = Spline::new(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])?;
/// assert!(s.length() > 3.0 * 2f64.sqrt() - 1e-9);
/// assert!((s.point(0.0) - nalgebra::Vector2::new(0.0, 0.0)).norm() < 1e-12);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Spline {
    inner: ArcLength<Cubic>,
}

/// The chord parameter at `b` after `a`, which is at `u`: `None` where the chord does not
/// advance it (zero, or lost to rounding), a repeated point.
pub(crate) fn chord_parameter(u: f64, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let next = u + (b[0] - a[0]).hypot(b[1] - a[1]);
    (next > u).then_some(next)
}

impl Spline {
    /// The spline through `points` (at least two; consecutive points distinct).
    ///
    /// # Errors
    /// [`Error::TooFewPoints`], [`Error::NotFinite`] (naming the coordinate), and
    /// [`Error::RepeatedPoint`] for two equal consecutive points.
    pub fn new(points: &[[f64; 2]]) -> Result<Self> {
        if points.len() < 2 {
            return Err(Error::TooFewPoints {
                field: "points",
                required: 2,
                got: points.len(),
            });
        }
        for p in points {
            finite("points.x", p[0])?;
            finite("points.y", p[1])?;
        }
        let mut u = Vec::with_capacity(points.len());
        u.push(0.0);
        for (i, w) in points.windows(2).enumerate() {
            let Some(next) = chord_parameter(u[i], w[0], w[1]).filter(|n| n.is_finite()) else {
                return Err(Error::RepeatedPoint {
                    field: "points",
                    index: i,
                    x: w[0][0],
                    y: w[0][1],
                });
            };
            u.push(next);
        }
        let x: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let y: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let cubic = Cubic {
            last: AtomicUsize::new(0),
            cx: power_form(&u, &x, &natural_moments(&u, &x)),
            cy: power_form(&u, &y, &natural_moments(&u, &y)),
            u,
        };
        Ok(Spline {
            inner: ArcLength::new(cubic, "points")?,
        })
    }

    /// Arc length at each of the interpolated points.
    pub fn knot_arc_lengths(&self) -> Vec<f64> {
        self.inner
            .curve()
            .u
            .iter()
            .map(|&u| self.inner.s_of_u(u))
            .collect()
    }
}

impl Path for Spline {
    super::forward_path!(field inner);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parameter at an arc length is its exact inverse: the quadrature's arc length at
    /// it returns the length asked for to rounding, on a 1001-point path and a 4-point one,
    /// at panel ends, in between and at the ends.
    #[test]
    fn the_parameter_at_an_arc_length_inverts_the_arc_length() {
        let wavy: Vec<[f64; 2]> = (0..=1000)
            .map(|i| {
                let u = i as f64 / 1000.0;
                [12.0 * u, (3.0 * std::f64::consts::PI * u).sin()]
            })
            .collect();
        let few = [[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]];
        for pts in [&wavy[..], &few[..]] {
            let spline = Spline::new(pts).expect("distinct points");
            let len = spline.length();
            for k in 0..=20_011 {
                let s = len * k as f64 / 20_011.0;
                let back = spline.inner.s_of_u(spline.inner.u_of_s(s));
                assert!((back - s).abs() <= 4e-15 * len, "{s}: {back} ({len})");
            }
        }
    }
}
