//! The direction law of the Theorem III controller, eqs. (16)-(17), shared by the
//! closed-loop geometry and the controller.
//!
//! The controller commands the CoM velocity $v\thinspace (\cos\theta_c, \sin\theta_c)$ with
//! $$\theta_c = \theta_t - \eta\thinspace \operatorname{sw}(G),$$
//! where $G$ is the signed lateral offset of the CoM from the path (positive on the left;
//! it generalises $G_\Sigma = y - h(x)$ of eq. (16) to any path) and $\theta_t$ the tangent
//! angle at the closest point. With $\operatorname{sw} = \operatorname{sgn}$ (the paper's
//! choice) $\dot V = -v\sin\eta\thinspace |G|$ for $V = G^2/2$ (eq. 23), so the CoM reaches the path in
//! finite distance, and then chatters: the direction alternates $\theta_t \pm \eta$ at the
//! control rate, the progress along the path drops to $v\cos\eta$ and the lateral component
//! raises the wheel speeds. The boundary layer $\operatorname{sw}(G) = \operatorname{sat}(G/\varepsilon)$
//! removes the chattering at the price of an exponential (not finite) approach inside the
//! layer $|G| < \varepsilon$.

use serde::{Deserialize, Serialize};

use crate::error::{finite, Error, Result};
use crate::path::Projection;

/// Position of the centre of mass and heading.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// $X$ (m).
    pub x: f64,
    /// $Y$ (m).
    pub y: f64,
    /// Heading $\beta$ (rad).
    pub heading: f64,
}

impl Pose {
    /// A pose.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a non-finite coordinate.
    pub fn new(x: f64, y: f64, heading: f64) -> Result<Self> {
        finite("start.position.x", x)?;
        finite("start.position.y", y)?;
        finite("start.heading", heading)?;
        Ok(Pose { x, y, heading })
    }

    /// The position as a vector.
    pub fn position(&self) -> nalgebra::Vector2<f64> {
        nalgebra::Vector2::new(self.x, self.y)
    }
}

/// The switching function of the direction law.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Switching {
    /// $\operatorname{sgn}(G)$, the paper's law: finite-distance convergence, then chattering.
    #[default]
    Sign,
    /// $\operatorname{sat}(G/\varepsilon)$ with the layer half-width $\varepsilon$ (m).
    BoundaryLayer(f64),
}

/// Settings of the direction law.
///
/// # Examples
/// ```
/// use diffdrive_refine::steering::{SteeringSettings, Switching};
/// let s = SteeringSettings::default();
/// assert_eq!(s.eta, 0.3);
/// assert_eq!(s.switching, Switching::Sign);
/// assert!(SteeringSettings { eta: 2.0, ..s }.validate().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringSettings {
    /// The approach angle $\eta$ (rad), in $(0, \pi/2)$: larger converges faster but costs
    /// more lateral motion, hence larger wheel speeds. Default 0.3.
    pub eta: f64,
    /// The switching function. Default [`Switching::Sign`], the paper's.
    pub switching: Switching,
}

impl Default for SteeringSettings {
    fn default() -> Self {
        SteeringSettings {
            eta: 0.3,
            switching: Switching::Sign,
        }
    }
}

impl SteeringSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for $\eta \notin (0, \pi/2)$, [`Error::NotPositive`] for a
    /// boundary layer that is not positive.
    pub fn validate(&self) -> Result<()> {
        finite("controller.eta", self.eta)?;
        if self.eta <= 0.0 || self.eta >= std::f64::consts::FRAC_PI_2 {
            return Err(Error::OutOfRange {
                field: "controller.eta",
                range: "(0, pi/2)",
                value: self.eta,
                note: " (at pi/2 the robot no longer progresses along the path)",
            });
        }
        if let Switching::BoundaryLayer(eps) = self.switching {
            crate::error::scale("controller.switching.boundary_layer", eps)?;
        }
        Ok(())
    }

    /// The switching value $\operatorname{sw}(G) \in [-1, 1]$.
    ///
    /// The sign law takes $\operatorname{sgn}(0) = +1$: a robot exactly on the path (a start
    /// on an axis-aligned line, say) then chatters at once, as the sliding the closed-loop
    /// geometry models it by, instead of gliding along the tangent with full progress while
    /// the geometry expects $\cos\eta$ per metre travelled.
    pub fn switch(&self, offset: f64) -> f64 {
        match self.switching {
            Switching::Sign => {
                if offset < 0.0 {
                    -1.0
                } else {
                    1.0
                }
            }
            Switching::BoundaryLayer(eps) => (offset / eps).clamp(-1.0, 1.0),
        }
    }

    /// The commanded direction $\theta_c = \theta_t - \eta\thinspace \operatorname{sw}(G)$ for a projection.
    pub fn direction(&self, projection: &Projection) -> f64 {
        projection.tangent_angle - self.eta * self.switch(projection.offset)
    }
}
