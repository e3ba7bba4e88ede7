//! The exact reachable velocity set and the bounds of Theorems I and II.
//!
//! The image of the input square $|u_L|, |u_R| \le U_m$ (eq. 2) under $B_V(\beta)$ is a
//! rhombus aligned with the body axes, with half-diagonal $r U_m$ along the heading and
//! $r U_m\tan\phi$ across it (Fig. 2 of the paper). A CoM velocity of speed $v$ in world
//! direction $\theta$ is therefore admissible at heading $\beta$ iff
//! $$ v\left(|\cos(\theta-\beta)| + \frac{|\sin(\theta-\beta)|}{\tan\phi}\right) \le r U_m .$$
//!
//! Heading-independent bounds on the speed $\Vert (\dot x_d, \dot y_d)\Vert $ of a trajectory:
//! - **Theorem I** (eq. 3, necessary): $v \le \sqrt2 U_m \sigma_{\max} = r U_m \max(1, \tan\phi)$,
//!   the rhombus's longest half-diagonal. Above it no heading admits the velocity. Tight.
//! - **Theorem II** (eq. 14, sufficient): $v < U_m \sigma_{\min}$. True but conservative: the
//!   largest disc inside the rhombus has radius
//! - **tight disc**: $r U_m \sin\phi$ (for the robot of Table I at $U_m = 20$: 0.4077 against the
//!   paper's 0.3568). Every velocity in it is admissible at every heading.
//!
//! # Examples
//! ```
//! use diffdrive_refine::robot::{ReachableSet, Robot, SpeedBound};
//! let set = ReachableSet::new(Robot::table_i(), 20.0)?;
//! assert!((set.bound(SpeedBound::TheoremII) - 0.35677).abs() < 1e-5);
//! assert!((set.bound(SpeedBound::TightDisc) - 0.40769).abs() < 1e-5);
//! // Along the heading the robot reaches r * Um.
//! assert!((set.max_speed(0.3, 0.3) - 0.0346 * 20.0).abs() < 1e-12);
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::error::{scale, Result};
use crate::robot::Robot;

/// Which heading-independent speed bound to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedBound {
    /// Theorem I, $\sqrt2 U_m\sigma_{\max}$: above it a velocity is admissible at no heading.
    TheoremI,
    /// Theorem II as printed, $U_m\sigma_{\min}$: below it a velocity is admissible at every heading.
    TheoremII,
    /// The largest disc inside the rhombus, $r U_m\sin\phi$: the tight sufficient bound.
    TightDisc,
}

/// The set of CoM velocities a robot reaches with $|u_i| \le U_m$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachableSet {
    robot: Robot,
    um: f64,
}

impl ReachableSet {
    /// The reachable set of `robot` under the wheel-speed limit `um` (rad/s).
    ///
    /// # Errors
    /// [`crate::Error::NotFinite`], [`crate::Error::NotPositive`] or
    /// [`crate::Error::OutOfRange`] (outside [`crate::error::SCALE_RANGE`], as every limit)
    /// for `um`.
    pub fn new(robot: Robot, um: f64) -> Result<Self> {
        scale("wheel_speed", um)?;
        Ok(ReachableSet { robot, um })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The wheel-speed limit $U_m$.
    pub fn wheel_speed_limit(&self) -> f64 {
        self.um
    }

    /// Whether the world velocity `v` is reachable at heading `beta` with $|u_i| \le U_m$.
    pub fn is_admissible(&self, beta: f64, v: Vector2<f64>) -> bool {
        self.robot.wheel_speeds(beta, v).max_abs() <= self.um
    }

    /// The largest admissible speed in world direction `theta` at heading `beta`: the distance
    /// from the origin to the rhombus boundary in that direction.
    pub fn max_speed(&self, beta: f64, theta: f64) -> f64 {
        self.robot.wheel_radius() * self.um / self.unit_cost(beta, theta)
    }

    /// $\max_i |u_i|$ per unit speed in direction `theta` at heading `beta`,
    /// $(|\cos(\theta-\beta)| + |\sin(\theta-\beta)|/\tan\phi)/r$ up to the factor $r$.
    fn unit_cost(&self, beta: f64, theta: f64) -> f64 {
        let (s, c) = (theta - beta).sin_cos();
        c.abs() + s.abs() * self.robot.lateral_cost()
    }

    /// A heading-independent speed bound.
    pub fn bound(&self, which: SpeedBound) -> f64 {
        let sv = self.robot.singular_values();
        match which {
            SpeedBound::TheoremI => std::f64::consts::SQRT_2 * self.um * sv.max,
            SpeedBound::TheoremII => self.um * sv.min,
            SpeedBound::TightDisc => self.robot.wheel_radius() * self.um * self.robot.phi().sin(),
        }
    }
}
