//! A circular arc.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::Vector2;

use super::{projection_at, wrap_angle, Frame, Path, Projection};
use crate::error::{finite, positive, Error, Result};

/// The arc of a circle with centre `centre` and radius `radius`, starting at polar angle
/// `start_angle` and turning through the signed angle `sweep` (positive: counter-clockwise,
/// the path turns left). Several turns ($|$`sweep`$| > 2\pi$) are allowed; projections then
/// use the hint to stay on the current turn.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{CircularArc, Path};
/// use nalgebra::Vector2;
/// let arc = CircularArc::new(Vector2::new(0.0, 0.0), 2.0, 0.0, std::f64::consts::PI)?;
/// assert!((arc.length() - 2.0 * std::f64::consts::PI).abs() < 1e-12);
/// assert!((arc.curvature(1.0) - 0.5).abs() < 1e-12);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircularArc {
    centre: Vector2<f64>,
    radius: f64,
    start_angle: f64,
    sweep: f64,
}

impl CircularArc {
    /// See the type's documentation.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a non-finite input, [`Error::NotPositive`] for the radius,
    /// [`Error::ZeroLength`] for a zero sweep.
    pub fn new(centre: Vector2<f64>, radius: f64, start_angle: f64, sweep: f64) -> Result<Self> {
        finite("arc.centre.x", centre.x)?;
        finite("arc.centre.y", centre.y)?;
        positive("arc.radius", radius)?;
        finite("arc.start_angle", start_angle)?;
        finite("arc.sweep", sweep)?;
        if sweep == 0.0 || !(radius * sweep.abs()).is_finite() {
            return Err(Error::ZeroLength { field: "arc" });
        }
        Ok(CircularArc {
            centre,
            radius,
            start_angle,
            sweep,
        })
    }

    /// The centre.
    pub fn centre(&self) -> Vector2<f64> {
        self.centre
    }

    /// The radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    fn turn(&self) -> f64 {
        self.sweep.signum()
    }
}

impl Path for CircularArc {
    fn length(&self) -> f64 {
        self.radius * self.sweep.abs()
    }

    fn frame(&self, s: f64) -> Frame {
        let a = self.start_angle + self.turn() * s.clamp(0.0, self.length()) / self.radius;
        let (sa, ca) = a.sin_cos();
        Frame {
            point: self.centre + self.radius * Vector2::new(ca, sa),
            tangent_angle: wrap_angle(a + self.turn() * FRAC_PI_2),
            curvature: self.turn() / self.radius,
        }
    }

    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        let e = p - self.centre;
        let len = self.length();
        if e.norm_squared() == 0.0 {
            // Every point of the arc is equally close to the centre.
            return projection_at(self, p, hint.unwrap_or(0.0).clamp(0.0, len));
        }
        // Polar angle of p measured along the direction of travel from the start.
        let polar = e.y.atan2(e.x);
        let rel = wrap_angle(self.turn() * (polar - self.start_angle));
        let rel = if rel < 0.0 { rel + 2.0 * PI } else { rel };
        let reference = hint.filter(|h| h.is_finite()).map(|h| h.clamp(0.0, len));
        let key = |s: f64| match reference {
            Some(h) => (s - h).abs(),
            None => (p - self.point(s)).norm(),
        };
        // Candidates: every turn at this angle inside the sweep.
        let turns = (self.sweep.abs() / (2.0 * PI)).ceil() as i64;
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..=turns {
            let s = (rel + 2.0 * PI * k as f64) * self.radius;
            if s <= len && key(s) < best.0 {
                best = (key(s), s);
            }
        }
        if best.0.is_finite() && reference.is_some() {
            // The perpendicular foot, in closed form (this runs in every control tick).
            let dist = e.norm();
            return Projection {
                s: best.1,
                offset: self.turn() * (self.radius - dist),
                tangent_angle: wrap_angle(polar + self.turn() * FRAC_PI_2),
                curvature: self.turn() / self.radius,
                point: self.centre + e * (self.radius / dist),
            };
        }
        // The ends: the answer when no perpendicular foot lies on the arc, and otherwise
        // compared by distance without a hint (with one, the turn nearest to it wins).
        for s in [0.0, len] {
            if key(s) < best.0 {
                best = (key(s), s);
            }
        }
        projection_at(self, p, best.1)
    }
}
