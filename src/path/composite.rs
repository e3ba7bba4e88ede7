//! A chain of paths.

use nalgebra::Vector2;

use super::{wrap_angle, Frame, Path, Projection};
use crate::error::{finite, positive, Error, Result};

/// A joint where the tangent of a [`Composite`] jumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kink {
    /// Index of the piece that ends at the joint.
    pub index: usize,
    /// Arc length of the joint along the composite.
    pub s: f64,
    /// Signed turn of the tangent across the joint (rad, in $(-\pi, \pi]$).
    pub angle: f64,
}

/// Paths joined end to start, parameterised by the total arc length.
///
/// # Examples
/// ```
/// use diffdrive_refine::path::{Composite, Line, Path};
/// use nalgebra::Vector2;
/// let a = Line::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0))?;
/// let b = Line::new(Vector2::new(1.0, 0.0), Vector2::new(1.0, 1.0))?;
/// let path = Composite::new(vec![Box::new(a), Box::new(b)])?;
/// assert_eq!(path.length(), 2.0);
/// assert_eq!(path.kinks().len(), 1); // a right-angle corner
/// assert!(Composite::new(vec![Box::new(b), Box::new(a)]).is_err()); // they do not meet
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug)]
pub struct Composite {
    pieces: Vec<Box<dyn Path>>,
    /// Arc length at the start of each piece, and the total at the end.
    starts: Vec<f64>,
    kinks: Vec<Kink>,
}

/// Default gap allowed between the end of a piece and the start of the next (m).
const DEFAULT_JOINT_TOLERANCE: f64 = 1e-9;
/// Tangent jumps below this (rad) are not reported as kinks.
const KINK_ANGLE: f64 = 1e-9;
/// A joint that turns by more than $\pi$ less this (rad) reverses the path: a cusp.
const CUSP_ANGLE: f64 = 1e-6;

impl Composite {
    /// Chains `pieces`, each of which must start where the previous one ends, within
    /// $10^{-9}(1 + s)$ m at a joint at arc length $s$.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`] for an empty list, [`Error::Discontinuous`] for a gap, and
    /// [`Error::NotFinite`] for pieces whose lengths add up past the largest double.
    pub fn new(pieces: Vec<Box<dyn Path>>) -> Result<Self> {
        Self::with_tolerance(pieces, DEFAULT_JOINT_TOLERANCE)
    }

    /// As [`Composite::new`] with the joint tolerance $\text{tolerance}\thinspace (1 + s)$ m.
    ///
    /// # Errors
    /// As [`Composite::new`], and [`Error::NotPositive`] for the tolerance.
    pub fn with_tolerance(pieces: Vec<Box<dyn Path>>, tolerance: f64) -> Result<Self> {
        positive("tolerance", tolerance)?;
        if pieces.is_empty() {
            return Err(Error::TooFewPoints {
                field: "composite",
                required: 1,
                got: 0,
            });
        }
        let mut starts = vec![0.0];
        let mut kinks = vec![];
        for (i, piece) in pieces.iter().enumerate() {
            let end = starts[i] + piece.length();
            // Pieces of finite lengths can still add up past the largest double.
            finite("composite.length", end)?;
            if let Some(next) = pieces.get(i + 1) {
                let gap = (piece.point(piece.length()) - next.point(0.0)).norm();
                if !(gap <= tolerance * (1.0 + end)) {
                    return Err(Error::Discontinuous {
                        field: "composite",
                        index: i,
                        gap,
                        tolerance,
                    });
                }
                let angle =
                    wrap_angle(next.tangent_angle(0.0) - piece.tangent_angle(piece.length()));
                if angle.abs() > KINK_ANGLE {
                    kinks.push(Kink {
                        index: i,
                        s: end,
                        angle,
                    });
                }
            }
            starts.push(end);
        }
        Ok(Composite {
            pieces,
            starts,
            kinks,
        })
    }

    /// The joints where the tangent jumps.
    pub fn kinks(&self) -> &[Kink] {
        &self.kinks
    }

    /// The pieces.
    pub fn pieces(&self) -> &[Box<dyn Path>] {
        &self.pieces
    }

    fn piece_at(&self, s: f64) -> usize {
        crate::intervals::interval(&self.starts, |&b| b <= s)
    }

    fn project_piece(&self, k: usize, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        let local = hint.map(|h| h - self.starts[k]);
        let mut pr = self.pieces[k].project(p, local);
        pr.s += self.starts[k];
        pr
    }
}

impl Path for Composite {
    fn length(&self) -> f64 {
        self.starts[self.starts.len() - 1]
    }

    fn frame(&self, s: f64) -> Frame {
        let s = s.clamp(0.0, self.length());
        let k = self.piece_at(s);
        self.pieces[k].frame(s - self.starts[k])
    }

    fn corners(&self) -> Vec<f64> {
        let mut out = vec![];
        for (k, piece) in self.pieces.iter().enumerate() {
            out.extend(piece.corners().into_iter().map(|c| c + self.starts[k]));
            if let Some(kink) = self.kinks.iter().find(|kink| kink.index == k) {
                out.push(kink.s);
            }
        }
        out
    }

    fn cusps(&self) -> Vec<f64> {
        let mut out = vec![];
        for (k, piece) in self.pieces.iter().enumerate() {
            out.extend(piece.cusps().into_iter().map(|c| c + self.starts[k]));
            if let Some(kink) = self.kinks.iter().find(|kink| kink.index == k) {
                if kink.angle.abs() >= std::f64::consts::PI - CUSP_ANGLE {
                    out.push(kink.s);
                }
            }
        }
        out
    }

    fn project(&self, p: Vector2<f64>, hint: Option<f64>) -> Projection {
        let hint = hint.filter(|h| h.is_finite());
        let range = match hint {
            Some(h) => {
                let k = self.piece_at(h.clamp(0.0, self.length()));
                let pr = self.project_piece(k, p, hint);
                // Inside its piece the hinted answer stands; at a piece's end a neighbour may
                // hold a closer point.
                let (a, b) = (self.starts[k], self.starts[k + 1]);
                if pr.s > a && pr.s < b {
                    return pr;
                }
                k.saturating_sub(1)..(k + 2).min(self.pieces.len())
            }
            None => 0..self.pieces.len(),
        };
        let mut best: Option<(f64, Projection)> = None;
        for k in range {
            let pr = self.project_piece(k, p, hint);
            let d = (p - pr.point).norm_squared();
            // At a tie (a point beyond a corner, equally far from the end of one piece and the
            // start of the next) the later piece wins: its tangent and normal turn the robot
            // onto it, where the earlier piece's would report no offset and drive straight on.
            if best.as_ref().is_none_or(|(bd, _)| d <= *bd) {
                best = Some((d, pr));
            }
        }
        match best {
            Some((_, pr)) => pr,
            None => self.project_piece(0, p, None),
        }
    }
}
