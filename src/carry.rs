//! Cooperative load carrying by two robots, eqs. (24)-(28).
//!
//! Two robots hold the ends of a rigid rod of length $L$ (eq. 24). A planar displacement of
//! the rod that is not a pure translation is a rotation about its **pole** $P$ (eq. 26):
//! $$P = (I - R(\varphi))^{-1}\thinspace \big(X_1^{f} - R(\varphi) X_1^{0}\big),$$
//! with $\varphi$ the rotation taking the rod's initial direction to its final one. The
//! printed eq. (26) defines $\varphi_{12}$ as the initial angle minus the final one; with the
//! counter-clockwise $R(\cdot)$ used everywhere else in the paper that rotates the wrong way,
//! so the formula holds with $\varphi = \text{final} - \text{initial}$ (equivalently, the printed
//! $\varphi_{12}$ with $R(-\varphi_{12})$). [`pole`] uses the convention that works and the
//! tests check that the rotation about the pole maps the start pose onto the end pose.
//!
//! During a rotation about a pole each robot moves on a circle about it, with speed
//! proportional to its radius. Eq. (28) gives the ratio for any rigid motion,
//! $$\frac{V_2}{V_1} = \frac{(X_2-X_1)\cos\theta_1 + (Y_2-Y_1)\sin\theta_1}
//! {(X_2-X_1)\cos\theta_2 + (Y_2-Y_1)\sin\theta_2},$$
//! (the rod's length is constant iff both velocities have the same component along it),
//! which for a pure rotation is the ratio of the radii.
//!
//! Section V chains two rotations about given poles $P_{12}$, $P_{23}$. The rod centre moves
//! on the circle about $P_{12}$ through $C_0$, then on the circle about $P_{23}$ through
//! $C_f$: the switch point is an intersection of the two circles, and there are two.
//! [`two_rotation_plans`] returns both.
//!
//! The speed scaling $\gamma$ of eq. (18), applied per robot, slows only the robot that
//! saturates and breaks the rod; [`crate::sim::shared_gamma`] applies the smallest $\gamma$ to
//! both, which keeps the ratio of eq. (28) and so the rod.

use std::sync::Arc;

use nalgebra::{Matrix2, Vector2};

use crate::error::{finite, Error, Result};
use crate::path::{wrap_angle, CircularArc, Composite, Path};
use crate::robot::rotation;
use crate::timing::PiecewiseSpeed;

/// The two ends of the rod: robot 1 at `first`, robot 2 at `second`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodPose {
    /// Robot 1's CoM.
    pub first: Vector2<f64>,
    /// Robot 2's CoM.
    pub second: Vector2<f64>,
}

impl RodPose {
    /// The rod's centre.
    pub fn centre(&self) -> Vector2<f64> {
        0.5 * (self.first + self.second)
    }
    /// The rod's direction angle, from robot 1 to robot 2.
    pub fn angle(&self) -> f64 {
        let d = self.second - self.first;
        d.y.atan2(d.x)
    }
    /// The rod's length.
    pub fn length(&self) -> f64 {
        (self.second - self.first).norm()
    }
    /// The rod rotated by `angle` about `pole`.
    pub fn rotated(&self, pole: Vector2<f64>, angle: f64) -> RodPose {
        RodPose {
            first: rotate_about(self.first, pole, angle),
            second: rotate_about(self.second, pole, angle),
        }
    }
}

/// `p` rotated by `angle` (counter-clockwise) about `pole`.
pub fn rotate_about(p: Vector2<f64>, pole: Vector2<f64>, angle: f64) -> Vector2<f64> {
    pole + rotation(angle) * (p - pole)
}

/// A rotation about a pole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoleRotation {
    /// The pole.
    pub pole: Vector2<f64>,
    /// The signed rotation angle (counter-clockwise positive), in $(-\pi, \pi]$.
    pub angle: f64,
}

/// The pole of the displacement taking the rod from `start` to `end` (eq. 26, with the sign
/// convention that maps `start` onto `end`).
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite coordinate, [`Error::OutOfRange`] when the two rod
/// lengths differ (not a rigid displacement, relative tolerance 1e-9) or when the displacement
/// is a pure translation (no rotation: the pole is at infinity).
pub fn pole(start: RodPose, end: RodPose) -> Result<PoleRotation> {
    for v in [start.first, start.second, end.first, end.second] {
        finite("rod.x", v.x)?;
        finite("rod.y", v.y)?;
    }
    let (l0, l1) = (start.length(), end.length());
    if !((l0 - l1).abs() <= 1e-9 * l0.max(l1)) || l0 == 0.0 {
        return Err(Error::OutOfRange {
            field: "rod.end",
            range: "the start rod length",
            value: l1,
            note: " (a rigid displacement keeps the rod length)",
        });
    }
    let angle = wrap_angle(end.angle() - start.angle());
    if angle.abs() < 1e-12 {
        return Err(Error::OutOfRange {
            field: "rod.end",
            range: "a pose rotated from the start",
            value: angle,
            note: " (a pure translation has no pole)",
        });
    }
    let r = rotation(angle);
    let m = Matrix2::identity() - r;
    // det(I - R) = 2 (1 - cos angle) > 0 here.
    let inv = m.try_inverse().ok_or(Error::OutOfRange {
        field: "rod.end",
        range: "a pose rotated from the start",
        value: angle,
        note: "",
    })?;
    Ok(PoleRotation {
        pole: inv * (end.first - r * start.first),
        angle,
    })
}

/// Eq. (28): $V_2/V_1$ for robot positions `x1`, `x2` moving in directions `theta1`,
/// `theta2`, or `None` where the denominator vanishes (direction 2 perpendicular to the rod).
pub fn velocity_ratio(x1: Vector2<f64>, x2: Vector2<f64>, theta1: f64, theta2: f64) -> Option<f64> {
    let d = x2 - x1;
    let num = d.x * theta1.cos() + d.y * theta1.sin();
    let den = d.x * theta2.cos() + d.y * theta2.sin();
    if den.abs() <= 1e-12 * d.norm() {
        None
    } else {
        Some(num / den)
    }
}

/// The deviation of the robots' distance from the rod length, $|\thinspace \Vert X_1 - X_2\Vert  - L\thinspace |$.
pub fn rod_length_error(x1: Vector2<f64>, x2: Vector2<f64>, length: f64) -> f64 {
    ((x1 - x2).norm() - length).abs()
}

/// The largest rod-length error over two robots' simulation logs, tick by tick (while both
/// are still moving).
pub fn max_rod_error(first: &crate::sim::SimLog, second: &crate::sim::SimLog, length: f64) -> f64 {
    first
        .records
        .iter()
        .zip(&second.records)
        .map(|(a, b)| rod_length_error(a.pose.position(), b.pose.position(), length))
        .fold(0.0, f64::max)
}

/// A plan of two rotations, about `rotations[0].pole` then `rotations[1].pole`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoRotationPlan {
    /// The two rotations.
    pub rotations: [PoleRotation; 2],
    /// The rod at the start, at the switch and at the end.
    pub rods: [RodPose; 3],
}

impl TwoRotationPlan {
    /// The rod centre where the first rotation ends and the second begins.
    pub fn switch_point(&self) -> Vector2<f64> {
        self.rods[1].centre()
    }

    /// Robot `i`'s (0 or 1) path: an arc about each pole.
    ///
    /// # Errors
    /// Only if the plan is degenerate (a robot on a pole, a zero rotation).
    pub fn robot_path(&self, i: usize) -> Result<Composite> {
        let mut pieces: Vec<Box<dyn Path>> = vec![];
        for k in 0..2 {
            let rot = self.rotations[k];
            let p = if i == 0 {
                self.rods[k].first
            } else {
                self.rods[k].second
            };
            let e = p - rot.pole;
            pieces.push(Box::new(CircularArc::new(
                rot.pole,
                e.norm(),
                e.y.atan2(e.x),
                rot.angle,
            )?));
        }
        // Arcs meet up to rounding in the rotated endpoints.
        Composite::with_tolerance(pieces, 1e-9)
    }

    /// Each robot's distance from the pole, per rotation: `radii[k][i]`.
    pub fn radii(&self) -> [[f64; 2]; 2] {
        let mut out = [[0.0; 2]; 2];
        for (k, row) in out.iter_mut().enumerate() {
            let pole = self.rotations[k].pole;
            row[0] = (self.rods[k].first - pole).norm();
            row[1] = (self.rods[k].second - pole).norm();
        }
        out
    }

    /// The total angle turned, $|\varphi_1| + |\varphi_2|$: the range of the plan's common
    /// parameter.
    pub fn total_angle(&self) -> f64 {
        self.rotations[0].angle.abs() + self.rotations[1].angle.abs()
    }

    /// Robot `i`'s path arc length after turning the angle `p` (about the first pole, then the
    /// second), and its derivative: the common parameter of a shared warp
    /// ([`crate::refine::shared_time_optimal`]).
    pub fn arc_length_at_angle(&self, i: usize, p: f64) -> (f64, f64) {
        let radii = self.radii();
        let a1 = self.rotations[0].angle.abs();
        if p <= a1 {
            (radii[0][i] * p, radii[0][i])
        } else {
            (radii[0][i] * a1 + radii[1][i] * (p - a1), radii[1][i])
        }
    }

    /// Piecewise-constant speed laws that keep the rod rigid: in each rotation both robots turn
    /// at the same angular rate, the one farther from the pole at `max_speed` (the ratio of
    /// eq. 28 for a pure rotation).
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `max_speed`.
    pub fn speed_laws(&self, max_speed: f64) -> Result<[PiecewiseSpeed; 2]> {
        crate::error::positive("max_speed", max_speed)?;
        let radii = self.radii();
        let mut laws = vec![];
        for i in 0..2 {
            let mut breaks = vec![0.0];
            let mut speeds = vec![];
            for k in 0..2 {
                let omega = max_speed / radii[k][0].max(radii[k][1]);
                breaks.push(breaks[k] + radii[k][i] * self.rotations[k].angle.abs());
                speeds.push(omega * radii[k][i]);
            }
            laws.push(PiecewiseSpeed::new(breaks, speeds)?);
        }
        let second = laws.pop().ok_or(Error::ZeroLength { field: "plan" })?;
        let first = laws.pop().ok_or(Error::ZeroLength { field: "plan" })?;
        Ok([first, second])
    }
}

/// Both plans that take the rod from `start` so that its centre ends at `end_centre`, by a
/// rotation about `pole1` and then one about `pole2` (each by less than half a turn).
///
/// # Errors
/// [`Error::NotFinite`], and [`Error::OutOfRange`] when the two circles (about `pole1`
/// through the start centre, about `pole2` through the end centre) do not meet.
pub fn two_rotation_plans(
    start: RodPose,
    end_centre: Vector2<f64>,
    pole1: Vector2<f64>,
    pole2: Vector2<f64>,
) -> Result<[TwoRotationPlan; 2]> {
    for v in [start.first, start.second, end_centre, pole1, pole2] {
        finite("plan.x", v.x)?;
        finite("plan.y", v.y)?;
    }
    let c0 = start.centre();
    let r1 = (c0 - pole1).norm();
    let r2 = (end_centre - pole2).norm();
    let d = (pole2 - pole1).norm();
    if !(d > 0.0) || d > r1 + r2 || d < (r1 - r2).abs() {
        return Err(Error::OutOfRange {
            field: "plan.poles",
            range: "poles whose circles through the start and end centres meet",
            value: d,
            note: " (distance between the poles)",
        });
    }
    // Circle-circle intersection: foot a along the pole line, half-chord h.
    let a = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
    let h = (r1 * r1 - a * a).max(0.0).sqrt();
    let u = (pole2 - pole1) / d;
    let n = Vector2::new(-u.y, u.x);
    let foot = pole1 + u * a;
    let plan = |c1: Vector2<f64>| {
        let ang = |from: Vector2<f64>, to: Vector2<f64>| {
            wrap_angle(to.y.atan2(to.x) - from.y.atan2(from.x))
        };
        let a1 = ang(c0 - pole1, c1 - pole1);
        let mid = start.rotated(pole1, a1);
        let a2 = ang(mid.centre() - pole2, end_centre - pole2);
        TwoRotationPlan {
            rotations: [
                PoleRotation {
                    pole: pole1,
                    angle: a1,
                },
                PoleRotation {
                    pole: pole2,
                    angle: a2,
                },
            ],
            rods: [start, mid, mid.rotated(pole2, a2)],
        }
    };
    Ok([plan(foot + n * h), plan(foot - n * h)])
}

/// Shares the robot paths of a plan as trait objects.
///
/// # Errors
/// As [`TwoRotationPlan::robot_path`].
pub fn plan_paths(plan: &TwoRotationPlan) -> Result<[Arc<dyn Path>; 2]> {
    Ok([Arc::new(plan.robot_path(0)?), Arc::new(plan.robot_path(1)?)])
}
