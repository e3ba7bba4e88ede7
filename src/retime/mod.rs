//! Online re-timing: the time-optimal law for the rest of the path, from the robot's current
//! travelled distance and speed, under changed limits, speed zones and stop requests, at
//! control rate; or, with [`Goal::Schedule`], the minimal warp of a schedule from the robot's
//! state and the time on the schedule's clock (the interior point of the refiner's warp,
//! started at the robot's speed, from the time-optimal law the pass gives).
//!
//! # Why it is cheap
//! The closed-loop geometry does not depend on the timing, so neither do the wheel path
//! $q^\prime(\sigma)$, $q^{\prime\prime}(\sigma)$ at the grid nodes nor the rows of the stages: a [`Retimer`]
//! keeps them from its [`Refiner`](crate::refine::Refiner). A change alters only numbers the stages are scaled by:
//! - a wheel-speed limit $U^\prime_m$ scales the node bound $\bar b_i = (U^\prime_m / \max_k |q^\prime_k|)^2$,
//!   an acceleration limit $A^\prime_m$ the stage's row bound (the rows $|a_k u + c_k x| \le A$ are
//!   linear in $A$);
//! - a speed zone $\dot\sigma \le v_z$ caps $\bar b_i$ at $v_z^2$;
//! - a stop at node $k$ is the end condition $b_k = 0$ of the problem truncated at $k$;
//! - the current state is a fixed start $b_0 = \dot\sigma^2$ at the current distance, a node
//!   whose stage is sampled from the geometry (its rows at the start, the middle and the end
//!   of the partial segment up to the next grid node).
//!
//! The law is then the reachability pass of the refiner (backward controllable sets, greedy
//! forward pass, exact windows where a wheel nearly stops), so a re-time costs one O(N) pass
//! over the remaining nodes, into buffers allocated when the re-timer is built. A window
//! (a heading transient ahead) allocates its small problem.
//!
//! # Where a change takes effect
//! Each node's bound is the lowest that any limit in force on its two adjacent segments
//! gives, and each segment's acceleration bound the lowest in force on it, so a change that
//! falls between nodes is met on the whole segment it falls in (a raise waits for the next
//! node, a drop starts a node early).
//!
//! When the robot cannot meet a change where it is asked for (it is too fast to get under a
//! lowered limit in time, or to stop at the requested point within $A_m$), the re-timer does
//! not fail: it moves the change to the earliest node from which the robot can meet it, found
//! by bisection on that node (meeting a lowered limit later, or stopping later, is never
//! harder: the state that stopped at node $k$ can stay at rest at $k + 1$), and says so in
//! [`Retimed::limits_from`] and [`Retimed::stop`]. Limit changes and speed zones are moved
//! together (to one distance); the stop is placed after them.
//!
//! # Examples
//! ```
//! use std::sync::Arc;
//! use diffdrive_refine::prelude::*;
//! use diffdrive_refine::retime::LimitChange;
//! use nalgebra::Vector2;
//! let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0))?);
//! let geo = ClosedLoopGeometry::new(Robot::table_i(), path, Pose::new(0.0, 0.0, 0.0)?,
//!                                   SteeringSettings::default())?;
//! let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), RefineSettings::default())?;
//! let mut retimer = Retimer::new(&refiner)?;
//! let law = retimer.original().timing.clone();
//! // Halfway, the battery sags: the wheel-speed limit drops to 6 rad/s from there on.
//! let here = 2.0;
//! let state = RetimeState::new(here, law.speed_at(here));
//! let drop = [LimitChange { from: here, wheel_speed: 6.0, wheel_accel: None }];
//! let changes = Changes::default().with_limits(&drop);
//! let retimed = retimer.retime(state, &changes)?;
//! assert_eq!(retimed.nodes[0], here);
//! assert!(retimed.duration() > law.duration() - law.time_at(here));
//! // Or an operator asks for a stop at 3 m.
//! let stop = Changes::default().with_stop(3.0);
//! let retimed = retimer.retime(state, &stop)?;
//! assert!(retimed.stop.is_some_and(|s| s.at <= 3.0));
//! # Ok::<(), diffdrive_refine::Error>(())
//! ```

mod changes;
mod engine;
mod fleet;
mod piece;
mod retimer;
#[cfg(test)]
mod tests;

pub use changes::{Changes, Goal, LimitChange, Placement, RetimeState, Retimed, SpeedZone};
pub use fleet::SharedRetimer;
pub use retimer::{Retimer, Splice};
