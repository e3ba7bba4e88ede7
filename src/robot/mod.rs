//! The differential-drive robot with wheel angular speeds as inputs, eq. (1).
//!
//! State $q = (X, Y, \beta)$: centre of mass (CoM) and heading. Inputs $u = (u_L, u_R)$,
//! the wheel angular speeds. Geometry: wheel radius $r$, distance $L$ from the CoM to each
//! wheel contact point, and the angle $\phi$ between that line and the axle; the wheel
//! separation is derived, $d = 2 L \cos\phi$ (Table I's $d = 0.0808$ holds only with
//! $\phi = 0.63$ in radians).
//!
//! In the body frame the CoM velocity is
//! $$v_{\text{fwd}} = \tfrac r2 (u_L + u_R), \qquad v_{\text{lat}} = \tfrac{r\tan\phi}{2}(u_L - u_R),
//! \qquad \dot\beta = \tfrac rd (u_R - u_L),$$
//! so $B_V(\beta) = R(\beta)\thinspace M$ with $M = \tfrac r2\begin{bmatrix}1 & 1\\ \tan\phi & -\tan\phi\end{bmatrix}$,
//! which is the paper's eq. (4) after substituting $d = 2L\cos\phi$, and
//! $B_V(\beta)^{-1} = M^{-1} R(-\beta)$ with
//! $M^{-1} = \tfrac 1r\begin{bmatrix}1 & 1/\tan\phi\\ 1 & -1/\tan\phi\end{bmatrix}$.
//! $B_V$ is invertible iff $\phi \in (0, \pi/2)$: at $\phi = 0$ the CoM sits on the axle and
//! cannot move sideways, so no trajectory would be compatible.
//!
//! # Singular values, eqs. (10)-(13)
//! Because $R(\beta)$ is orthogonal the singular values are those of $M$,
//! $\lbrace  r/\sqrt2,\; r\tan\phi/\sqrt2 \rbrace $, independent of $\beta$ (eq. 10). The input direction
//! $(1,1)/\sqrt2$ maps onto the heading $(\cos\beta, \sin\beta)$ with gain $r/\sqrt2$, and
//! $(1,-1)/\sqrt2$ onto the lateral direction $(-\sin\beta, \cos\beta)$ with gain
//! $r\tan\phi/\sqrt2$ (eqs. 11, 13). Which of the two is the largest depends on $\phi$: the
//! paper's Lemma 1 assumes $\phi < 45°$; for $\phi > 45°$ the roles swap, and
//! [`Robot::singular_directions`] returns them in the right order.

mod reachable;

pub use reachable::{ReachableSet, SpeedBound};

use nalgebra::{Matrix2, Matrix3x2, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Geometry of a differential-drive robot (Fig. 1 of the paper).
///
/// # Examples
/// ```
/// use diffdrive_refine::robot::Robot;
/// let robot = Robot::new(0.0346, 0.05, 0.63)?;
/// assert!((robot.wheel_separation() - 0.080803).abs() < 1e-6);
/// assert!(Robot::new(0.0346, 0.05, 0.0).is_err()); // phi = 0 makes B_V singular
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RobotSpec", into = "RobotSpec")]
pub struct Robot {
    r: f64,
    l: f64,
    phi: f64,
    tan_phi: f64,
    /// $L\sin\phi$, read in every sample of the refiner's dense resampling.
    axle_offset: f64,
}

/// The plain fields of a [`Robot`], as stored in files; converted with validation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Wheel radius r in metres.
    pub wheel_radius: f64,
    /// Distance L from the centre of mass to each wheel contact point, in metres.
    pub com_distance: f64,
    /// Angle phi between the CoM-to-wheel line and the axle, in radians.
    pub phi: f64,
}

impl TryFrom<RobotSpec> for Robot {
    type Error = Error;
    fn try_from(s: RobotSpec) -> Result<Self> {
        Robot::new(s.wheel_radius, s.com_distance, s.phi)
    }
}

impl From<Robot> for RobotSpec {
    fn from(r: Robot) -> Self {
        RobotSpec {
            wheel_radius: r.r,
            com_distance: r.l,
            phi: r.phi,
        }
    }
}

/// Singular values of $B_V(\beta)$ (eq. 10); they do not depend on the heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularValues {
    /// The largest, $\max(r, r\tan\phi)/\sqrt2$.
    pub max: f64,
    /// The smallest, $\min(r, r\tan\phi)/\sqrt2$.
    pub min: f64,
}

/// Unit input and output singular directions of $B_V(\beta)$ (eqs. 11 and 13).
///
/// `B_V(beta) * input_max = max * output_max`, and likewise for the minimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularDirections {
    /// Input (wheel-space) direction of the largest gain.
    pub input_max: Vector2<f64>,
    /// Output (world-velocity) direction of the largest gain.
    pub output_max: Vector2<f64>,
    /// Input direction of the smallest gain.
    pub input_min: Vector2<f64>,
    /// Output direction of the smallest gain.
    pub output_min: Vector2<f64>,
}

/// Wheel angular speeds (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelSpeeds {
    /// Left wheel, $u_L$.
    pub left: f64,
    /// Right wheel, $u_R$.
    pub right: f64,
}

impl WheelSpeeds {
    /// The larger magnitude of the two, $\max(|u_L|, |u_R|)$.
    pub fn max_abs(&self) -> f64 {
        self.left.abs().max(self.right.abs())
    }

    /// Both speeds multiplied by `k`.
    pub fn scaled(&self, k: f64) -> Self {
        WheelSpeeds {
            left: k * self.left,
            right: k * self.right,
        }
    }
}

const SQRT_2: f64 = std::f64::consts::SQRT_2;

/// The smallest $\phi$ (rad) a robot may have: below it the CoM is on the axle to rounding,
/// and the lateral cost $1/\tan\phi$ overflows the wheel speeds it multiplies.
pub const MIN_PHI: f64 = 1e-6;

impl Robot {
    /// A robot from wheel radius `r`, CoM-to-wheel distance `l` and angle `phi` (radians).
    ///
    /// # Errors
    /// [`Error::NotFinite`] or [`Error::NotPositive`] for `r` or `l`, [`Error::OutOfRange`]
    /// for either outside [`ROBOT_LENGTH_RANGE`](crate::error::ROBOT_LENGTH_RANGE), and
    /// for `phi` outside $(0, \pi/2)$ (at 0 the matrix $B_V$ is singular,
    /// at $\pi/2$ the wheels coincide).
    pub fn new(r: f64, l: f64, phi: f64) -> Result<Self> {
        crate::error::robot_length("wheel_radius", r)?;
        crate::error::robot_length("com_distance", l)?;
        crate::error::finite("phi", phi)?;
        if !(MIN_PHI..std::f64::consts::FRAC_PI_2).contains(&phi) {
            return Err(Error::OutOfRange {
                field: "phi",
                range: "(0, pi/2)",
                value: phi,
                note: if phi == 0.0 {
                    " (phi = 0 puts the CoM on the axle and makes B_V singular)"
                } else if phi > 0.0 && phi < MIN_PHI {
                    " (below 1e-6 rad the CoM is on the axle to rounding: B_V is singular and the lateral cost 1/tan(phi) overflows the wheel speeds)"
                } else {
                    ""
                },
            });
        }
        Ok(Robot {
            r,
            l,
            phi,
            tan_phi: phi.tan(),
            axle_offset: l * phi.sin(),
        })
    }

    /// A robot from what a user measures: the wheel radius, the track width $w$ (the distance
    /// between the wheels' contact points) and the distance $a$ of the controlled point (the
    /// paper's CoM) ahead of the axle's midpoint. The point lies at $L$ from each wheel
    /// contact, at the angle $\phi$ to the axle:
    /// $$L = \sqrt{(w/2)^2 + a^2}, \qquad \phi = \operatorname{atan2}(a, w/2).$$
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::robot::Robot;
    /// let r = Robot::from_dimensions(0.0346, 0.08, 0.03)?;
    /// assert!((r.com_distance() - 0.05).abs() < 1e-15);
    /// assert!((r.phi() - (0.03f64).atan2(0.04)).abs() < 1e-15);
    /// # Ok::<(), diffdrive_refine::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotFinite`] or [`Error::NotPositive`] (or out of the accepted scales) for
    /// `wheel_radius`, `track_width` or `point_ahead`.
    pub fn from_dimensions(wheel_radius: f64, track_width: f64, point_ahead: f64) -> Result<Self> {
        crate::error::robot_length("track_width", track_width)?;
        crate::error::robot_length("point_ahead", point_ahead)?;
        let half = 0.5 * track_width;
        Robot::new(
            wheel_radius,
            half.hypot(point_ahead),
            point_ahead.atan2(half),
        )
    }

    /// The robot of Table I: r = 0.0346 m, L = 0.05 m, phi = 0.63 rad.
    pub fn table_i() -> Self {
        Robot {
            r: 0.0346,
            l: 0.05,
            phi: 0.63,
            tan_phi: 0.63f64.tan(),
            axle_offset: 0.05 * 0.63f64.sin(),
        }
    }

    /// Wheel radius r (m).
    pub fn wheel_radius(&self) -> f64 {
        self.r
    }

    /// Distance L from the CoM to each wheel contact (m).
    pub fn com_distance(&self) -> f64 {
        self.l
    }

    /// Angle phi between the CoM-to-wheel line and the axle (rad).
    pub fn phi(&self) -> f64 {
        self.phi
    }

    /// Wheel separation $d = 2 L \cos\phi$ (m).
    pub fn wheel_separation(&self) -> f64 {
        2.0 * self.l * self.phi.cos()
    }

    /// Distance $L\sin\phi$ from the axle to the CoM (the CoM sits behind the axle).
    pub fn axle_offset(&self) -> f64 {
        self.axle_offset
    }

    fn m(&self) -> Matrix2<f64> {
        let h = 0.5 * self.r;
        Matrix2::new(h, h, h * self.tan_phi, -h * self.tan_phi)
    }

    /// The full input matrix $B(\beta)$ of eq. (1): $\dot q = B(\beta) u$.
    pub fn b(&self, beta: f64) -> Matrix3x2<f64> {
        let bv = self.b_v(beta);
        let w = self.r / self.wheel_separation();
        Matrix3x2::new(bv[(0, 0)], bv[(0, 1)], bv[(1, 0)], bv[(1, 1)], -w, w)
    }

    /// The CoM velocity block $B_V(\beta)$ of eq. (4).
    pub fn b_v(&self, beta: f64) -> Matrix2<f64> {
        rotation(beta) * self.m()
    }

    /// $B_V(\beta)^{-1}$ in closed form, $M^{-1} R(-\beta)$.
    pub fn b_v_inv(&self, beta: f64) -> Matrix2<f64> {
        let k = 1.0 / self.r;
        let c = k / self.tan_phi;
        Matrix2::new(k, c, k, -c) * rotation(-beta)
    }

    /// Singular values of $B_V$ (eq. 10), independent of the heading.
    pub fn singular_values(&self) -> SingularValues {
        let a = self.r / SQRT_2;
        let b = self.r * self.tan_phi / SQRT_2;
        SingularValues {
            max: a.max(b),
            min: a.min(b),
        }
    }

    /// Singular directions (eqs. 11, 13), correct on both sides of $\phi = 45°$.
    pub fn singular_directions(&self, beta: f64) -> SingularDirections {
        let along_in = Vector2::new(1.0, 1.0) / SQRT_2;
        let across_in = Vector2::new(1.0, -1.0) / SQRT_2;
        let (s, c) = beta.sin_cos();
        let along_out = Vector2::new(c, s);
        let across_out = Vector2::new(-s, c);
        if self.tan_phi <= 1.0 {
            SingularDirections {
                input_max: along_in,
                output_max: along_out,
                input_min: across_in,
                output_min: across_out,
            }
        } else {
            SingularDirections {
                input_max: across_in,
                output_max: across_out,
                input_min: along_in,
                output_min: along_out,
            }
        }
    }

    /// Wheel speeds that give the CoM the world velocity `v` at heading `beta`,
    /// $u = B_V(\beta)^{-1} v$.
    pub fn wheel_speeds(&self, beta: f64, v: Vector2<f64>) -> WheelSpeeds {
        let (s, c) = beta.sin_cos();
        let fwd = c * v.x + s * v.y;
        let lat = -s * v.x + c * v.y;
        let lat = lat / self.tan_phi;
        WheelSpeeds {
            left: (fwd + lat) / self.r,
            right: (fwd - lat) / self.r,
        }
    }

    /// World CoM velocity and heading rate produced by wheel speeds `u` at heading `beta`,
    /// $\dot q = B(\beta) u$, as `(velocity, beta_dot)`.
    pub fn velocity(&self, beta: f64, u: WheelSpeeds) -> (Vector2<f64>, f64) {
        let v = self.b_v(beta) * Vector2::new(u.left, u.right);
        (v, self.r / self.wheel_separation() * (u.right - u.left))
    }

    /// $1/\tan\phi$, the cost of lateral CoM motion relative to forward motion.
    pub(crate) fn lateral_cost(&self) -> f64 {
        1.0 / self.tan_phi
    }
}

/// The planar rotation matrix $R(\theta)$.
pub fn rotation(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -s, s, c)
}
