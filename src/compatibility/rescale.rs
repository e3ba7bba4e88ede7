//! Global time rescaling, eq. (15), done as the text intends.
//!
//! The Remark after Theorem II wants a trajectory with "geometric properties identical to
//! the original" whose "temporal aspects are scaled". As printed, eq. (15) multiplies the
//! *positions* $(x_d, y_d)$ by $k = U_m\sigma_{\min}/\max_t\Vert \dot\Sigma\Vert $: that shrinks the
//! path towards the origin (a different geometry) and scales the speed only as a side effect.
//! The intended operation is a time scaling,
//! $$\Sigma^\prime(t) = \Sigma(k t), \qquad \Vert \dot\Sigma^\prime(t)\Vert  = k\thinspace \Vert \dot\Sigma(k t)\Vert ,$$
//! which keeps the path and makes the new peak speed exactly the bound. The bound may be
//! Theorem II's (the paper's) or the tight disc. With $k > 1$ (a trajectory slower than the
//! bound everywhere) the same formula speeds it up to the bound.
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use diffdrive_refine::prelude::*;
//! use diffdrive_refine::{compatibility::{SufficientBound, rescale_to_bound}, robot::SpeedBound};
//! use nalgebra::Vector2;
//! let path = Line::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0))?;
//! let traj = Trajectory::constant_speed(Arc::new(path), 0.35)?;
//! let set = ReachableSet::new(Robot::table_i(), 10.0)?;
//! let slow = rescale_to_bound(&traj, &set, SufficientBound::TheoremII)?;
//! assert!((slow.timing().max_speed().speed - set.bound(SpeedBound::TheoremII)).abs() < 1e-12);
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

use std::sync::Arc;

use crate::compatibility::SufficientBound;
use crate::error::{positive, Result};
use crate::robot::ReachableSet;
use crate::timing::{SpeedPeak, TimingLaw, Trajectory};

/// A timing law run $k$ times faster: $S^\prime(t) = S(k t)$.
#[derive(Debug, Clone)]
pub struct ScaledTiming {
    inner: Arc<dyn TimingLaw>,
    k: f64,
}

impl ScaledTiming {
    /// `inner` run `k` times faster (`k < 1` slows it down).
    ///
    /// # Errors
    /// [`crate::Error::NotFinite`] or [`crate::Error::NotPositive`] for `k`.
    pub fn new(inner: Arc<dyn TimingLaw>, k: f64) -> Result<Self> {
        positive("k", k)?;
        Ok(ScaledTiming { inner, k })
    }

    /// The factor $k$.
    pub fn factor(&self) -> f64 {
        self.k
    }
}

impl TimingLaw for ScaledTiming {
    fn duration(&self) -> f64 {
        self.inner.duration() / self.k
    }
    fn arc_length(&self, t: f64) -> f64 {
        self.inner.arc_length(self.k * t)
    }
    fn speed(&self, t: f64) -> f64 {
        self.k * self.inner.speed(self.k * t)
    }
    fn time_at(&self, s: f64) -> f64 {
        self.inner.time_at(s) / self.k
    }
    fn max_speed(&self) -> SpeedPeak {
        let p = self.inner.max_speed();
        SpeedPeak {
            speed: self.k * p.speed,
            t: p.t / self.k,
            s: p.s,
        }
    }
    fn total_arc_length(&self) -> f64 {
        self.inner.total_arc_length()
    }
}

/// Eq. (15) as a time scaling: the same path, with the timing scaled by
/// $k = \text{bound}/\max_t\Vert \dot\Sigma\Vert $ so that the new peak speed is the bound.
///
/// # Errors
/// [`crate::Error::NotPositive`] when the trajectory's peak speed is zero.
pub fn rescale_to_bound(
    trajectory: &Trajectory,
    set: &ReachableSet,
    bound: SufficientBound,
) -> Result<Trajectory> {
    let peak = positive("peak speed", trajectory.timing().max_speed().speed)?;
    let limit = set.bound(bound.into());
    let mut k = limit / peak;
    // Rounding may leave k * peak one ulp above the bound, which a closed bound would reject.
    while k * peak > limit {
        k = k.next_down();
    }
    let scaled = ScaledTiming::new(trajectory.timing().clone(), k)?;
    trajectory.with_timing(Arc::new(scaled))
}
