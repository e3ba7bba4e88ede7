//! The [`Refiner`]: one closed loop discretised under given limits, solved for any objective,
//! with `strict` tightening the limits until the dense resampling shows no excess.

use std::borrow::Cow;
use std::sync::Arc;
use std::time::Instant;

use super::chain::Chain;
use super::chain::{self, Lean};
use super::convex;
use super::discretise::{check_strain, discretise_into, sample_point, Discretisation, SampleRule};
use super::grid;
use super::problem::{segment_extremes, until_within, Ends, Point, Stage, NODE_ROWS};
use super::results::{
    Objective, ObjectiveKind, Refined, Report, ScheduleDeviation, SolveStatus, SolverInfo,
};
use super::settings::{Limits, RefineSettings, ROUNDING_EXCESS};
use super::timing::RefinedTiming;
use super::warp;
use super::windowed::time_optimal;
use crate::compatibility::SufficientBound;
use crate::error::{positive, Error, Result, Why};
use crate::geometry::ClosedLoopGeometry;
use crate::robot::ReachableSet;
use crate::steering::Switching;
use crate::timing::TimingLaw;
use crate::warning::Warning;

/// What one solve computes: the objective with the desired node times it needs.
enum Job<'d> {
    Fastest,
    /// The desired node times and segment middles.
    Warp(&'d [f64], &'d [f64]),
    Rescale(&'d [f64], SufficientBound),
    Gamma(&'d [f64]),
}

/// The refinement of one closed loop under given limits; solve it for any objective.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use diffdrive_refine::prelude::*;
/// use nalgebra::Vector2;
/// let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?);
/// let geo = ClosedLoopGeometry::new(Robot::table_i(), path, Pose::new(0.0, 0.05, 3.0)?,
///                                   SteeringSettings::default())?;
/// let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), RefineSettings::default())?;
/// let fastest = refiner.solve(Objective::TimeOptimal)?;
/// assert!(fastest.report.max_wheel_speed <= 10.0);
/// assert!(fastest.report.max_wheel_accel.is_some_and(|a| a <= 40.0));
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Refiner<'g> {
    geometry: &'g ClosedLoopGeometry,
    limits: Limits,
    settings: RefineSettings,
    sigma: Vec<f64>,
    /// Node stages, with the speed bound for the margined limit $U_m (1 - \text{margin})$,
    /// and the dense samples.
    grid: Discretisation<NODE_ROWS, 4>,
    /// The node stages' rows for the reachability pass.
    leans: Vec<Lean<NODE_ROWS>>,
    /// How the loop is sampled into rows (the sign law's chattering, the control period).
    rule: SampleRule,
    setup_seconds: f64,
    /// Which nodes must be at rest: only the discretisation reads it, kept as a buffer for
    /// [`rebuild`](Self::rebuild).
    stops: Vec<bool>,
}

/// The buffers a refiner is built into: new ones, or those of a refiner rebuilt.
#[derive(Default)]
struct Buffers {
    sigma: Vec<f64>,
    grid: Discretisation<NODE_ROWS, 4>,
    leans: Vec<Lean<NODE_ROWS>>,
    stops: Vec<bool>,
}

impl<'g> Refiner<'g> {
    /// Discretises the closed loop: node and dense samples of the wheel path.
    ///
    /// # Errors
    /// Invalid limits or settings: a grid of fewer than one segment, nodes that do not start
    /// at 0, end at the geometry's travel or increase, `oversample` below 10, a negative
    /// smoothness or boundary speed.
    pub fn new(
        geometry: &'g ClosedLoopGeometry,
        limits: Limits,
        settings: RefineSettings,
    ) -> Result<Self> {
        Self::build(geometry, limits, settings, Buffers::default())
    }

    /// [`new`](Self::new) for another problem (a new path's loop, new limits or settings)
    /// in this refiner's buffers: where the grid has no more nodes than this one's, it
    /// allocates nothing (a graded grid reads what it is graded by from the loop, which
    /// computes it at the first graded grid on it and keeps it). The refiner is consumed (its
    /// buffers are the new one's, and are lost with it on an error).
    ///
    /// # Errors
    /// As [`new`](Self::new).
    ///
    /// # Examples
    /// ```
    /// use std::sync::Arc;
    /// use diffdrive_refine::prelude::*;
    /// use nalgebra::Vector2;
    /// let limits = Limits::new(10.0).with_accel(40.0);
    /// let line = |y: f64| -> Result<ClosedLoopGeometry, diffdrive_refine::Error> {
    ///     let path: Arc<dyn Path> =
    ///         Arc::new(Line::new(Vector2::new(0.0, y), Vector2::new(2.0, y))?);
    ///     ClosedLoopGeometry::new(Robot::table_i(), path, Pose::new(0.0, y, 3.0)?,
    ///                             SteeringSettings::default())
    /// };
    /// let (first, second) = (line(0.0)?, line(1.0)?);
    /// let refiner = Refiner::new(&first, limits, RefineSettings::default())?;
    /// let before = refiner.solve(Objective::TimeOptimal)?.report.duration;
    /// let refiner = refiner.rebuild(&second, limits, RefineSettings::default())?;
    /// let after = refiner.solve(Objective::TimeOptimal)?.report.duration;
    /// assert!((after - before).abs() < 1e-9); // the same line, one metre over
    /// # Ok::<(), diffdrive_refine::Error>(())
    /// ```
    pub fn rebuild<'h>(
        self,
        geometry: &'h ClosedLoopGeometry,
        limits: Limits,
        settings: RefineSettings,
    ) -> Result<Refiner<'h>> {
        let buffers = Buffers {
            sigma: self.sigma,
            grid: self.grid,
            leans: self.leans,
            stops: self.stops,
        };
        Refiner::build(geometry, limits, settings, buffers)
    }

    /// Discretises the closed loop into `buffers`.
    fn build(
        geometry: &'g ClosedLoopGeometry,
        limits: Limits,
        settings: RefineSettings,
        buffers: Buffers,
    ) -> Result<Self> {
        let start = Instant::now();
        limits.validate()?;
        settings.validate()?;
        let Buffers {
            mut sigma,
            mut grid,
            mut leans,
            mut stops,
        } = buffers;
        let travel = geometry.travel();
        let accel_limited = limits.wheel_accel.is_some();
        grid::nodes_into(&settings.grid, geometry, accel_limited, &mut sigma)?;
        let gap = 1e-9 * (1.0 + travel);
        let m = settings.oversample;
        let n = sigma.len() - 1;
        // A sampled controller starts chattering when its own G first changes sign, which
        // may come a little before the geometry's switch: just before the switch both
        // directions are constrained already.
        let guard = 2.0 * travel / n as f64;
        let chatter_from = match geometry.steering().switching {
            Switching::Sign => geometry.breaks().first().map(|b| b - guard),
            Switching::BoundaryLayer(_) => None,
        };
        let rule = SampleRule {
            chatter_from,
            wheel_step: limits.margined().0 * settings.period,
        };
        let mut cursor = 0;
        let mut strain: f64 = 0.0;
        let sample = |x: f64, window: (f64, f64)| {
            let (p, s) = sample_point(geometry, rule, x, window, &mut cursor);
            strain = strain.max(s);
            Ok(p)
        };
        stops.clear();
        stops.extend(
            sigma.iter().map(|&x| {
                accel_limited && geometry.corners().iter().any(|&c| (c - x).abs() <= gap)
            }),
        );
        discretise_into(&mut grid, &sigma, &stops, m, settings.between_nodes, sample)?;
        check_strain("period", strain, settings.period)?;
        // Not pruned: for one solve the pruning costs more than it saves.
        chain::leans_into(&grid.nodes, &sigma, false, &mut leans);
        // The solvers take the node bounds for the margined limit.
        let um = limits.margined().0;
        for st in &mut grid.nodes {
            st.b_max *= um * um;
        }
        let refiner = Refiner {
            geometry,
            limits,
            settings,
            sigma,
            grid,
            leans,
            rule,
            setup_seconds: 0.0,
            stops,
        };
        refiner.check_no_segment_between_stops()?;
        Ok(Refiner {
            setup_seconds: start.elapsed().as_secs_f64(),
            ..refiner
        })
    }

    /// Under an acceleration limit the law stops at the ends (unless given boundary speeds)
    /// and at corners; a segment with a stop at both ends cannot be crossed with a constant
    /// path acceleration, so no law exists on such a grid.
    fn check_no_segment_between_stops(&self) -> Result<()> {
        if self.limits.wheel_accel.is_none() {
            return Ok(());
        }
        let n = self.grid.nodes.len() - 1;
        let free = self.settings.boundary.free;
        let rest = |v: Option<f64>| v.map_or(!free, |v| v == 0.0);
        let stops = |i: usize| {
            self.grid.nodes[i].b_max == 0.0
                || (i == 0 && rest(self.settings.boundary.start_speed))
                || (i == n && rest(self.settings.boundary.end_speed))
        };
        match (0..n).find(|&i| stops(i) && stops(i + 1)) {
            Some(_) => Err(Error::Unsupported {
                field: "grid",
                why: Why::StopsAtBothEnds,
            }),
            None => Ok(()),
        }
    }

    /// The dense samples of segment `i`, from its start to its (left) end.
    fn segment(&self, i: usize) -> impl Iterator<Item = &Point> {
        self.grid.segment(i).iter()
    }

    /// The largest wheel speed and wheel acceleration of `law` on the dense resampling, as the
    /// report measures them: for a law read back from a file.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] or [`Error::OutOfRange`] when the law's nodes are not this
    /// refiner's grid.
    pub fn measure(&self, law: &RefinedTiming) -> Result<(f64, f64)> {
        if law.nodes().len() != self.sigma.len() {
            return Err(Error::LengthMismatch {
                field: "sigma",
                expected: self.sigma.len(),
                got: law.nodes().len(),
            });
        }
        if let Some(i) = (0..self.sigma.len()).find(|&i| law.nodes()[i] != self.sigma[i]) {
            return Err(Error::OutOfRange {
                field: "sigma",
                range: "the grid of this problem (corners and breaks are nodes)",
                value: law.nodes()[i],
                note: "",
            });
        }
        let e = self.dense_extremes(law, None);
        Ok((
            e.iter().map(|x| x.0).fold(0.0, f64::max),
            e.iter().map(|x| x.1).fold(0.0, f64::max),
        ))
    }

    /// The grid.
    pub fn nodes(&self) -> &[f64] {
        &self.sigma
    }

    /// The geometry.
    pub fn geometry(&self) -> &'g ClosedLoopGeometry {
        self.geometry
    }

    /// Solves for `objective`.
    ///
    /// # Errors
    /// [`Error::Infeasible`] (naming the distance and path arc length where it binds) when no
    /// law meets the limits and boundary speeds; [`Error::Solver`] when Clarabel stops without
    /// a solution.
    pub fn solve(&self, objective: Objective<'_>) -> Result<Refined> {
        Ok(self.solve_scaled(objective)?.0)
    }

    /// [`solve`](Self::solve), with the acceleration scales per segment that `strict` ended
    /// with (1 where it tightened nothing).
    pub(crate) fn solve_scaled(&self, objective: Objective<'_>) -> Result<(Refined, Vec<f64>)> {
        let start = Instant::now();
        let kind = objective.kind();
        let desired = match objective {
            Objective::TimeOptimal => None,
            Objective::MinimalWarp(d)
            | Objective::GlobalRescale(d, _)
            | Objective::OnlineGamma(d) => Some(self.desired_times(d)?),
        };
        let (t, middles) = desired
            .as_ref()
            .map_or((&[][..], &[][..]), |(t, m)| (&t[..], &m[..]));
        let job = match objective {
            Objective::TimeOptimal => Job::Fastest,
            Objective::MinimalWarp(_) => Job::Warp(t, middles),
            Objective::GlobalRescale(_, b) => Job::Rescale(t, b),
            Objective::OnlineGamma(_) => Job::Gamma(t),
        };
        // The sampled loop is certified at the period; say where it is not.
        let mut warnings = if self.settings.period > 0.0 {
            self.geometry.uncertified()
        } else {
            vec![]
        };
        let accel_aware = matches!(
            kind,
            ObjectiveKind::TimeOptimal | ObjectiveKind::MinimalWarp
        );
        if !accel_aware && self.limits.wheel_accel.is_some() {
            warnings.push(Warning::AccelerationIgnored);
        }
        if self.limits.wheel_accel.is_none()
            && (self.settings.boundary.start_speed.is_some()
                || self.settings.boundary.end_speed.is_some())
        {
            warnings.push(Warning::BoundaryIgnored);
        }
        let (um, am) = self.limits.margined();
        // Only the laws that hold the acceleration limit can be tightened.
        let tightens = kind == ObjectiveKind::TimeOptimal || (accel_aware && am.is_some());
        let mut accel_scale = vec![1.0; self.sigma.len() - 1];
        // The previous round's law and extremes: a re-solve re-measures only what changed.
        let mut previous: Option<(RefinedTiming, Vec<(f64, f64)>)> = None;
        let measured = until_within(
            self.settings.strict && tightens,
            self.limits.wheel_accel,
            self.settings.max_rounds,
            &mut accel_scale,
            |scales| {
                let mut notes = vec![];
                let (law, info) = self.solve_once(&job, um, am, scales, &mut notes)?;
                if !law.duration().is_finite() {
                    return Err(Error::Unsupported {
                        field: "grid",
                        why: Why::StandsStill,
                    });
                }
                let per_segment = self.dense_extremes(&law, previous.as_ref());
                previous = Some((law.clone(), per_segment.clone()));
                Ok(((law, info, notes), per_segment))
            },
        )?;
        let (max_u, max_a) = measured.peaks();
        let ((law, info, mut notes), rounds) = (measured.law, measured.rounds);
        let (speed_excess, accel_excess) = self.limits.excess(max_u, max_a);
        let over =
            speed_excess > ROUNDING_EXCESS || accel_excess.is_some_and(|e| e > ROUNDING_EXCESS);
        if over && !self.settings.strict {
            notes.push(Warning::DenseExcess {
                speed_excess,
                accel_excess: accel_excess.unwrap_or(0.0),
            });
        }
        if self.settings.strict && over {
            if tightens {
                return Err(Error::StrictNotMet {
                    rounds,
                    speed_excess,
                    accel_excess: accel_excess.unwrap_or(0.0),
                });
            }
            warnings.push(Warning::StrictNotApplicable);
        }
        warnings.extend(notes);
        let schedule_deviation = desired
            .as_ref()
            .map(|(t, _)| deviation(law.node_times(), t));
        let report = Report {
            duration: law.duration(),
            max_wheel_speed: max_u,
            max_wheel_accel: self.limits.wheel_accel.map(|_| max_a),
            speed_excess,
            accel_excess,
            schedule_deviation,
            solver: info,
            rounds,
            total_seconds: self.setup_seconds + start.elapsed().as_secs_f64(),
            warnings,
        };
        let refined = Refined {
            objective: kind,
            timing: Arc::new(law),
            report,
            path_s: self.grid.nodes.iter().map(|n| n.s).collect(),
        };
        Ok((refined, accel_scale))
    }

    /// The node stages, with the speed bound for the margined limit.
    pub(crate) fn stages_unscaled(&self) -> &[Stage] {
        &self.grid.nodes
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The settings.
    pub fn settings(&self) -> &RefineSettings {
        &self.settings
    }

    /// How the loop is sampled into rows.
    pub(crate) fn rule(&self) -> SampleRule {
        self.rule
    }

    /// Desired node times and segment middles: the desired law's time at each node's path arc
    /// length and at the mean of each segment's ([`warp::schedule_times`]).
    fn desired_times(&self, desired: &dyn TimingLaw) -> Result<(Vec<f64>, Vec<f64>)> {
        let n = self.grid.nodes.len();
        let (mut t, mut middles) = (Vec::with_capacity(n), Vec::with_capacity(n));
        warp::schedule_times(
            desired,
            self.grid.nodes.iter().map(|node| node.s),
            0.0,
            (&mut t, &mut middles),
            "desired timing",
        )?;
        Ok((t, middles))
    }

    /// Node stages with the local acceleration scales: the stored ones unless `strict`
    /// tightened some (a copy of every stage per solve costs as much as a pass).
    fn stages(&self, accel_scale: &[f64]) -> Cow<'_, [Stage]> {
        if accel_scale.iter().all(|&k| k == 1.0) {
            return Cow::Borrowed(&self.grid.nodes);
        }
        Cow::Owned(
            self.grid
                .nodes
                .iter()
                .zip(accel_scale.iter().chain(std::iter::repeat(&1.0)))
                .map(|(s, &k)| Stage {
                    accel_scale: k,
                    ..*s
                })
                .collect(),
        )
    }

    /// The node stages and the squared boundary speeds (rest by default) of a problem with
    /// an acceleration limit.
    fn accel_problem(&self, accel_scale: &[f64]) -> Result<(Cow<'_, [Stage]>, Ends)> {
        let stages = self.stages(accel_scale);
        let sq = |v: Option<f64>| v.map(|x| x * x);
        let rest = (!self.settings.boundary.free).then_some(0.0);
        let start = sq(self.settings.boundary.start_speed).or(rest);
        let end = sq(self.settings.boundary.end_speed).or(rest);
        if let Some(b0) = start.filter(|&b0| b0 > stages[0].b_max) {
            return Err(Error::BoundaryTooFast {
                field: "boundary.start_speed",
                value: b0.sqrt(),
                largest: stages[0].b_max.sqrt(),
                note: " (the wheel-speed limit at the start)",
            });
        }
        Ok((stages, (start, end)))
    }

    /// The smallest admissible speed on each segment, over its dense samples and both ends.
    fn segment_vmax(&self, um: f64) -> Vec<f64> {
        (0..self.sigma.len() - 1)
            .map(|i| {
                self.segment(i)
                    .map(|s| s.v_max() * um)
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    fn solve_once(
        &self,
        job: &Job<'_>,
        um: f64,
        am: Option<f64>,
        accel_scale: &[f64],
        notes: &mut Vec<Warning>,
    ) -> Result<(RefinedTiming, SolverInfo)> {
        let t0 = Instant::now();
        let exact = || SolverInfo {
            status: SolveStatus::Exact,
            iterations: 0,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let sigma = self.sigma.clone();
        match (job, am) {
            (Job::Fastest, Some(am)) => self.fastest_law(am, accel_scale),
            (Job::Fastest, None) => {
                // Speed limits only: the speed may jump, so each segment runs at its bound.
                let v = self.segment_vmax(um);
                Ok((RefinedTiming::new(sigma, v.clone(), v), exact()))
            }
            (Job::Warp(t, middles), Some(am)) => {
                self.warp_law_accel((t, middles), am, accel_scale, notes)
            }
            (Job::Warp(t, _), None) => self.warp_law(t, um),
            (Job::Gamma(t), _) => Ok((self.online_gamma_law(t, um), exact())),
            (Job::Rescale(t, bound), _) => Ok((self.rescale_law(t, um, *bound)?, exact())),
        }
    }

    /// The problem of `stages` (the node stages with their acceleration scales) under the
    /// acceleration limit `am`, with `ends`.
    fn chain<'a>(
        &'a self,
        stages: &'a [Stage<NODE_ROWS>],
        am: f64,
        ends: Ends,
    ) -> Chain<'a, NODE_ROWS> {
        Chain {
            stages,
            leans: &self.leans,
            sigma: &self.sigma,
            accel: Some(am),
            ends,
        }
    }

    /// The time-optimal law under the acceleration limit `am`.
    fn fastest_law(&self, am: f64, accel_scale: &[f64]) -> Result<(RefinedTiming, SolverInfo)> {
        let (stages, ends) = self.accel_problem(accel_scale)?;
        let solver = self.settings.solver;
        let (b, info) = time_optimal(self.chain(&stages, am, ends), solver)?;
        Ok((
            RefinedTiming::from_squared_speeds(self.sigma.clone(), &b),
            info,
        ))
    }

    /// The minimal warp of the desired node times `t` and segment middles under the
    /// acceleration limit `am`.
    fn warp_law_accel(
        &self,
        (t, middles): (&[f64], &[f64]),
        am: f64,
        accel_scale: &[f64],
        notes: &mut Vec<Warning>,
    ) -> Result<(RefinedTiming, SolverInfo)> {
        let (stages, ends) = self.accel_problem(accel_scale)?;
        let chain = self.chain(&stages, am, ends);
        let fastest = time_optimal(chain, self.settings.solver)?.0;
        let desired = warp::Desired {
            times: t,
            middles,
            smoothness: self.settings.smoothness,
        };
        let (b, info) = warp::minimal_warp_law(chain, desired, &fastest, notes)?;
        Ok((
            RefinedTiming::from_squared_speeds(self.sigma.clone(), &b),
            info,
        ))
    }

    /// The minimal warp of the desired node times `t` under speed limits only: one QP.
    fn warp_law(&self, t: &[f64], um: f64) -> Result<(RefinedTiming, SolverInfo)> {
        let sigma = &self.sigma;
        let vmax = self.segment_vmax(um);
        let min_dt: Vec<f64> = (0..vmax.len())
            .map(|i| (sigma[i + 1] - sigma[i]) / vmax[i])
            .collect();
        let smoothness = self.settings.smoothness;
        let (tau, info) = match warp::minimal_warp_times(t, &min_dt, smoothness) {
            Some(found) => found,
            None => convex::minimal_warp_qp(t, &min_dt, smoothness)?,
        };
        Ok((RefinedTiming::from_node_times(sigma.clone(), &tau), info))
    }

    /// What the online gamma of eq. (18) does: each segment at the slower of the desired
    /// speed and its bound.
    fn online_gamma_law(&self, t: &[f64], um: f64) -> RefinedTiming {
        let sigma = &self.sigma;
        let vmax = self.segment_vmax(um);
        let mut tau = vec![0.0; sigma.len()];
        for i in 0..vmax.len() {
            let d = sigma[i + 1] - sigma[i];
            tau[i + 1] = tau[i] + (t[i + 1] - t[i]).max(d / vmax[i]);
        }
        RefinedTiming::from_node_times(sigma.clone(), &tau)
    }

    /// Eq. (15) as a time scaling of the desired node times `t` to `bound`.
    fn rescale_law(&self, t: &[f64], um: f64, bound: SufficientBound) -> Result<RefinedTiming> {
        let sigma = &self.sigma;
        let set = ReachableSet::new(*self.geometry.robot(), um)?;
        let limit = set.bound(bound.into());
        // Segments the desired law crosses in no time (the robot reaching the path's start
        // from behind it) have no desired speed and do not count.
        let peak = (0..sigma.len() - 1)
            .filter(|&i| t[i + 1] > t[i])
            .map(|i| (sigma[i + 1] - sigma[i]) / (t[i + 1] - t[i]))
            .fold(0.0, f64::max);
        let k = limit / positive("desired peak speed", peak)?;
        // Where the desired law stands still the robot moves at the bound.
        let mut tau = vec![0.0; t.len()];
        for i in 0..t.len() - 1 {
            let d = sigma[i + 1] - sigma[i];
            tau[i + 1] = tau[i] + ((t[i + 1] - t[i]) / k).max(d / limit);
        }
        Ok(RefinedTiming::from_node_times(sigma.clone(), &tau))
    }

    /// Largest wheel speed and acceleration over the dense samples of each segment; those of
    /// `previous` (a law on the same grid and its extremes) where a segment's law is the same
    /// (its end speeds, bit for bit: a `strict` re-solve changes a few segments).
    fn dense_extremes(
        &self,
        law: &RefinedTiming,
        previous: Option<&(RefinedTiming, Vec<(f64, f64)>)>,
    ) -> Vec<(f64, f64)> {
        (0..law.segments())
            .map(|i| match previous {
                Some((old, e)) if old.segment_speeds(i) == law.segment_speeds(i) => e[i],
                _ => segment_extremes(law, i, self.segment(i)),
            })
            .collect()
    }
}

fn deviation(tau: &[f64], t: &[f64]) -> ScheduleDeviation {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (a, b) in tau.iter().zip(t) {
        sum += (a - b) * (a - b);
        max = max.max((a - b).abs());
    }
    ScheduleDeviation {
        rms: (sum / tau.len() as f64).sqrt(),
        max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::{Path, Spline};
    use crate::refine::settings::Grid;
    use crate::robot::Robot;
    use crate::steering::{Pose, SteeringSettings};
    use crate::timing::ConstantSpeed;
    use proptest::prelude::*;

    /// A spline marching forward with bounded turns, from a start facing along it (turned by
    /// `off`), and its closed loop.
    fn geometry(robot: Robot, turns: &[f64], step: f64, off: f64) -> Option<ClosedLoopGeometry> {
        let (mut x, mut y, mut a) = (0.0, 0.0, 0.0);
        let mut pts = vec![[x, y]];
        for t in turns {
            a += t;
            x += step * f64::cos(a);
            y += step * f64::sin(a);
            pts.push([x, y]);
        }
        let path: Arc<dyn Path> = Arc::new(Spline::new(&pts).ok()?);
        let f0 = path.frame(0.0);
        let start = Pose::new(f0.point.x, f0.point.y, f0.tangent_angle + off).ok()?;
        ClosedLoopGeometry::new(robot, path, start, SteeringSettings::default()).ok()
    }

    /// The warp objective of a law under an acceleration limit (its squared node speeds `b`)
    /// against the desired node times and middles.
    fn objective(b: &[f64], sigma: &[f64], desired: warp::Desired<'_>) -> f64 {
        warp::law_objective(b, sigma, desired)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Random robots and paths (facing along, at 400 segments, `strict`), schedules the
        /// wheels allow everywhere (the fastest law slowed), faster than they allow in places,
        /// and slower than they allow everywhere, with and without Am: the minimal warp is
        /// solved, within the limits on the dense resampling (`strict`), and
        /// no worse than the independent solves: the Gauss-Newton QPs on Clarabel from the
        /// desired speeds and from the fastest law under Am, the general QP without.
        #[test]
        fn the_minimal_warp_is_solved_admissible_and_no_worse_than_the_qps(
            (r, l, phi) in (0.02f64..0.1, 0.03f64..0.3, 0.2f64..1.3),
            turns in prop::collection::vec(-0.5f64..0.5, 3..5),
            step in 0.6f64..1.2,
            off in -0.3f64..0.3,
            um in 5.0f64..30.0,
            am in prop::option::of(20.0f64..200.0),
            kind in 0usize..3,
            factor in 0.3f64..0.9,
            smoothness in prop_oneof![Just(0.0), 0.0f64..2.0],
        ) {
            let robot = Robot::new(r, l, phi).expect("in range");
            let geo = geometry(robot, &turns, step, off);
            prop_assume!(geo.is_some());
            let Some(geo) = geo else { return Ok(()) };
            let limits = match am {
                Some(a) => Limits::new(um).with_accel(a),
                None => Limits::new(um),
            };
            let settings = RefineSettings {
                grid: Grid::Uniform(400),
                strict: true,
                smoothness,
                ..RefineSettings::default()
            };
            let refiner = Refiner::new(&geo, limits, settings);
            prop_assume!(refiner.is_ok());
            let Ok(refiner) = refiner else { return Ok(()) };
            let fastest = refiner.solve(Objective::TimeOptimal);
            prop_assume!(fastest.is_ok());
            let Ok(fastest) = fastest else { return Ok(()) };
            let length = geo.sample(geo.travel()).s;
            let mean = length / fastest.report.duration;
            let schedule: Arc<dyn TimingLaw> = match kind {
                0 => {
                    let law = &fastest.timing;
                    let s: Vec<f64> = refiner.grid.nodes.iter().map(|n| n.s).collect();
                    let times: Vec<f64> = law.node_times().iter().map(|t| t / factor).collect();
                    let rates: Vec<f64> = law
                        .node_speeds()
                        .iter()
                        .zip(&refiner.sigma)
                        .map(|(v, &x)| v * factor * geo.sample(x).s_rate)
                        .collect();
                    Arc::new(RefinedTiming::from_nodes(s, &times, &rates).expect("valid"))
                }
                1 => Arc::new(ConstantSpeed::new(1.5 * mean, length).expect("valid")),
                _ => Arc::new(ConstantSpeed::new(0.5 * factor * mean, length).expect("valid")),
            };
            let (refined, scales) = refiner
                .solve_scaled(Objective::MinimalWarp(schedule.as_ref()))
                .expect("solves");
            // Solved, with no warning of how the warp ended.
            let status = refined.report.solver.status;
            let says = refined.report.warnings.iter().any(|w| {
                matches!(
                    w,
                    Warning::WarpNotConverged { .. }
                        | Warning::WarpNotSettled { .. }
                        | Warning::WarpSlowedFastest { .. }
                )
            });
            prop_assert!(status == SolveStatus::Solved && !says,
                "schedule kind {}: {:?}, {:?}", kind, status, refined.report.warnings);
            prop_assert!(refined.report.max_wheel_speed <= um * (1.0 + 1e-9));
            if let (Some(a), Some(peak)) = (am, refined.report.max_wheel_accel) {
                prop_assert!(peak <= a * (1.0 + 1e-9), "{} over {}", peak, a);
            }
            let (t, middles) = refiner.desired_times(schedule.as_ref()).expect("finite");
            let desired = warp::Desired { times: &t, middles: &middles, smoothness };
            let sigma = &refiner.sigma;
            let squared: Vec<f64> = refined.timing.node_speeds().iter().map(|v| v * v).collect();
            let (ours, reference) = match limits.margined().1 {
                Some(am) => {
                    let (stages, ends) = refiner.accel_problem(&scales).expect("valid");
                    let quickest = time_optimal(refiner.chain(&stages, am, ends), settings_solver(&refiner))
                        .expect("solves")
                        .0;
                    let initial = warp::desired_speeds(sigma, &t, &quickest);
                    let problem = convex::WarpProblem {
                        stages: &stages,
                        sigma,
                        accel: am,
                        ends,
                        desired,
                    };
                    let reference = [&initial, &quickest]
                        .into_iter()
                        .filter_map(|from| {
                            convex::minimal_warp_accel(problem, (from, &quickest), &mut vec![]).ok()
                        })
                        .map(|(b, _)| objective(&b, sigma, desired))
                        .fold(f64::INFINITY, f64::min);
                    (objective(&squared, sigma, desired), reference)
                }
                None => {
                    let vmax = refiner.segment_vmax(limits.margined().0);
                    let min_dt: Vec<f64> =
                        (0..vmax.len()).map(|i| (sigma[i + 1] - sigma[i]) / vmax[i]).collect();
                    let (tau, _) = convex::minimal_warp_qp(&t, &min_dt, smoothness).expect("solves");
                    (
                        warp::warp_objective(refined.timing.node_times(), &t, smoothness),
                        warp::warp_objective(&tau, &t, smoothness),
                    )
                }
            };
            let duration = t[t.len() - 1];
            let floor = 1e-12 * (t.len() as f64) * duration * duration;
            prop_assert!(ours <= reference * (1.0 + 1e-6) + floor,
                "kind {}: objective {} against the independent {}", kind, ours, reference);
        }
    }

    fn settings_solver(refiner: &Refiner<'_>) -> crate::refine::settings::TimeOptimalSolver {
        refiner.settings.solver
    }
}
