//! The [`SharedRetimer`]: one re-time of the common law of robots that move in step, and the
//! splice of one robot's loop after a push.

use std::sync::Arc;

use super::changes::{Changes, Goal, RetimeState, Retimed};
use super::engine::{Core, Schedule};
use super::piece::piece_until;
use super::retimer::Splice;
use crate::error::{finite, Error, Result, Why};
use crate::geometry::{ClosedLoopGeometry, GeometrySample, Progress};
use crate::path::Path;
use crate::refine::problem::SHARED_ROWS;
use crate::refine::settings::Limits;
use crate::refine::shared::{member_laws, SharedProblem};
use crate::refine::shared::{SharedMember, SharedRefined, SharedSettings};
use crate::refine::timing::RefinedTiming;
use crate::steering::Pose;

/// Re-times the shared law of several robots that move in step (a cooperative carry, see
/// [`shared_time_optimal`](crate::refine::shared_time_optimal)): one law of the common parameter $p$ for all of them, so that the
/// rod stays rigid; each robot follows its member law ([`SharedRetimer::member_laws`]).
///
/// The state, the changes and the stop are in the common parameter ($p$ and $\dot p$; for a
/// carrying plan, the rotation angle), the new wheel limits hold for every robot. The rows of
/// every member at the start are sampled from their closed loops (a few small allocations);
/// the rest is the one-robot [`Retimer`](crate::retime::Retimer)'s machinery. A pushed robot's
/// loop is spliced ([`SharedRetimer::splice`]) and the next re-time is the common law on it;
/// each robot's follower corrects its odometer along its own loop
/// ([`SharedRetimer::progress`]).
#[derive(Clone)]
pub struct SharedRetimer<'m, 'g> {
    problem: SharedProblem<'m, 'g>,
    original: SharedRefined,
    core: Core<SHARED_ROWS>,
    /// Each member's stored loop, shared with the followers that correct their progress
    /// along it.
    stored: Vec<Arc<ClosedLoopGeometry>>,
}

impl std::fmt::Debug for SharedRetimer<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedRetimer")
            .field("nodes", &self.problem.grid.len())
            .field("duration", &self.original.duration)
            .finish_non_exhaustive()
    }
}

impl<'m, 'g> SharedRetimer<'m, 'g> {
    /// Discretises and solves the shared warp once (as [`shared_time_optimal`](crate::refine::shared_time_optimal)) and keeps
    /// what re-timing needs.
    ///
    /// # Errors
    /// [`Error::Unsupported`] without an acceleration limit; as [`shared_time_optimal`](crate::refine::shared_time_optimal).
    pub fn new(
        members: &'m [SharedMember<'g>],
        p_end: f64,
        limits: Limits,
        settings: SharedSettings,
    ) -> Result<Self> {
        Self::with_goal(members, p_end, limits, settings, Goal::Fastest)
    }

    /// A shared re-timer whose laws minimise `goal`: with [`Goal::Schedule`] (a schedule of
    /// the common parameter) the original law is the minimal warp of the schedule (its times
    /// at the nodes and segment middles), and so is every re-time from the state's
    /// [`RetimeState::time`] on (without the smoothness term).
    ///
    /// # Errors
    /// As [`SharedRetimer::new`], and the minimal warp's solver errors.
    pub fn with_goal(
        members: &'m [SharedMember<'g>],
        p_end: f64,
        limits: Limits,
        settings: SharedSettings,
        goal: Goal,
    ) -> Result<Self> {
        if limits.wheel_accel.is_none() {
            return Err(Error::Unsupported {
                field: "limits.wheel_accel",
                why: Why::RetimeWithoutAccel,
            });
        }
        let problem = SharedProblem::new(members, p_end, limits, settings)?;
        let schedule = match &goal {
            Goal::Fastest => None,
            Goal::Schedule(law) => Some(law.as_ref()),
        };
        let (original, scales) = problem.solve(schedule)?;
        let ends = (0.0, problem.inflation_bound());
        let mut core = Core::new((&problem.disc.nodes, &problem.grid), &scales, limits, ends);
        if let Goal::Schedule(law) = goal {
            core.schedule = Some(Schedule {
                law,
                by_parameter: true,
                smoothness: 0.0,
            });
        }
        let stored = members
            .iter()
            .map(|m| Arc::new(m.geometry.clone()))
            .collect();
        Ok(SharedRetimer {
            problem,
            original,
            core,
            stored,
        })
    }

    /// The shared law for the goal (time-optimal as [`shared_time_optimal`](crate::refine::shared_time_optimal) gives it, or the minimal warp of the schedule).
    pub fn original(&self) -> &SharedRefined {
        &self.original
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.problem.limits
    }

    /// The law of the common parameter from `state` ($p$, $\dot p$) to the end (or the
    /// stop) under `changes` (time-optimal, or the minimal warp of the schedule), as [`Retimer::retime`](crate::retime::Retimer::retime); the robots' laws are
    /// [`SharedRetimer::member_laws`].
    ///
    /// # Errors
    /// As [`Retimer::retime`](crate::retime::Retimer::retime) (the fields named `state.travel` and `state.speed` are $p$ and
    /// $\dot p$), and a member's projection that does not move at the state.
    pub fn retime(&mut self, state: RetimeState, changes: &Changes<'_>) -> Result<Retimed<'_>> {
        let problem = &self.problem;
        // The core reads a start's bound at a unit wheel-speed limit, as one robot's samples
        // give it; the shared rows carry the margined limit.
        let um = problem.limits.margined().0;
        let mut point = |p: f64, window: (f64, f64)| {
            let mut st = problem.rows_at(p, window)?.stage;
            st.b_max /= um * um;
            Ok(st)
        };
        self.core.retime(state, changes, &mut point)
    }

    /// Splices in the closed loop of robot `member` from a measured `pose` (it was pushed off
    /// its predicted curve) at the common parameter `p`, where its odometer reads `travel`:
    /// the piece of closed loop from the pose along its `path` until it rejoins its stored
    /// loop, as [`Retimer::splice`](crate::retime::Retimer::splice) integrates it. The robot's
    /// projection may lead or lag its place in the formation after the push; on the piece its
    /// place is faded back, by a smoothstep in the common parameter, to the one the common
    /// parameter gives, which it has again from where the piece has rejoined (and at least
    /// three times the lead further on), so that the rod's robots are in step again there.
    /// The rows of every robot at the nodes on the piece are sampled again; the next
    /// [`retime`](Self::retime) re-times the common law for all of them on the spliced loop,
    /// and [`member_laws`](Self::member_laws) gives the pushed robot's law on it. `rejoin` in
    /// the answer is a common parameter, `delta` the pushed robot's travelled distance.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for a member or parameter outside the problem,
    /// [`Error::NotFinite`] for a `travel` or pose that is not finite, as
    /// [`ClosedLoopGeometry::new`](crate::geometry::ClosedLoopGeometry::new) for the piece,
    /// and [`Error::Infeasible`] where the spliced loop does not advance smoothly with the
    /// common parameter (the robot turned towards its path so that its projection stands
    /// still, or pushed so far along it that it would have to wait for the others).
    pub fn splice(
        &mut self,
        member: usize,
        path: &Arc<dyn Path>,
        (p, travel): (f64, f64),
        pose: Pose,
    ) -> Result<Splice> {
        self.problem.check_splice(member, p)?;
        let travel = finite("travel", travel)?;
        Pose::new(pose.x, pose.y, pose.heading)?;
        let hint = self.problem.member_sample(member, p)?.s;
        let here = path.project(pose.position(), Some(hint));
        let off = (pose.position() - here.point).norm();
        let stored = self.problem.member_geometry(member);
        let (piece, s_from, rejoin) =
            piece_until(stored, path, pose, (here.s, off), |_, _, x| Some(x))?;
        let done = self
            .problem
            .splice(member, (p, travel), (piece, (s_from, here.s), rejoin))?;
        self.core.splice(done.first, &done.stages, 0.0);
        Ok(Splice {
            rejoin: done.rejoin,
            delta: done.delta,
            nodes: done.nodes,
        })
    }

    /// The closed loop robot `member`'s law by travelled distance is indexed by, which
    /// corrects its follower's odometer from its projection
    /// ([`crate::controller::PathFollower::set_progress`]), as
    /// [`Retimer::progress`](crate::retime::Retimer::progress) does for one robot: each
    /// robot then stays at its own place in the formation, where an odometer alone drifts
    /// from the curve (the sampled loop's chattering travels a little farther than the
    /// curve's sliding), by a different amount for each robot.
    ///
    /// # Panics
    /// For a member outside the problem.
    pub fn progress(&self, member: usize) -> Progress {
        let p = Progress::new(self.stored[member].clone());
        match self.problem.member_shift(member) {
            Some((shift, from)) => p.spliced(shift, from),
            None => p,
        }
    }

    /// Where robot `member` is predicted at the common parameter `p` (clamped to the
    /// problem's), on its closed loop with the splices so far.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for a member outside the problem, [`Error::NotFinite`] for `p`,
    /// and a member's projection that does not move at `p`.
    pub fn sample(&self, member: usize, p: f64) -> Result<GeometrySample> {
        let p = finite("p", p)?.clamp(0.0, self.problem.p_end());
        self.problem.check_member(member)?;
        self.problem.member_sample(member, p)
    }

    /// Each robot's law, by its own travelled distance, for the last re-time's law (the
    /// node times of the common law, each robot's distances and speeds at its nodes).
    ///
    /// # Errors
    /// [`Error::Unsupported`] before a re-time (and after a splice, until the next re-time),
    /// and a member's projection that does not move
    /// at the state.
    pub fn member_laws(&self) -> Result<Vec<Arc<RefinedTiming>>> {
        let Some((first, last)) = self.core.last_span else {
            return Err(Error::Unsupported {
                field: "member_laws",
                why: Why::NoRetimeYet,
            });
        };
        let sigma = &self.core.cache.sigma;
        let grid = &self.problem.grid;
        let travels = (first..=last)
            .map(|w| {
                if w >= 1 && sigma[w] == grid[w - 1] {
                    Ok(self.problem.travels[w - 1].clone())
                } else {
                    // The start (or its middle node): sampled on its own partial segment.
                    let next = sigma.get(w + 1).copied().unwrap_or(sigma[w]);
                    Ok(self.problem.rows_at(sigma[w], (sigma[w], next))?.travels)
                }
            })
            .collect::<Result<Vec<_>>>()?;
        let pdot: Vec<f64> = self
            .core
            .cache
            .ws
            .x
            .iter()
            .map(|b| b.max(0.0).sqrt())
            .collect();
        member_laws(&travels, &self.core.cache.times, &pdot)
    }
}
