//! A straight segment.

use nalgebra::Vector2;

use super::{projection_at, Frame, Path, Projection};
use crate::error::{finite, Error, Result};

/// The segment from `start` to `end`.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{Line, Path};
/// use nalgebra::Vector2;
/// let line = Line::new(Vector2::new(0.0, 0.0), Vector2::new(3.0, 4.0))?;
/// assert_eq!(line.length(), 5.0);
/// let p = line.project(Vector2::new(0.0, 1.0), None);
/// assert!(p.offset > 0.0); // left of the direction of travel
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    start: Vector2<f64>,
    dir: Vector2<f64>,
    length: f64,
    angle: f64,
}

impl Line {
    /// The segment from `start` to `end`.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a non-finite coordinate, [`Error::ZeroLength`] when the two
    /// points coincide.
    pub fn new(start: Vector2<f64>, end: Vector2<f64>) -> Result<Self> {
        for (field, v) in [
            ("line.start.x", start.x),
            ("line.start.y", start.y),
            ("line.end.x", end.x),
            ("line.end.y", end.y),
        ] {
            finite(field, v)?;
        }
        let d = end - start;
        // hypot: the squares of coordinates near 1e300 overflow where the length does not.
        let length = d.x.hypot(d.y);
        if !length.is_finite() {
            return Err(Error::NotFinite {
                field: "line.length",
                value: length,
            });
        }
        if !(length > 0.0) {
            return Err(Error::ZeroLength { field: "line" });
        }
        Ok(Line {
            start,
            dir: d / length,
            length,
            angle: d.y.atan2(d.x),
        })
    }
}

impl Path for Line {
    fn length(&self) -> f64 {
        self.length
    }

    fn frame(&self, s: f64) -> Frame {
        Frame {
            point: self.start + self.dir * s.clamp(0.0, self.length),
            tangent_angle: self.angle,
            curvature: 0.0,
        }
    }

    fn project(&self, p: Vector2<f64>, _hint: Option<f64>) -> Projection {
        let s = (p - self.start).dot(&self.dir).clamp(0.0, self.length);
        projection_at(self, p, s)
    }
}
