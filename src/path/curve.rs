//! Curves given in another parameter, re-parameterised by numerically computed arc length.
//!
//! A regular curve $c(u)$, $u \in [u_0, u_1]$, has arc length
//! $s(u) = \int_{u_0}^{u} \Vert c^\prime(w)\Vert \thinspace dw$, computed once by adaptive Gauss-Legendre
//! quadrature into a table of panels; $u(s)$ is then found by Newton's method inside a panel
//! ($du/ds = 1/\Vert c^\prime\Vert $). Curvature is $\kappa = (c^\prime \times c^{\prime\prime})/\Vert c^\prime\Vert ^3$.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use nalgebra::Vector2;

use super::{Frame, Path, Projection};
use crate::error::{finite, Error, Result};

/// Position and first two derivatives of a curve at one parameter value.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CurvePoint {
    pub p: Vector2<f64>,
    pub d1: Vector2<f64>,
    pub d2: Vector2<f64>,
}

/// A curve in its own parameter; implemented by the spline and the closure-based curves.
pub(crate) trait Curve: Send + Sync + std::fmt::Debug {
    /// The parameter interval.
    fn domain(&self) -> (f64, f64);
    /// Position and derivatives at `u` (inside the domain).
    fn eval(&self, u: f64) -> CurvePoint;
    /// $\Vert c^\prime(u)\Vert $, the integrand of the arc length; curves with a cheaper first
    /// derivative than [`eval`](Curve::eval) override it (every projection integrates it).
    fn speed(&self, u: f64) -> f64 {
        self.eval(u).d1.norm()
    }
    /// $c^\prime(u)$; curves with a cheaper first derivative than [`eval`](Curve::eval)
    /// override it.
    fn velocity(&self, u: f64) -> Vector2<f64> {
        self.eval(u).d1
    }
    /// Parameter values where the curve is less smooth (spline knots); panels start there.
    fn breaks(&self) -> Vec<f64>;
    /// Parameter values where $c^\prime$ vanishes and the curve turns back on itself (see
    /// [`Path::cusps`](super::Path::cusps)); none by default.
    fn cusps(&self) -> Vec<f64> {
        Vec::new()
    }
}

// Gauss-Legendre nodes and weights on [-1, 1], 4 points (exact for degree 7). A low order
// with more panels makes every later arc-length evaluation (one per projection) cheap: the
// panels are refined until this rule meets the tolerance on each of them.
const GL_X: [f64; 2] = [0.339_981_043_584_856_3, 0.861_136_311_594_052_6];
const GL_W: [f64; 2] = [0.652_145_154_862_546_1, 0.347_854_845_137_453_9];

fn gauss<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64) -> f64 {
    let m = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let mut sum = 0.0;
    for (x, w) in GL_X.iter().zip(GL_W) {
        sum += w * (f(m - h * x) + f(m + h * x));
    }
    sum * h
}

/// A [`Curve`] with its arc-length table.
#[derive(Debug)]
pub(crate) struct ArcLength<C> {
    curve: C,
    /// The panel of the last arc-length lookup, tried first: lookups come in runs along the
    /// path (an integrator's steps, a projection's iterations), where the binary search over
    /// ten thousand panels cost a quarter of a closed loop's integration. Only a hint, so a
    /// relaxed atomic (the path is shared between threads).
    last: AtomicUsize,
    /// Panel boundaries in the curve parameter.
    u: Vec<f64>,
    /// Arc length at each panel boundary.
    s: Vec<f64>,
    /// Speed $\Vert c^\prime(u)\Vert$ at each panel boundary: the slopes $du/ds = 1/v$ of the
    /// inverse's Hermite guess.
    v: Vec<f64>,
}

impl<C: Clone> Clone for ArcLength<C> {
    fn clone(&self) -> Self {
        ArcLength {
            curve: self.curve.clone(),
            last: AtomicUsize::new(self.last.load(Ordering::Relaxed)),
            u: self.u.clone(),
            s: self.s.clone(),
            v: self.v.clone(),
        }
    }
}

impl<C: Curve> ArcLength<C> {
    /// Tabulates the arc length of `curve`. `field` names the input in errors.
    pub(crate) fn new(curve: C, field: &'static str) -> Result<Self> {
        let speed = |u: f64| curve.speed(u);
        let mut u = vec![];
        let mut s = vec![0.0];
        let mut budget = MAX_PANELS;
        let breaks = curve.breaks();
        for w in breaks.windows(2) {
            let (a, b) = (w[0], w[1]);
            // Start each break interval with a few panels so the error estimate sees its shape.
            let pieces = 8;
            for k in 0..pieces {
                let pa = a + (b - a) * k as f64 / pieces as f64;
                let pb = a + (b - a) * (k + 1) as f64 / pieces as f64;
                subdivide(
                    &speed,
                    pa,
                    pb,
                    gauss(&speed, pa, pb),
                    &mut budget,
                    &mut u,
                    &mut s,
                );
            }
        }
        u.push(breaks[breaks.len() - 1]);
        let total = s[s.len() - 1];
        if !total.is_finite() {
            return Err(Error::FunctionNotFinite {
                field,
                at: f64::NAN,
                value: total,
            });
        }
        if !(total > 0.0) {
            return Err(Error::ZeroLength { field });
        }
        let v = u.iter().map(|&x| curve.speed(x)).collect();
        Ok(ArcLength {
            curve,
            last: AtomicUsize::new(0),
            u,
            s,
            v,
        })
    }

    pub(crate) fn curve(&self) -> &C {
        &self.curve
    }

    /// Arc length at parameter `u`.
    pub(crate) fn s_of_u(&self, u: f64) -> f64 {
        self.s_of_u_near(u, panel(&self.u, u))
    }

    /// Arc length at parameter `u`, whose panel is `k` or found from there: a projection
    /// lands in or next to the panel of its hint, and the search would cost as much as the
    /// quadrature.
    fn s_of_u_near(&self, u: f64, k: usize) -> f64 {
        let inside = |k: usize| self.u[k] <= u && (u < self.u[k + 1] || k + 2 == self.u.len());
        let k = if inside(k) { k } else { panel(&self.u, u) };
        let speed = |w: f64| self.curve.speed(w);
        self.s[k] + gauss(&speed, self.u[k], u)
    }

    /// The panel holding arc length `s` (in the length).
    fn panel_of_s(&self, s: f64) -> usize {
        self.panel_near(&self.s, s)
    }

    /// The panel of `x` (panel boundaries: [`u`](Self::u) or [`s`](Self::s)) holding `v`:
    /// the last one or its neighbours when they hold it, as [`panel`] finds it.
    fn panel_near(&self, x: &[f64], v: f64) -> usize {
        let last = x.len() - 2;
        let holds = |k: usize| (k == 0 || x[k] <= v) && (k == last || v < x[k + 1]);
        let hint = self.last.load(Ordering::Relaxed).min(last);
        let k = if holds(hint) {
            hint
        } else if hint < last && holds(hint + 1) {
            hint + 1
        } else if hint > 0 && holds(hint - 1) {
            hint - 1
        } else {
            panel(x, v)
        };
        if k != hint {
            self.last.store(k, Ordering::Relaxed);
        }
        k
    }

    /// The panel of arc length `s` (clamped to the length) and a guess of the parameter there
    /// (cubic Hermite interpolation of the inverse in the panel).
    fn panel_guess(&self, s: f64) -> (usize, f64) {
        let len = self.s[self.s.len() - 1];
        let s = s.clamp(0.0, len);
        let k = self.panel_of_s(s);
        let (ua, ub) = (self.u[k], self.u[k + 1]);
        let (sa, sb) = (self.s[k], self.s[k + 1]);
        let (va, vb) = (self.v[k], self.v[k + 1]);
        let h = sb - sa;
        let u = if !(h > 0.0) {
            ua
        } else if va > 0.0 && vb > 0.0 {
            // Cubic Hermite in s with du/ds = 1/v at both ends: error O(h^4), so one Newton
            // step of the inverse lands at rounding (a linear guess needed two).
            let t = (s - sa) / h;
            let (t2, t3) = (t * t, t * t * t);
            let guess = (2.0 * t3 - 3.0 * t2 + 1.0) * ua
                + (t3 - 2.0 * t2 + t) * h / va
                + (-2.0 * t3 + 3.0 * t2) * ub
                + (t3 - t2) * h / vb;
            guess.clamp(ua, ub)
        } else {
            ua + (ub - ua) * (s - sa) / h
        };
        (k, u)
    }

    /// Parameter at arc length `s` (clamped to the length).
    pub(crate) fn u_of_s(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.s[self.s.len() - 1]);
        let (k, mut u) = self.panel_guess(s);
        let (ua, ub) = (self.u[k], self.u[k + 1]);
        let sa = self.s[k];
        let speed = |w: f64| self.curve.speed(w);
        for _ in 0..8 {
            let err = sa + gauss(&speed, ua, u) - s;
            let v = speed(u);
            if v <= 0.0 {
                break;
            }
            let next = (u - err / v).clamp(ua, ub);
            // Newton converges quadratically here (the speed is smooth on a panel, which the
            // quadrature resolves to 1e-14): after a step below 1e-8 of the panel the error
            // left is about (v'/2v) step^2, at rounding, so the confirming iteration (a
            // quadrature and a speed) is not needed.
            let step = (next - u).abs();
            let done = step <= 1e-15 * (1.0 + u.abs()) || step <= 1e-8 * (ub - ua);
            u = next;
            if done {
                break;
            }
        }
        u
    }

    fn frame_at_u(&self, u: f64) -> Frame {
        self.curve.eval(u).frame()
    }
}

impl CurvePoint {
    /// The frame at this point: $\kappa = (c^\prime \times c^{\prime\prime})/\Vert c^\prime\Vert ^3$ (0 where $c^\prime = 0$).
    fn frame(&self) -> Frame {
        let v = self.d1.norm();
        Frame {
            point: self.p,
            tangent_angle: self.d1.y.atan2(self.d1.x),
            curvature: if v > 0.0 {
                (self.d1.x * self.d2.y - self.d1.y * self.d2.x) / (v * v * v)
            } else {
                0.0
            },
        }
    }
}

/// Index k of the panel [x_k, x_{k+1}] holding `v`.
fn panel(x: &[f64], v: f64) -> usize {
    crate::intervals::interval(x, |&b| b <= v)
}

/// Most panels an arc-length table may use; a curve that needs more (a closure with a
/// singularity, say) keeps the estimate it has, which stays finite or is rejected.
const MAX_PANELS: usize = 1 << 15;

/// Adaptive bisection until the two-half estimate agrees with the whole to 1e-14 relative.
fn subdivide<F: Fn(f64) -> f64>(
    f: &F,
    a: f64,
    b: f64,
    whole: f64,
    budget: &mut usize,
    u: &mut Vec<f64>,
    s: &mut Vec<f64>,
) {
    let m = 0.5 * (a + b);
    let left = gauss(f, a, m);
    let right = gauss(f, m, b);
    let base = s[s.len() - 1];
    let converged = (left + right - whole).abs() <= 1e-14 * (base + whole).abs().max(1e-300);
    if converged || *budget == 0 || !(m > a && m < b) {
        u.push(a);
        s.push(base + left + right);
        return;
    }
    *budget -= 1;
    subdivide(f, a, m, left, budget, u, s);
    subdivide(f, m, b, right, budget, u, s);
}

impl<C: Curve> ArcLength<C> {
    /// Warm-started projection: Newton's method on $g(u) = (c(u) - p)\cdot c^\prime(u)$ in the
    /// curve's own parameter, which needs no arc-length inversion per step. `None` when it
    /// does not settle on a local minimum of the distance near the hint.
    fn project_newton(&self, p: Vector2<f64>, hint: f64) -> Option<Projection> {
        let len = self.length();
        let h = hint.clamp(0.0, len);
        let (lo, hi) = self.curve.domain();
        // Newton needs a start near the answer, not the exact parameter of the hint: linear
        // interpolation in the hint's panel spares the arc-length inversion.
        let (k, mut u) = self.panel_guess(h);
        let mut c = self.curve.eval(u);
        let window = 2.0 * (c.p - p).norm() + 0.01 * len.min(10.0);
        let mut converged = false;
        for _ in 0..12 {
            let e = c.p - p;
            let g = e.dot(&c.d1);
            let dg = c.d1.norm_squared() + e.dot(&c.d2);
            if !(dg > 0.0) {
                return None;
            }
            let next = (u - g / dg).clamp(lo, hi);
            let step = (next - u).abs();
            // Converged: the remaining step is at rounding level. The arc length takes it (so
            // a step clamped to an end lands there exactly: callers detect the end by
            // s = length); the point already evaluated gives the frame.
            u = next;
            if step <= 1e-14 * (1.0 + u.abs()) {
                converged = true;
                break;
            }
            c = self.curve.eval(u);
        }
        if !converged {
            return None;
        }
        // At the ends the arc length is exact, not a quadrature that rounds below it.
        let s = if u >= hi {
            len
        } else if u <= lo {
            0.0
        } else {
            self.s_of_u_near(u, k).clamp(0.0, len)
        };
        if (s - h).abs() > window {
            return None;
        }
        let v = c.d1.norm();
        if !(v > 0.0) {
            return None;
        }
        let f = c.frame();
        // The unit normal straight from c', not from the tangent angle's sine and cosine.
        let normal = Vector2::new(-c.d1.y, c.d1.x) / v;
        Some(Projection {
            s,
            offset: (p - f.point).dot(&normal),
            tangent_angle: f.tangent_angle,
            curvature: f.curvature,
            point: f.point,
        })
    }
}

impl<C: Curve> Path for ArcLength<C> {
    fn length(&self) -> f64 {
        self.s[self.s.len() - 1]
    }

    fn frame(&self, s: f64) -> Frame {
        self.frame_at_u(self.u_of_s(s))
    }

    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        match hint.filter(|h| h.is_finite()) {
            Some(h) => self
                .project_newton(p, h)
                .unwrap_or_else(|| super::project_sampled(self, p, Some(h))),
            None => super::project_sampled(self, p, None),
        }
    }

    fn cusps(&self) -> Vec<f64> {
        self.curve
            .cusps()
            .into_iter()
            .map(|u| self.s_of_u(u))
            .collect()
    }

    fn native(&self) -> Option<&dyn super::NativeParameter> {
        Some(self)
    }
}

impl<C: Curve> super::NativeParameter for ArcLength<C> {
    fn domain(&self) -> (f64, f64) {
        self.curve.domain()
    }

    fn arc_length_at(&self, t: f64) -> f64 {
        let (lo, hi) = self.curve.domain();
        let t = t.clamp(lo, hi);
        // Steps along the path ask in runs: the panel of the last lookup first.
        self.s_of_u_near(t, self.panel_near(&self.u, t))
    }

    fn parameter_at(&self, s: f64) -> f64 {
        self.u_of_s(s)
    }

    fn velocity(&self, t: f64) -> Vector2<f64> {
        let (lo, hi) = self.curve.domain();
        self.curve.velocity(t.clamp(lo, hi))
    }

    fn frame_at(&self, t: f64) -> Frame {
        let (lo, hi) = self.curve.domain();
        self.frame_at_u(t.clamp(lo, hi))
    }

    fn breaks(&self) -> Vec<f64> {
        self.curve.breaks()
    }
}

/// A scalar function of one variable, shared so that paths stay cheap to clone.
pub type ScalarFn = Arc<dyn Fn(f64) -> f64 + Send + Sync>;

/// Derivatives of a closure by five-point finite differences, one-sided near the ends of
/// the domain so that the closure is never evaluated outside it.
fn derivatives(f: &ScalarFn, u: f64, lo: f64, hi: f64) -> (f64, f64, f64) {
    // Near-optimal for unit-scale functions: truncation h^4 and rounding eps/h balance.
    let h = (1e-3 * u.abs().max(1.0)).min((hi - lo) / 8.0);
    let f0 = f(u);
    if u - 2.0 * h >= lo && u + 2.0 * h <= hi {
        let (fm2, fm1, fp1, fp2) = (f(u - 2.0 * h), f(u - h), f(u + h), f(u + 2.0 * h));
        let d1 = (fm2 - 8.0 * fm1 + 8.0 * fp1 - fp2) / (12.0 * h);
        let d2 = (-fm2 + 16.0 * fm1 - 30.0 * f0 + 16.0 * fp1 - fp2) / (12.0 * h * h);
        (f0, d1, d2)
    } else {
        // Forward (or backward) stencils of the same order, pointing into the domain.
        let sgn = if u - 2.0 * h < lo { 1.0 } else { -1.0 };
        let g = |k: f64| f(u + sgn * k * h);
        let (g1, g2, g3, g4, g5) = (g(1.0), g(2.0), g(3.0), g(4.0), g(5.0));
        let d1 = sgn * (-25.0 * f0 + 48.0 * g1 - 36.0 * g2 + 16.0 * g3 - 3.0 * g4) / (12.0 * h);
        let d2 = (45.0 * f0 - 154.0 * g1 + 214.0 * g2 - 156.0 * g3 + 61.0 * g4 - 10.0 * g5)
            / (12.0 * h * h);
        (f0, d1, d2)
    }
}

/// Checks a closure on a grid over its domain.
fn check_fn(field: &'static str, f: &ScalarFn, lo: f64, hi: f64) -> Result<()> {
    let n = 256;
    for k in 0..=n {
        let u = lo + (hi - lo) * k as f64 / n as f64;
        let v = f(u);
        if !v.is_finite() {
            return Err(Error::FunctionNotFinite {
                field,
                at: u,
                value: v,
            });
        }
    }
    Ok(())
}

fn check_interval(field_lo: &'static str, field_hi: &'static str, lo: f64, hi: f64) -> Result<()> {
    finite(field_lo, lo)?;
    finite(field_hi, hi)?;
    if hi <= lo {
        return Err(Error::NotIncreasing {
            field: field_hi,
            index: 1,
            previous: lo,
            value: hi,
        });
    }
    Ok(())
}

#[derive(Clone)]
struct XyCurve {
    x: ScalarFn,
    y: ScalarFn,
    lo: f64,
    hi: f64,
}

impl std::fmt::Debug for XyCurve {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("XyCurve")
            .field("lo", &self.lo)
            .field("hi", &self.hi)
            .finish_non_exhaustive()
    }
}

impl Curve for XyCurve {
    fn domain(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }
    fn eval(&self, u: f64) -> CurvePoint {
        let (x, dx, ddx) = derivatives(&self.x, u, self.lo, self.hi);
        let (y, dy, ddy) = derivatives(&self.y, u, self.lo, self.hi);
        CurvePoint {
            p: Vector2::new(x, y),
            d1: Vector2::new(dx, dy),
            d2: Vector2::new(ddx, ddy),
        }
    }
    fn breaks(&self) -> Vec<f64> {
        let n = 32;
        (0..=n)
            .map(|k| self.lo + (self.hi - self.lo) * k as f64 / n as f64)
            .collect()
    }
}

/// A parametric curve $(x(t), y(t))$, $t \in [t_0, t_1]$, from closures, re-parameterised by
/// arc length. Derivatives are taken by fifth-order finite differences, which stay inside
/// the domain.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{Parametric, Path};
/// // A half circle of radius 2, traversed at non-uniform speed.
/// let c = Parametric::new(|t: f64| 2.0 * (t * t).cos(), |t: f64| 2.0 * (t * t).sin(),
///                         0.0, std::f64::consts::PI.sqrt())?;
/// assert!((c.length() / (2.0 * std::f64::consts::PI) - 1.0).abs() < 1e-9);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Parametric {
    inner: ArcLength<XyCurve>,
}

impl Parametric {
    /// The curve $t \mapsto (x(t), y(t))$ on $[t_0, t_1]$.
    ///
    /// # Errors
    /// [`Error::NotFinite`] / [`Error::NotIncreasing`] for a bad interval,
    /// [`Error::FunctionNotFinite`] when a closure returns NaN or an infinity on the interval,
    /// [`Error::ZeroLength`] for a curve that does not move.
    pub fn new<X, Y>(x: X, y: Y, t0: f64, t1: f64) -> Result<Self>
    where
        X: Fn(f64) -> f64 + Send + Sync + 'static,
        Y: Fn(f64) -> f64 + Send + Sync + 'static,
    {
        Self::from_shared(Arc::new(x), Arc::new(y), t0, t1)
    }

    pub(crate) fn from_shared(x: ScalarFn, y: ScalarFn, t0: f64, t1: f64) -> Result<Self> {
        check_interval("parametric.t0", "parametric.t1", t0, t1)?;
        check_fn("parametric.x", &x, t0, t1)?;
        check_fn("parametric.y", &y, t0, t1)?;
        let curve = XyCurve {
            x,
            y,
            lo: t0,
            hi: t1,
        };
        Ok(Parametric {
            inner: ArcLength::new(curve, "parametric")?,
        })
    }

    /// The parameter interval $[t_0, t_1]$.
    pub fn domain(&self) -> (f64, f64) {
        self.inner.curve().domain()
    }

    /// Arc length reached at parameter `t` (clamped to the domain).
    pub fn arc_length_at(&self, t: f64) -> f64 {
        let (lo, hi) = self.domain();
        self.inner.s_of_u(t.clamp(lo, hi))
    }

    /// Parameter at arc length `s` (clamped to the length).
    pub fn parameter_at(&self, s: f64) -> f64 {
        self.inner.u_of_s(s)
    }

    /// $\Vert (x^\prime(t), y^\prime(t))\Vert $, the speed of the curve in its own parameter.
    pub fn parameter_speed(&self, t: f64) -> f64 {
        let (lo, hi) = self.domain();
        self.inner.curve().eval(t.clamp(lo, hi)).d1.norm()
    }
}

impl Path for Parametric {
    super::forward_path!(field inner);
}

/// The graph $y = h(x)$ over $[x_0, x_1]$: the setting of eq. (16), travelled towards
/// increasing $x$.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{GraphPath, Path};
/// let g = GraphPath::new(|x: f64| 0.5 * x, 0.0, 2.0)?;
/// assert!((g.length() - 5f64.sqrt()).abs() < 1e-12);
/// assert!(g.g_sigma(1.0, 1.0) > 0.0); // above the graph is on the left
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Clone)]
pub struct GraphPath {
    inner: Parametric,
    h: ScalarFn,
}

impl std::fmt::Debug for GraphPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GraphPath")
            .field("domain", &self.inner.domain())
            .finish_non_exhaustive()
    }
}

impl GraphPath {
    /// The graph of `h` over $[x_0, x_1]$.
    ///
    /// # Errors
    /// As [`Parametric::new`].
    pub fn new<H>(h: H, x0: f64, x1: f64) -> Result<Self>
    where
        H: Fn(f64) -> f64 + Send + Sync + 'static,
    {
        check_interval("graph.x0", "graph.x1", x0, x1)?;
        let h: ScalarFn = Arc::new(h);
        check_fn("graph.h", &h, x0, x1)?;
        let inner = Parametric::from_shared(Arc::new(|x| x), h.clone(), x0, x1)?;
        Ok(GraphPath { inner, h })
    }

    /// $G_\Sigma(x, y) = y - h(x)$ of eq. (16); positive on the left of the direction of
    /// travel (above the graph).
    pub fn g_sigma(&self, x: f64, y: f64) -> f64 {
        y - (self.h)(x)
    }
}

impl Path for GraphPath {
    super::forward_path!(field inner);
}
