//! Planar paths parameterised by arc length, and the closest-point projection that the
//! Theorem III controller needs.
//!
//! A path is a curve $c(s)$, $s \in [0, \ell]$, with unit tangent
//! $t(s) = (\cos\theta_t, \sin\theta_t)$, left normal $n(s) = (-\sin\theta_t, \cos\theta_t)$ and
//! signed curvature $\kappa(s) = \theta_t^\prime(s)$ (positive when the path turns left).
//!
//! The projection of a point $p$ returns the arc length $s^*$ of the closest point, the signed
//! lateral offset $G = (p - c(s^*))\cdot n(s^*)$ (positive on the left of the direction of
//! travel), and the tangent angle $\theta_t(s^*)$. It generalises $G_\Sigma$ of eq. (16), which
//! exists only for graphs $y = h(x)$: for those, $G_\Sigma = y - h(x)$ has the same sign
//! as $G$. Arguments $s$ outside $[0, \ell]$ are clamped to the nearest end, as documented on
//! each method; everything else about a path is fixed at construction, where bad input is an
//! [`Error`](crate::Error).
//!
//! Kinds: [`Line`], [`CircularArc`], [`GraphPath`] ($y = h(x)$), [`Parametric`] (closures
//! $x(t), y(t)$ with numerically computed arc length), [`Spline`] (interpolating cubic
//! through points) and [`Composite`] (a chain of paths).

mod arc;
mod composite;
mod curve;
mod line;
mod spline;

pub use arc::CircularArc;
pub use composite::{Composite, Kink};
pub use curve::{GraphPath, Parametric};
pub use line::Line;
pub(crate) use spline::chord_parameter;
pub use spline::Spline;

use nalgebra::Vector2;

/// Position, tangent angle and curvature of a path at one arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The point $c(s)$.
    pub point: Vector2<f64>,
    /// The tangent angle $\theta_t(s)$ in $(-\pi, \pi]$.
    pub tangent_angle: f64,
    /// The signed curvature $\kappa(s)$ (1/m, positive to the left).
    pub curvature: f64,
}

impl Frame {
    /// The unit tangent $(\cos\theta_t, \sin\theta_t)$.
    pub fn tangent(&self) -> Vector2<f64> {
        let (s, c) = self.tangent_angle.sin_cos();
        Vector2::new(c, s)
    }

    /// The left unit normal $(-\sin\theta_t, \cos\theta_t)$.
    pub fn normal(&self) -> Vector2<f64> {
        let (s, c) = self.tangent_angle.sin_cos();
        Vector2::new(-s, c)
    }
}

/// The closest point of a path to a given point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the closest point.
    pub s: f64,
    /// Signed lateral offset $G = (p - c(s))\cdot n(s)$, positive on the left.
    pub offset: f64,
    /// Tangent angle at the closest point.
    pub tangent_angle: f64,
    /// Curvature at the closest point.
    pub curvature: f64,
    /// The closest point itself.
    pub point: Vector2<f64>,
}

/// A planar curve parameterised by arc length.
///
/// Implementors provide [`length`](Path::length) and [`frame`](Path::frame); the other
/// methods have default implementations in terms of those two, which the closed-form kinds
/// override.
pub trait Path: Send + Sync + std::fmt::Debug {
    /// The length $\ell$ (m), always positive.
    fn length(&self) -> f64;

    /// Position, tangent angle and curvature at arc length `s` (clamped to $[0, \ell]$).
    fn frame(&self, s: f64) -> Frame;

    /// The point $c(s)$ (`s` clamped to $[0, \ell]$).
    fn point(&self, s: f64) -> Vector2<f64> {
        self.frame(s).point
    }

    /// The unit tangent $t(s)$ (`s` clamped to $[0, \ell]$).
    fn tangent(&self, s: f64) -> Vector2<f64> {
        self.frame(s).tangent()
    }

    /// The tangent angle $\theta_t(s)$ (`s` clamped to $[0, \ell]$).
    fn tangent_angle(&self, s: f64) -> f64 {
        self.frame(s).tangent_angle
    }

    /// The signed curvature $\kappa(s)$ (`s` clamped to $[0, \ell]$).
    fn curvature(&self, s: f64) -> f64 {
        self.frame(s).curvature
    }

    /// The closest point of the path to `p`.
    ///
    /// With `hint` (typically the previous projection, in a control loop) the search stays
    /// near it, which is faster and keeps the projection on the same branch where a path
    /// passes near itself (a figure-eight). Without it the whole path is searched.
    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        project_sampled(self, p, hint)
    }

    /// Arc lengths where the tangent jumps (corners), in increasing order. A robot that
    /// follows the path must change its velocity direction there at once, which only a stop
    /// makes possible under an acceleration limit.
    fn corners(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Arc lengths where the path turns back on itself (its tangent reverses at a point:
    /// points that go out and back along one line, a joint of pieces that turns by
    /// $\pi$), in increasing order. The closest point is ambiguous on both sides of a cusp and
    /// the controller's heading would have to reverse at once, so the closed loop refuses
    /// them ([`Error::Cusp`](crate::Error::Cusp)).
    fn cusps(&self) -> Vec<f64> {
        Vec::new()
    }

    /// The path in a parameter of its own, where its points and tangents cost no inversion of
    /// the arc length; `None` (the default) where arc length is the cheapest parameter.
    fn native(&self) -> Option<&dyn NativeParameter> {
        None
    }
}

/// A path's own parameter $t \in [t_0, t_1]$, increasing with the arc length: a spline's
/// chord parameter, a curve's $t$. An integrator that steps along the path in $t$ reads
/// $c^\prime(t)$ where an arc-length step would first invert $s(t)$.
pub trait NativeParameter: Send + Sync {
    /// The parameter interval $[t_0, t_1]$.
    fn domain(&self) -> (f64, f64);

    /// Arc length at `t` (clamped to the domain).
    fn arc_length_at(&self, t: f64) -> f64;

    /// Parameter at arc length `s` (clamped to the length).
    fn parameter_at(&self, s: f64) -> f64;

    /// The derivative $c^\prime(t)$ (`t` clamped to the domain).
    fn velocity(&self, t: f64) -> Vector2<f64>;

    /// Position, tangent angle and curvature at `t` (clamped to the domain), as
    /// [`Path::frame`] gives them at its arc length.
    fn frame_at(&self, t: f64) -> Frame;

    /// Parameters where the curve is less smooth than elsewhere (a spline's knots), in
    /// increasing order, the domain's ends included: a step of an integrator that crosses
    /// one loses its order there, where its error estimate does not see it.
    fn breaks(&self) -> Vec<f64>;
}

/// Implements every method of [`Path`] by forwarding: `forward_path!(deref)` through a
/// pointer, `forward_path!(field inner)` to a field.
macro_rules! forward_path {
    (deref) => {
        $crate::path::forward_path!(@methods self, (**self));
    };
    (field $f:ident) => {
        $crate::path::forward_path!(@methods self, (self.$f));
    };
    (@methods $s:ident, $target:tt) => {
        fn length(&$s) -> f64 {
            $target.length()
        }
        fn frame(&$s, s: f64) -> Frame {
            $target.frame(s)
        }
        fn point(&$s, s: f64) -> Vector2<f64> {
            $target.point(s)
        }
        fn tangent_angle(&$s, s: f64) -> f64 {
            $target.tangent_angle(s)
        }
        fn curvature(&$s, s: f64) -> f64 {
            $target.curvature(s)
        }
        fn project(&$s, p: Vector2<f64>, hint: Option<f64>) -> Projection {
            $target.project(p, hint)
        }
        fn corners(&$s) -> Vec<f64> {
            $target.corners()
        }
        fn cusps(&$s) -> Vec<f64> {
            $target.cusps()
        }
        fn native(&$s) -> Option<&dyn $crate::path::NativeParameter> {
            $target.native()
        }
    };
}
pub(crate) use forward_path;

impl<P: Path + ?Sized> Path for Box<P> {
    forward_path!(deref);
}

impl<P: Path + ?Sized> Path for std::sync::Arc<P> {
    forward_path!(deref);
}

/// The piece $[a, b]$ of a path, by arc length from $a$: the closed loop of a robot pushed
/// off its line is integrated along it until it rejoins the stored one.
#[derive(Debug, Clone)]
pub(crate) struct SubPath {
    inner: std::sync::Arc<dyn Path>,
    from: f64,
    to: f64,
}

impl SubPath {
    /// `inner` from arc length `from` to `to` (clamped to the path, `from < to`).
    pub(crate) fn new(inner: std::sync::Arc<dyn Path>, from: f64, to: f64) -> Self {
        let len = inner.length();
        let from = from.clamp(0.0, len);
        SubPath {
            inner,
            from,
            to: to.clamp(from, len),
        }
    }
}

impl SubPath {
    /// The arc lengths of the inner path strictly inside the piece, from its start.
    fn inside(&self, at: Vec<f64>) -> Vec<f64> {
        let (a, b) = (self.from, self.to);
        at.into_iter()
            .filter(|&c| c > a && c < b)
            .map(|c| c - a)
            .collect()
    }
}

impl Path for SubPath {
    fn length(&self) -> f64 {
        self.to - self.from
    }

    fn frame(&self, s: f64) -> Frame {
        self.inner.frame(self.from + s.clamp(0.0, self.length()))
    }

    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        // Near the piece's start unless told otherwise: the piece is short against the path.
        let h = self.from + hint.unwrap_or(0.0).clamp(0.0, self.length());
        let pr = self.inner.project(p, Some(h));
        let s = pr.s.clamp(self.from, self.to);
        let pr = if s == pr.s {
            pr
        } else {
            projection_at(self.inner.as_ref(), p, s)
        };
        Projection {
            s: pr.s - self.from,
            ..pr
        }
    }

    fn corners(&self) -> Vec<f64> {
        self.inside(self.inner.corners())
    }

    fn cusps(&self) -> Vec<f64> {
        self.inside(self.inner.cusps())
    }
}

/// The projection record at arc length `s`.
pub(crate) fn projection_at<P: Path + ?Sized>(path: &P, p: Vector2<f64>, s: f64) -> Projection {
    let f = path.frame(s);
    Projection {
        s,
        offset: (p - f.point).dot(&f.normal()),
        tangent_angle: f.tangent_angle,
        curvature: f.curvature,
        point: f.point,
    }
}

/// Samples in a search window; enough to separate the local minima of the distance on the
/// paths this library builds (curvature radius well above the sample spacing).
const SAMPLES_GLOBAL: usize = 512;
const SAMPLES_LOCAL: usize = 12;

/// Closest point by sampling the distance on a window, then a safeguarded Newton step on
/// $f(s) = (p - c(s))\cdot t(s)$, whose roots with $f^\prime < 0$ are the local minima.
pub(crate) fn project_sampled<P: Path + ?Sized>(
    path: &P,
    p: Vector2<f64>,
    hint: Option<f64>,
) -> Projection {
    let len = path.length();
    let (lo, hi, n) = match hint {
        Some(h) if h.is_finite() => {
            let h = h.clamp(0.0, len);
            let d = (p - path.point(h)).norm();
            // Points within distance d of p are within 2d of c(h); the floor keeps the window
            // open when the robot sits on the path.
            let w = 2.0 * d + 0.01 * len.min(10.0);
            ((h - w).max(0.0), (h + w).min(len), SAMPLES_LOCAL)
        }
        _ => (0.0, len, SAMPLES_GLOBAL),
    };
    let step = (hi - lo) / n as f64;
    let mut best_s = lo;
    let mut best_d2 = f64::INFINITY;
    for k in 0..=n {
        let s = lo + step * k as f64;
        let d2 = (p - path.point(s)).norm_squared();
        if d2 < best_d2 {
            best_d2 = d2;
            best_s = s;
        }
    }
    let a = (best_s - step).max(lo);
    let b = (best_s + step).min(hi);
    let s = refine(path, p, a, b, best_s);
    projection_at(path, p, s)
}

/// The arc length in `[a, b]` closest to `p`, starting from `s0`.
fn refine<P: Path + ?Sized>(path: &P, p: Vector2<f64>, a: f64, b: f64, s0: f64) -> f64 {
    let f = |s: f64| {
        let fr = path.frame(s);
        let e = p - fr.point;
        let t = fr.tangent();
        let n = fr.normal();
        (e.dot(&t), -1.0 + fr.curvature * e.dot(&n))
    };
    let (fa, _) = f(a);
    let (fb, _) = f(b);
    // f > 0 means the closest point lies ahead. Without a sign change from + to - the
    // minimum over [a, b] is at an end.
    if !(fa > 0.0 && fb < 0.0) {
        let da = (p - path.point(a)).norm_squared();
        let db = (p - path.point(b)).norm_squared();
        let ds0 = (p - path.point(s0)).norm_squared();
        return if ds0 <= da && ds0 <= db {
            s0
        } else if da <= db {
            a
        } else {
            b
        };
    }
    let (mut lo, mut hi) = (a, b);
    let mut s = s0.clamp(a, b);
    for _ in 0..60 {
        let (fs, dfs) = f(s);
        if fs.abs() < 1e-15 || (hi - lo) < 1e-14 * (1.0 + s.abs()) {
            break;
        }
        if fs > 0.0 {
            lo = s;
        } else {
            hi = s;
        }
        let newton = s - fs / dfs;
        s = if dfs < 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
    }
    s
}

/// Wraps an angle into $(-\pi, \pi]$.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // round() rather than rem_euclid(): this runs in every control tick.
    let w = a - TAU * (a / TAU).round();
    if w <= -PI {
        w + TAU
    } else if w > PI {
        w - TAU
    } else {
        w
    }
}
