//! The Theorem III path-following controller with the online speed scaling of eq. (18).
//!
//! Each tick:
//! 1. project the CoM onto the path (warm-started at the previous projection): offset $G$,
//!    tangent angle $\theta_t$, arc length $s$;
//! 2. direction $\theta_c = \theta_t - \eta\thinspace \operatorname{sw}(G)$ ([`SteeringSettings`]);
//! 3. speed $v$ from the [`SpeedLaw`]: by time (eq. 17), by the projection's arc length
//!    (eq. 18) or by the distance travelled (refined laws);
//! 4. $u_a = v\thinspace B_V(\beta)^{-1}(\cos\theta_c, \sin\theta_c)$ and, with a wheel limit,
//!    $\gamma = \min(1, U_m/\max_i|u_{a,i}|)$, $u = \gamma u_a$ (eq. 18). Without a limit
//!    $\gamma = 1$.
//!
//! The follower owns its state (projection hint, odometer), allocated once; a tick is a plain
//! function call that allocates nothing, fit for a real control loop.
//!
//! # Progress from the projection
//! A refined law is indexed by the distance $\sigma$ travelled along the closed-loop curve
//! ([`crate::geometry::ClosedLoopGeometry`]). The odometer $\sum \gamma v\thinspace dt$ measures the
//! sampled loop, whose sign law chatters about the sliding the curve models: over a long path
//! its distance drifts from the curve's in proportion to the distance, the law runs out that
//! far before the end, and its speeds, which
//! belong to places, are applied a little off their place (where the bound rises out of a
//! corner, above it). With [`PathFollower::set_progress`] the odometer is corrected every
//! tick from the projection: where the curve follows the path ($ds/d\sigma > 1/2$) and the
//! robot is where the curve says (offsets within a quarter of the relaxation length
//! $L\sin\phi$ plus two ticks of travel), one Newton step on $s(\sigma) = s_{proj}$,
//! limited to a twentieth of the tick's travel so that a wrong reading moves it little.
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use diffdrive_refine::prelude::*;
//! use diffdrive_refine::timing::{ConstantSpeed, SpeedLaw, SpeedSource};
//! use nalgebra::Vector2;
//! let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.0))?);
//! let law = SpeedLaw::new(Arc::new(ConstantSpeed::new(0.35, 3.0)?), SpeedSource::PathArcLength);
//! let mut follower = PathFollower::new(Robot::table_i(), path, SteeringSettings::default(),
//!                                      law, Some(10.0))?;
//! let cmd = follower.tick(0.0, &Pose::new(0.0, 0.05, 0.0)?, 1e-3);
//! assert!(cmd.gamma < 1.0 && cmd.u.max_abs() <= 10.0 * (1.0 + 1e-12));
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

use std::sync::Arc;

use nalgebra::Vector2;

use crate::error::{scale, Result};
use crate::geometry::Progress;
use crate::path::Path;
use crate::robot::{Robot, WheelSpeeds};
use crate::steering::{Pose, SteeringSettings};
use crate::timing::SpeedLaw;

/// One control command and what it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// The wheel speeds to apply, $u = \gamma u_a$.
    pub u: WheelSpeeds,
    /// The unscaled wheel speeds $u_a$.
    pub unscaled: WheelSpeeds,
    /// The scaling $\gamma \in (0, 1]$ of eq. (18).
    pub gamma: f64,
    /// The speed law's CoM speed $v$ before scaling.
    pub speed: f64,
    /// Commanded direction $\theta_c$.
    pub direction: f64,
    /// Signed lateral offset $G$.
    pub offset: f64,
    /// Arc length of the projection.
    pub s: f64,
}

impl Command {
    /// Replaces the scaling by `gamma` (e.g. a scaling shared by several robots).
    pub fn set_gamma(&mut self, gamma: f64) {
        self.gamma = gamma;
        self.u = self.unscaled.scaled(gamma);
    }
}

/// The Theorem III controller for one robot on one path.
#[derive(Debug, Clone)]
pub struct PathFollower {
    robot: Robot,
    path: Arc<dyn Path>,
    steering: SteeringSettings,
    law: SpeedLaw,
    limit: Option<f64>,
    /// Where the projection searches from, along the arc length: the last projection, and the
    /// path's start before the first (a loop's start is also its end).
    hint: f64,
    travel: f64,
    progress: Option<Progress>,
    /// The CoM speed of the last command ($\gamma v$), which bounds a progress correction.
    last_speed: f64,
}

impl PathFollower {
    /// A follower of `path` with speed law `law`; `wheel_limit` = `Some(Um)` turns on the
    /// scaling $\gamma$ of eq. (18), `None` applies $u_a$ as it is (eq. 17).
    ///
    /// # Errors
    /// Invalid steering settings, or a limit that is not a positive scale (as
    /// [`Limits::validate`](crate::refine::Limits::validate) checks one).
    pub fn new(
        robot: Robot,
        path: Arc<dyn Path>,
        steering: SteeringSettings,
        law: SpeedLaw,
        wheel_limit: Option<f64>,
    ) -> Result<Self> {
        steering.validate()?;
        if let Some(um) = wheel_limit {
            scale("wheel_speed", um)?;
        }
        Ok(PathFollower {
            robot,
            path,
            steering,
            law,
            limit: wheel_limit,
            hint: 0.0,
            travel: 0.0,
            progress: None,
            last_speed: 0.0,
        })
    }

    /// The command at time `t` for the measured pose, to be held for `dt`. Updates only the
    /// projection hint.
    pub fn command(&mut self, t: f64, pose: &Pose, dt: f64) -> Command {
        let pr = self.path.project(pose.position(), Some(self.hint));
        self.hint = pr.s;
        if let Some(p) = &mut self.progress {
            self.travel = p.correct(self.travel, &pr, self.last_speed, dt);
        }
        let direction = self.steering.direction(&pr);
        let speed = self.law.speed(t, pr.s, self.travel, dt);
        let (sn, cs) = direction.sin_cos();
        let unscaled = self
            .robot
            .wheel_speeds(pose.heading, Vector2::new(cs, sn) * speed);
        let peak = unscaled.max_abs();
        let gamma = match self.limit {
            Some(um) if peak > um => {
                // Eq. (18), rounded down where the product would round above the limit.
                let mut g = um / peak;
                while peak * g > um {
                    g = g.next_down();
                }
                g
            }
            _ => 1.0,
        };
        Command {
            u: unscaled.scaled(gamma),
            unscaled,
            gamma,
            speed,
            direction,
            offset: pr.offset,
            s: pr.s,
        }
    }

    /// Advances the odometer by the distance the CoM covers under `cmd` held for `dt`
    /// ($\gamma v\thinspace dt$: the CoM speed is constant while the wheel speeds are).
    pub fn advance(&mut self, cmd: &Command, dt: f64) {
        self.last_speed = cmd.gamma * cmd.speed;
        self.travel += self.last_speed * dt;
    }

    /// Corrects the odometer from the projection along `progress`'s curve each tick (see the
    /// module docs), for a law by distance travelled; `None` turns the correction off.
    pub fn set_progress(&mut self, progress: Option<Progress>) {
        self.progress = progress;
    }

    /// [`command`](Self::command) then [`advance`](Self::advance): one control tick.
    pub fn tick(&mut self, t: f64, pose: &Pose, dt: f64) -> Command {
        let cmd = self.command(t, pose, dt);
        self.advance(&cmd, dt);
        cmd
    }

    /// Whether the speed law has run out at time `t` for this command held over `dt` (see
    /// [`SpeedLaw::is_over`]).
    pub fn law_is_over(&self, t: f64, cmd: &Command, dt: f64) -> bool {
        self.law.is_over(t, cmd.s, self.travel, dt)
    }

    /// Replaces the speed law between ticks (a re-timed law, say). The odometer and the
    /// projection hint stay: a law by distance travelled goes on from where the robot is.
    pub fn set_law(&mut self, law: SpeedLaw) {
        self.law = law;
    }

    /// The speed law.
    pub fn law(&self) -> &SpeedLaw {
        &self.law
    }

    /// Replaces the wheel limit that $\gamma$ scales to (`None`: no scaling).
    ///
    /// # Errors
    /// A limit that is not a positive scale (as [`Limits::validate`](crate::refine::Limits::validate)
    /// checks one).
    pub fn set_wheel_limit(&mut self, wheel_limit: Option<f64>) -> Result<()> {
        if let Some(um) = wheel_limit {
            scale("wheel_speed", um)?;
        }
        self.limit = wheel_limit;
        Ok(())
    }

    /// Forgets the projection hint and the odometer (a new run from the path's start).
    pub fn reset(&mut self) {
        self.hint = 0.0;
        self.travel = 0.0;
        self.last_speed = 0.0;
        if let Some(p) = &mut self.progress {
            p.rewind();
        }
    }

    /// Distance travelled so far according to the odometer.
    pub fn travel(&self) -> f64 {
        self.travel
    }

    /// The path.
    pub fn path(&self) -> &Arc<dyn Path> {
        &self.path
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The wheel limit, when $\gamma$ is on.
    pub fn wheel_limit(&self) -> Option<f64> {
        self.limit
    }
}
