//! The interpolating cubic spline through points.
//!
//! Natural cubic splines $x(u)$, $y(u)$ in the cumulative chord length $u$ (zero second
//! derivative at both ends), then re-parameterised by arc length. Through collinear points
//! the spline is exactly the straight line.
//!
//! A closed track ([`Spline::closed`]) is the periodic cubic spline instead: the moments
//! $M_i$ (second derivatives at the knots) solve the cyclic system
//! $h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (\Delta_i - \Delta_{i-1})$ with
//! indices modulo the number of points and $\Delta_i = (f_{i+1} - f_i) / h_i$, so position,
//! tangent and curvature are continuous where the track closes. Laps repeat the pieces.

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

/// Second derivatives of the periodic cubic spline through (u_i, f_i), i = 0..=m, where
/// point m closes the track onto point 0 (f_m = f_0); the result has m entries. The cyclic
/// tridiagonal system is solved as a tridiagonal one plus a rank-one correction
/// (Sherman-Morrison): O(m).
fn periodic_moments(u: &[f64], f: &[f64]) -> Vec<f64> {
    let m = u.len() - 1;
    let h = |i: usize| u[(i % m) + 1] - u[i % m];
    let delta = |i: usize| (f[(i % m) + 1] - f[i % m]) / h(i);
    // Row i: a_i M_{i-1} + b_i M_i + c_i M_{i+1} = r_i, cyclic; a_i = h_{i-1}, c_i = h_i.
    let a: Vec<f64> = (0..m).map(|i| h(i + m - 1)).collect();
    let c: Vec<f64> = (0..m).map(h).collect();
    let mut b: Vec<f64> = (0..m).map(|i| 2.0 * (a[i] + c[i])).collect();
    let r: Vec<f64> = (0..m)
        .map(|i| 6.0 * (delta(i) - delta(i + m - 1)))
        .collect();
    // A = T + w v^T with w = (gamma, 0, .., 0, c_{m-1}), v = (1, 0, .., 0, a_0 / gamma): T has
    // b_0 - gamma and b_{m-1} - a_0 c_{m-1} / gamma on its diagonal ends (gamma = -b_0 keeps it
    // diagonally dominant as A is).
    let gamma = -b[0];
    b[0] -= gamma;
    b[m - 1] -= a[0] * c[m - 1] / gamma;
    let solve = |rhs: &[f64]| -> Vec<f64> {
        // Thomas on T (sub-diagonal a_1.., super-diagonal ..c_{m-2}).
        let mut cp = vec![0.0; m];
        let mut dp = vec![0.0; m];
        cp[0] = c[0] / b[0];
        dp[0] = rhs[0] / b[0];
        for i in 1..m {
            let den = b[i] - a[i] * cp[i - 1];
            cp[i] = c[i] / den;
            dp[i] = (rhs[i] - a[i] * dp[i - 1]) / den;
        }
        let mut x = vec![0.0; m];
        x[m - 1] = dp[m - 1];
        for i in (0..m - 1).rev() {
            x[i] = dp[i] - cp[i] * x[i + 1];
        }
        x
    };
    let y = solve(&r);
    let mut w = vec![0.0; m];
    w[0] = gamma;
    w[m - 1] = c[m - 1];
    let z = solve(&w);
    let vy = y[0] + a[0] / gamma * y[m - 1];
    let vz = z[0] + a[0] / gamma * z[m - 1];
    let k = vy / (1.0 + vz);
    y.iter().zip(&z).map(|(y, z)| y - k * z).collect()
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

    /// The closed track through `points` (at least three, consecutive points distinct, the
    /// last one not repeating the first: the track closes from it back to the first), run
    /// `laps` times: the periodic cubic spline, whose position, tangent and curvature are
    /// continuous where the track closes and between laps. Its length is `laps` times the
    /// lap's; arc length 0 is at the first point.
    ///
    /// # Errors
    /// As [`Spline::new`], [`Error::TooFewPoints`] below three points, and
    /// [`Error::OutOfRange`] for `laps` of 0 (field `laps`).
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::path::{Path, Spline};
    /// let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    /// let one = Spline::closed(&square, 1)?;
    /// let two = Spline::closed(&square, 2)?;
    /// assert!((two.length() - 2.0 * one.length()).abs() < 1e-9);
    /// assert!((one.point(one.length()) - one.point(0.0)).norm() < 1e-9);
    /// # Ok::<(), diffdrive_refine::Error>(())
    /// ```
    pub fn closed(points: &[[f64; 2]], laps: usize) -> Result<Self> {
        if points.len() < 3 {
            return Err(Error::TooFewPoints {
                field: "points",
                required: 3,
                got: points.len(),
            });
        }
        if laps == 0 {
            return Err(Error::OutOfRange {
                field: "laps",
                value: 0.0,
                range: "{1, 2, ...}",
                note: "",
            });
        }
        for p in points {
            finite("points.x", p[0])?;
            finite("points.y", p[1])?;
        }
        let m = points.len();
        // One lap's knots, the closing chord last (from point m - 1 back to point 0).
        let mut u = Vec::with_capacity(m + 1);
        u.push(0.0);
        for i in 0..m {
            let (a, b) = (points[i], points[(i + 1) % m]);
            let Some(next) = chord_parameter(u[i], a, b).filter(|n| n.is_finite()) else {
                return Err(Error::RepeatedPoint {
                    field: "points",
                    index: i,
                    x: a[0],
                    y: a[1],
                });
            };
            u.push(next);
        }
        let x: Vec<f64> = (0..=m).map(|i| points[i % m][0]).collect();
        let y: Vec<f64> = (0..=m).map(|i| points[i % m][1]).collect();
        let (mx, my) = (periodic_moments(&u, &x), periodic_moments(&u, &y));
        let period = u[m];
        // `laps` copies of the lap's knots and moments, shifted by whole laps.
        let all_u: Vec<f64> = (0..laps * m)
            .map(|k| (k / m) as f64 * period + u[k % m])
            .chain(std::iter::once(laps as f64 * period))
            .collect();
        let tile = |f: &[f64]| -> Vec<f64> { (0..=laps * m).map(|k| f[k % m]).collect() };
        let cubic = Cubic {
            last: AtomicUsize::new(0),
            cx: power_form(&all_u, &tile(&x[..m]), &tile(&mx)),
            cy: power_form(&all_u, &tile(&y[..m]), &tile(&my)),
            u: all_u,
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

    /// The periodic moments solve the cyclic system: against a dense LU solve (nalgebra) of
    /// the same equations on an irregular closed polygon.
    #[test]
    fn the_periodic_moments_solve_the_cyclic_system() {
        let pts: [[f64; 2]; 6] = [
            [0.0, 0.0],
            [2.0, 0.1],
            [3.5, 1.0],
            [3.0, 2.5],
            [1.0, 3.0],
            [-0.5, 1.5],
        ];
        let m = pts.len();
        let mut u = vec![0.0];
        for i in 0..m {
            let (a, b) = (pts[i], pts[(i + 1) % m]);
            u.push(u[i] + (b[0] - a[0]).hypot(b[1] - a[1]));
        }
        let f: Vec<f64> = (0..=m).map(|i| pts[i % m][1]).collect();
        let got = periodic_moments(&u, &f);
        let h = |i: usize| u[i + 1] - u[i];
        let mut a = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut r = nalgebra::DVector::<f64>::zeros(m);
        for i in 0..m {
            let p = (i + m - 1) % m;
            a[(i, p)] += h(p);
            a[(i, i)] += 2.0 * (h(p) + h(i));
            a[(i, (i + 1) % m)] += h(i);
            r[i] = 6.0 * ((f[i + 1] - f[i]) / h(i) - (f[p + 1] - f[p]) / h(p));
        }
        let want = a.lu().solve(&r).expect("the cyclic system is regular");
        for i in 0..m {
            assert!(
                (got[i] - want[i]).abs() < 1e-12 * (1.0 + want[i].abs()),
                "{i}"
            );
        }
    }

    /// Where a closed track meets itself (and between laps) position, tangent and curvature
    /// are continuous: the two sides of the seam agree to 1e-9 of their scale.
    #[test]
    fn a_closed_track_is_curvature_continuous_at_the_seam() {
        let pts: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 40.0;
                [30.0 * a.cos() + 2.0 * (3.0 * a).sin(), 12.0 * a.sin()]
            })
            .collect();
        let track = Spline::closed(&pts, 2).expect("a closed track");
        let lap = track.length() / 2.0;
        let kappa_scale = (0..1000)
            .map(|i| track.curvature(lap * i as f64 / 1000.0).abs())
            .fold(0.0, f64::max);
        let d = 1e-7 * lap;
        for seam in [lap, 2.0 * lap] {
            let (before, after) = (seam - d, if seam < 2.0 * lap { seam + d } else { d });
            let gap = (track.point(before) - track.point(after)).norm();
            assert!(gap < 2.1 * d, "position at {seam}: {gap}");
            let turn = track.tangent(before).angle(&track.tangent(after));
            assert!(turn < kappa_scale * 2.1 * d, "tangent at {seam}: {turn}");
            let jump = (track.curvature(before) - track.curvature(after)).abs();
            // A kink or a curvature step would be of the order of the scale itself.
            assert!(jump < 1e-4 * kappa_scale, "curvature at {seam}: {jump}");
        }
        // At the knot itself, from either piece, the curvature agrees to 1e-9 of its scale.
        let c = track.inner.curve();
        let m = pts.len();
        for k in [m, 2 * m, 1] {
            let h = c.u[k] - c.u[k - 1];
            for (l, r) in [
                (&c.cx[k - 1], &c.cx[k % c.cx.len()]),
                (&c.cy[k - 1], &c.cy[k % c.cy.len()]),
            ] {
                let (p_l, d1_l, d2_l) = horner(l, h);
                let (p_r, d1_r, d2_r) = horner(r, 0.0);
                assert!((p_l - p_r).abs() < 1e-9 * lap, "position at knot {k}");
                assert!((d1_l - d1_r).abs() < 1e-9, "tangent at knot {k}");
                assert!(
                    (d2_l - d2_r).abs() < 1e-9 * kappa_scale,
                    "curvature at knot {k}"
                );
            }
        }
        assert!((track.point(0.0) - nalgebra::Vector2::new(pts[0][0], pts[0][1])).norm() < 1e-12);
    }
}
