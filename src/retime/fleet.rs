//! The [`SharedRetimer`]: one re-time of the common law of robots that move in step.

use std::sync::Arc;

use super::changes::{Changes, Goal, RetimeState, Retimed};
use super::engine::{Core, Schedule};
use crate::error::{Error, Result, Why};
use crate::refine::problem::SHARED_ROWS;
use crate::refine::settings::Limits;
use crate::refine::shared::{member_laws, SharedProblem};
use crate::refine::shared::{SharedMember, SharedRefined, SharedSettings};
use crate::refine::timing::RefinedTiming;

/// Re-times the shared law of several robots that move in step (a cooperative carry, see
/// [`shared_time_optimal`](crate::refine::shared_time_optimal)): one law of the common parameter $p$ for all of them, so that the
/// rod stays rigid; each robot follows its member law ([`SharedRetimer::member_laws`]).
///
/// The state, the changes and the stop are in the common parameter ($p$ and $\dot p$; for a
/// carrying plan, the rotation angle), the new wheel limits hold for every robot. The rows of
/// every member at the start are sampled from their closed loops (a few small allocations);
/// the rest is the one-robot [`Retimer`](crate::retime::Retimer)'s machinery.
pub struct SharedRetimer<'m, 'g> {
    problem: SharedProblem<'m, 'g>,
    original: SharedRefined,
    core: Core<SHARED_ROWS>,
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
        Ok(SharedRetimer {
            problem,
            original,
            core,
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
        let mut point = |p: f64, window: (f64, f64)| Ok(problem.rows_at(p, window)?.stage);
        self.core.retime(state, changes, &mut point)
    }

    /// Each robot's law, by its own travelled distance, for the last re-time's law (the
    /// node times of the common law, each robot's distances and speeds at its nodes).
    ///
    /// # Errors
    /// [`Error::Unsupported`] before a re-time, and a member's projection that does not move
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
