//! Heading-independent compatibility of a trajectory with the wheel-speed limit:
//! Theorems I and II (eqs. 3 and 14).
//!
//! With peak speed $\hat v = \max_t \|(\dot x_d, \dot y_d)\|$:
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
//! use diffdrive_refine::*;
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

use serde::{Deserialize, Serialize};

use crate::reachable::{ReachableSet, SpeedBound};
use crate::timing::{SpeedPeak, Trajectory};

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
