//! Compatibility of a trajectory with the wheel-speed limit: heading-independent, by
//! Theorems I and II (eqs. 3 and 14), and exact along a closed loop
//! ([`ClosedLoopGeometry::check`]).
//!
//! With peak speed $\hat v = \max_t \Vert (\dot x_d, \dot y_d)\Vert $:
//! - $\hat v$ below the sufficient bound (Theorem II's $U_m\sigma_{\min}$, strict as printed, or
//!   the tight disc $r U_m\sin\phi$, closed) means **compatible**: every desired velocity is
//!   admissible whatever the heading;
//! - $\hat v > \sqrt2 U_m\sigma_{\max}$ (Theorem I) means **incompatible**: at the peak no
//!   heading admits the velocity;
//! - in between the verdict needs the heading the robot will actually have, which the
//!   closed-loop geometry supplies.
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use diffdrive_refine::prelude::*;
//! use diffdrive_refine::compatibility::{SufficientBound, Verdict, check_compatibility};
//! use nalgebra::Vector2;
//! let path = Line::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0))?;
//! let traj = Trajectory::constant_speed(Arc::new(path), 0.35)?;
//! let set = ReachableSet::new(Robot::table_i(), 20.0)?;
//! assert!(matches!(check_compatibility(&traj, &set, SufficientBound::TheoremII),
//!                  Verdict::Compatible { .. }));
//! let set = ReachableSet::new(Robot::table_i(), 10.0)?;
//! assert!(matches!(check_compatibility(&traj, &set, SufficientBound::TightDisc),
//!                  Verdict::Incompatible { .. }));
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

mod rescale;

pub use rescale::{rescale_to_bound, ScaledTiming};

use serde::{Deserialize, Serialize};

use crate::geometry::ClosedLoopGeometry;
use crate::robot::{ReachableSet, SpeedBound};
use crate::timing::{SpeedLaw, SpeedPeak, Trajectory};

/// A sufficient, heading-independent speed bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SufficientBound {
    /// Theorem II as printed, $U_m\sigma_{\min}$ (strict inequality).
    TheoremII,
    /// The largest disc inside the reachable rhombus, $r U_m\sin\phi$ (tight).
    #[default]
    TightDisc,
}

impl From<SufficientBound> for SpeedBound {
    fn from(b: SufficientBound) -> Self {
        match b {
            SufficientBound::TheoremII => SpeedBound::TheoremII,
            SufficientBound::TightDisc => SpeedBound::TightDisc,
        }
    }
}

/// The heading-independent verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Every desired velocity is admissible at every heading.
    Compatible {
        /// The trajectory's fastest point.
        peak: SpeedPeak,
        /// Which sufficient bound was used.
        bound: SufficientBound,
        /// Its value (m/s).
        limit: f64,
    },
    /// At the peak no heading admits the desired velocity (Theorem I).
    Incompatible {
        /// The trajectory's fastest point: where (t, s) the limit is exceeded most.
        peak: SpeedPeak,
        /// The Theorem I bound (m/s).
        limit: f64,
        /// By how much the peak exceeds it (m/s).
        excess: f64,
    },
    /// Between the two bounds: decided only with the heading profile.
    Undetermined {
        /// The trajectory's fastest point.
        peak: SpeedPeak,
        /// The sufficient bound used and its value.
        sufficient: (SufficientBound, f64),
        /// The Theorem I bound.
        necessary: f64,
    },
}

/// The heading-independent compatibility verdict for `trajectory` under `set`'s limit.
pub fn check_compatibility(
    trajectory: &Trajectory,
    set: &ReachableSet,
    bound: SufficientBound,
) -> Verdict {
    let peak = trajectory.timing().max_speed();
    let sufficient = set.bound(bound.into());
    let necessary = set.bound(SpeedBound::TheoremI);
    let below = match bound {
        SufficientBound::TheoremII => peak.speed < sufficient,
        SufficientBound::TightDisc => peak.speed <= sufficient,
    };
    if below {
        Verdict::Compatible {
            peak,
            bound,
            limit: sufficient,
        }
    } else if peak.speed > necessary {
        Verdict::Incompatible {
            peak,
            limit: necessary,
            excess: peak.speed - necessary,
        }
    } else {
        Verdict::Undetermined {
            peak,
            sufficient: (bound, sufficient),
            necessary,
        }
    }
}

/// The heading-aware check lives with the other compatibility tests; it needs the heading the
/// robot will have, which only the closed loop knows.
impl ClosedLoopGeometry {
    /// The exact, heading-aware compatibility of a speed law with the wheel limit along this
    /// closed loop: the largest wheel speed over the integration nodes and the midpoints
    /// between them.
    pub fn check(&self, law: &SpeedLaw, set: &ReachableSet) -> HeadingAwareVerdict {
        let mut worst = HeadingAwareVerdict {
            admissible: true,
            sigma: 0.0,
            s: 0.0,
            max_wheel_speed: 0.0,
            margin: set.wheel_speed_limit(),
        };
        let nodes: Vec<f64> = self.node_distances().collect();
        for w in nodes.windows(2) {
            for sigma in [w[0], 0.5 * (w[0] + w[1]), w[1]] {
                let smp = self.sample(sigma);
                let u = law.open_loop_speed(smp.s, smp.sigma) * self.wheel_path(&smp).max_rate();
                if u > worst.max_wheel_speed {
                    worst.max_wheel_speed = u;
                    worst.sigma = sigma;
                    worst.s = smp.s;
                }
            }
        }
        worst.margin = set.wheel_speed_limit() - worst.max_wheel_speed;
        worst.admissible = worst.margin >= 0.0;
        worst
    }
}

/// The heading-aware verdict of [`ClosedLoopGeometry::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingAwareVerdict {
    /// Whether every wheel speed stays within the limit.
    pub admissible: bool,
    /// Travelled distance of the worst point.
    pub sigma: f64,
    /// Path arc length (of the projection) at the worst point.
    pub s: f64,
    /// The largest wheel speed $\max|u_i|$ along the closed loop.
    pub max_wheel_speed: f64,
    /// $U_m - \max|u_i|$: negative when the limit is exceeded.
    pub margin: f64,
}
