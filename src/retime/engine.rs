//! The re-timing engine both re-timers share, in three parts as OpEn keeps its problem, its
//! cache and its engine apart:
//! - the [`Problem`]: the grid's stages for the problem's margined limit with their rows for
//!   the pass, each node's speed bound at a unit wheel-speed limit, the limits and the end
//!   speed, fixed between splices;
//! - the [`Cache`] a re-time writes: the work stages (the problem's, rescaled for the
//!   changes, with the start placed before the grid) and the passes' buffers, allocated
//!   once, so that a re-time allocates nothing;
//! - the [`Start`] of one call.
//!
//! A re-time runs in steps: locate the state on the grid, place the start, meet the changes
//! (from the earliest node the robot can, or braking first), place the stop, solve.

use std::sync::Arc;
use std::time::Instant;

use super::changes::{Changes, LimitChange, Placement, RetimeState, Retimed, SpeedZone};
use crate::error::{finite, non_negative, scale, Error, Result};
use crate::refine::chain::{self, Chain, Lean};
use crate::refine::problem::Stage;
use crate::refine::reachability::{self, Workspace};
use crate::refine::results::{SolveStatus, SolverInfo};
use crate::refine::settings::Limits;
use crate::refine::warp;
use crate::refine::windowed::windowed;
use crate::timing::TimingLaw;

/// The problem a re-timer answers (one robot's, or a shared warp's with `R` rows), fixed
/// between splices.
#[derive(Debug, Clone)]
pub(crate) struct Problem<const R: usize> {
    /// The node stages (speed bounds for the margined limit), their rows for the pass
    /// (pruned once: every re-time runs the passes on them) and the grid.
    pub(super) stages: Vec<Stage<R>>,
    pub(super) leans: Vec<Lean<R>>,
    pub(super) nodes: Vec<f64>,
    /// Per node the speed bound at a unit wheel-speed limit and `strict`'s acceleration scale.
    pub(super) unit: Vec<(f64, f64)>,
    /// The problem's limits (an acceleration limit among them): their margin tightens every
    /// change.
    pub(super) limits: Limits,
    /// A bound of the sampled loop's inflation $F - 1$ at the problem's limit
    /// ([`ClosedLoopGeometry::tick_inflation_bound`](crate::geometry::ClosedLoopGeometry::tick_inflation_bound)):
    /// the bounds were sampled for that limit, and a raised one scales them down by it.
    pub(super) inflation: f64,
    /// Squared end speed of the problem.
    pub(super) end: f64,
}

/// What a re-time writes, allocated when the re-timer is built.
#[derive(Debug, Clone)]
pub(crate) struct Cache<const R: usize> {
    /// The stages a re-time solves: the problem's, rescaled. Index `i + 1` holds grid node
    /// `i`, so that the start (and a middle node, see `Core::place_start`) fit before it.
    pub(super) work: Vec<Stage<R>>,
    /// The work stages' rows for the pass and their travelled distances, aligned with `work`.
    pub(super) leans: Vec<Lean<R>>,
    pub(super) sigma: Vec<f64>,
    /// The passes' buffers; `ws.x` holds the last law's squared speeds.
    pub(super) ws: Workspace,
    /// The last law's node times.
    pub(super) times: Vec<f64>,
    /// The schedule's node times and segment middles from now, for a re-time that keeps one.
    desired: Vec<f64>,
    middles: Vec<f64>,
    /// The controllable sets under the changes from the robot on (see `Core::moved_to`).
    spare: Vec<(f64, f64)>,
    /// The states of a braking start (see `Core::brake`).
    brake: Vec<f64>,
    /// The work slots the last start overwrote, which hold grid nodes again before the next.
    dirty: (usize, usize),
}

impl<const R: usize> Cache<R> {
    /// The work slots `slots` hold their grid nodes again (slot `w` is grid node `w - 1`).
    fn hold_grid(&mut self, problem: &Problem<R>, slots: std::ops::Range<usize>) {
        for w in slots {
            self.work[w] = problem.stages[w - 1];
            self.leans[w] = problem.leans[w - 1];
            self.sigma[w] = problem.nodes[w - 1];
        }
    }
}

/// Where one re-time starts, set when the start is placed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Start {
    /// The work index of the start (after braking, of the node the braking reaches).
    pub(super) first: usize,
    /// `strict`'s acceleration scale of the grid segment the start is in.
    scale: f64,
    /// The unit speed bound at the start itself.
    unit: f64,
    /// The unit speed bound of the middle node, when the start has one.
    middle: Option<f64>,
}

/// The state on the grid: in grid segment `segment`, at its start node when `at_node`, with
/// a middle node splitting the partial segment when `middle`.
#[derive(Debug, Clone, Copy)]
struct Located {
    segment: usize,
    travel: f64,
    at_node: bool,
    middle: bool,
}

/// How a re-time meets the changes: from work node `first` at squared speed `x0`, with the
/// changes ahead taking effect from `shift` on at the earliest.
#[derive(Debug, Clone, Copy)]
struct Plan {
    first: usize,
    x0: f64,
    shift: f64,
    /// The earliest distance a change asks to start at.
    requested: Option<f64>,
    limits_from: Option<Placement>,
    overspeed: Option<Placement>,
    /// The work index where a braking start began.
    braked_from: Option<usize>,
}

/// The re-timing machinery of one problem, whatever samples the rows of a partial segment at
/// the start.
#[derive(Debug, Clone)]
pub(crate) struct Core<const R: usize> {
    pub(super) problem: Problem<R>,
    pub(super) cache: Cache<R>,
    pub(super) start: Start,
    /// The work span of the last re-time's law.
    pub(super) last_span: Option<(usize, usize)>,
    /// The schedule a re-time keeps to, when it has one (see [`Schedule`]).
    pub(super) schedule: Option<Schedule>,
}

/// A schedule the re-times keep to: the minimal warp of its times at the nodes and segment
/// middles (with the
/// smoothness term of [`RefineSettings::smoothness`](crate::refine::RefineSettings::smoothness)) in place of the time-optimal law.
#[derive(Debug, Clone)]
pub(crate) struct Schedule {
    /// The desired law: its time at a node's path arc length (`by_parameter`: at the node's
    /// travelled distance, a shared warp's common parameter).
    pub(crate) law: Arc<dyn TimingLaw>,
    pub(crate) by_parameter: bool,
    pub(crate) smoothness: f64,
}

/// Where a re-time solves: the slice of the work arrays and its end condition.
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub(super) first: usize,
    pub(super) last: usize,
    pub(super) end: f64,
}

impl<const R: usize> Problem<R> {
    /// The problem's margined $(U_m, A_m)$.
    pub(super) fn base(&self) -> (f64, f64) {
        let (um, am) = self.limits.margined();
        (um, am.unwrap_or(f64::INFINITY))
    }

    /// The travelled distance at the path's end.
    pub(super) fn travel(&self) -> f64 {
        self.nodes[self.nodes.len() - 1]
    }

    /// The limits in force along the grid: `limits` from their places (those ahead of
    /// `travel` from `shift` on at the earliest) over the problem's own.
    fn regimes<'c>(&self, limits: &'c [LimitChange], travel: f64, shift: f64) -> Regimes<'c> {
        Regimes {
            limits,
            travel,
            shift,
            base: self.base(),
            margin: self.limits.margin,
            inflation: self.inflation,
        }
    }

    /// Validates the state and the changes; returns the travelled distance.
    fn check(&self, state: RetimeState, changes: &Changes<'_>) -> Result<f64> {
        let travel = finite("state.travel", state.travel)?;
        if !(0.0..=self.travel()).contains(&travel) {
            return Err(Error::OutOfRange {
                field: "state.travel",
                range: "[0, the geometry's travel]",
                value: travel,
                note: "",
            });
        }
        non_negative("state.speed", state.speed)?;
        finite("state.time", state.time)?;
        for (i, c) in changes.limits.iter().enumerate() {
            finite("changes.limits.from", c.from)?;
            scale("changes.limits.wheel_speed", c.wheel_speed)?;
            if let Some(a) = c.wheel_accel {
                scale("changes.limits.wheel_accel", a)?;
            }
            if i > 0 && c.from < changes.limits[i - 1].from {
                return Err(Error::NotIncreasing {
                    field: "changes.limits.from",
                    index: i,
                    previous: changes.limits[i - 1].from,
                    value: c.from,
                });
            }
        }
        for (i, z) in changes.zones.iter().enumerate() {
            finite("changes.zones.from", z.from)?;
            finite("changes.zones.to", z.to)?;
            scale("changes.zones.speed", z.speed)?;
            if !(z.to > z.from) {
                return Err(Error::NotIncreasing {
                    field: "changes.zones.to",
                    index: i,
                    previous: z.from,
                    value: z.to,
                });
            }
        }
        if let Some(s) = changes.stop {
            finite("changes.stop", s)?;
        }
        Ok(travel)
    }

    /// The grid segment of a robot at `travel` with squared speed `x0`.
    fn locate(&self, travel: f64, x0: f64) -> Result<Located> {
        let nodes = &self.nodes;
        let n = nodes.len() - 1;
        let span_of = |i: usize| nodes[i + 1] - nodes[i];
        let mut j = crate::intervals::interval(nodes, |&x| x <= travel);
        // Within rounding of a node is at it (relative to the segment or to the travel: a
        // robot that stood at a stop node rests a rounding short of it, and a start a
        // rounding short of a node from rest could barely move before the next segment).
        let snap = |i: usize| 1e-9 * span_of(i).max(1.0 + nodes[n]);
        if nodes[j + 1] - travel <= snap(j) {
            j += 1;
        }
        if j == n {
            return Err(Error::StartAtEnd { distance: 0.0 });
        }
        let at_node = travel - nodes[j] <= snap(j);
        // From rest, a segment that ends at rest (a corner, or the path's end) cannot be
        // crossed at one path acceleration: a middle node splits it, and a robot at rest on
        // the node before it starts from a partial segment.
        let rest_next = self.unit[j + 1].0 == 0.0 || (j + 1 == n && self.end == 0.0);
        let middle = x0 == 0.0 && rest_next;
        Ok(Located {
            segment: j,
            travel: if at_node { nodes[j] } else { travel },
            at_node: at_node && !middle,
            middle,
        })
    }
}

impl<const R: usize> Core<R> {
    /// The machinery for the problem of `stages` and `nodes` (speed bounds for the
    /// margined limit), with `strict`'s acceleration `scales` per segment, the problem's
    /// `limits` (an acceleration limit among them), the squared end speed and the bound of
    /// the sampled loop's inflation at the problem's limit.
    pub(crate) fn new(
        (stages, nodes): (&[Stage<R>], &[f64]),
        scales: &[f64],
        limits: Limits,
        (end, inflation): (f64, f64),
    ) -> Self {
        let um = limits.margined().0;
        let unit = stages
            .iter()
            .enumerate()
            .map(|(i, s)| (s.b_max / (um * um), scales.get(i).copied().unwrap_or(1.0)))
            .collect();
        let leans = chain::leans(stages, nodes, true);
        let mut work = Vec::with_capacity(stages.len() + 1);
        work.push(stages[0]);
        work.extend_from_slice(stages);
        let mut sigma = Vec::with_capacity(stages.len() + 1);
        sigma.push(0.0);
        sigma.extend_from_slice(nodes);
        let mut work_leans = Vec::with_capacity(stages.len() + 1);
        work_leans.push(Lean::empty());
        work_leans.extend_from_slice(&leans);
        let n = work.len();
        let ws = Workspace {
            x: Vec::with_capacity(n),
            sets: Vec::with_capacity(n),
            feasible: Vec::with_capacity(n),
            sets_ready: false,
        };
        Core {
            problem: Problem {
                stages: stages.to_vec(),
                leans,
                nodes: nodes.to_vec(),
                unit,
                limits,
                inflation,
                end,
            },
            cache: Cache {
                work,
                leans: work_leans,
                sigma,
                ws,
                times: Vec::with_capacity(n),
                desired: Vec::new(),
                middles: Vec::new(),
                spare: Vec::with_capacity(n),
                brake: Vec::with_capacity(n),
                dirty: (0, 0),
            },
            start: Start {
                first: 0,
                scale: 1.0,
                unit: 0.0,
                middle: None,
            },
            last_span: None,
            schedule: None,
        }
    }

    /// Replaces grid nodes `from..from + new.len()` by `new` (stage, travelled distance and
    /// unit speed bound each, no `strict` tightening) and moves every node from `from +
    /// new.len()` on by `delta`: a piece of closed loop spliced in (see
    /// [`Retimer::splice`](crate::retime::Retimer::splice)). The rows of the segments into
    /// and out of the piece are recomputed.
    pub(crate) fn splice(&mut self, from: usize, new: &[(Stage<R>, f64, f64)], delta: f64) {
        let (problem, cache) = (&mut self.problem, &mut self.cache);
        let n = problem.nodes.len() - 1;
        let end = (from + new.len()).min(n + 1);
        for (k, &(stage, sigma, unit)) in new.iter().enumerate() {
            let i = from + k;
            problem.stages[i] = stage;
            problem.nodes[i] = sigma;
            problem.unit[i] = (unit, 1.0);
        }
        for i in end..=n {
            problem.nodes[i] += delta;
        }
        // Segment lengths change into, within and out of the piece.
        for i in from.saturating_sub(1)..end.min(n) {
            let delta = problem.nodes[i + 1] - problem.nodes[i];
            problem.leans[i] = Lean::new(&problem.stages[i], delta, true);
        }
        // The work arrays hold the grid again: the slots the last start overwrote and the
        // piece's (from the slot before it) get the grid's stages back; after the piece only
        // the travelled distances moved. The bounds and acceleration scales of the work
        // stages are not restored: every re-time writes them over its whole span before it
        // reads them (`fill`).
        cache.hold_grid(problem, cache.dirty.0.max(1)..cache.dirty.1);
        cache.hold_grid(problem, from.saturating_sub(1) + 1..end.min(n) + 2);
        for i in from.saturating_sub(1)..=n {
            cache.sigma[i + 1] = problem.nodes[i];
        }
        cache.dirty = (0, 0);
        // The last law was for the loop before the piece.
        self.last_span = None;
    }

    /// As [`Retimer::retime`](crate::retime::Retimer::retime), with `point` giving the rows
    /// at a point of a partial segment (`point(x, (from, to))`) for the start.
    pub(crate) fn retime<Q, const P: usize>(
        &mut self,
        state: RetimeState,
        changes: &Changes<'_>,
        point: &mut Q,
    ) -> Result<Retimed<'_>>
    where
        Q: FnMut(f64, (f64, f64)) -> Result<Stage<P>>,
    {
        let clock = Instant::now();
        self.last_span = None;
        let travel = self.problem.check(state, changes)?;
        let x0 = state.speed * state.speed;
        let at = self.problem.locate(travel, x0)?;
        self.place_start(at, point)?;
        let mut plan = self.meet(at.travel, x0, changes, state.speed)?;
        let n = self.problem.nodes.len() - 1;
        if plan.first == n + 1 {
            // The braking runs to the path's end: that is the law.
            let from = plan.braked_from.unwrap_or(plan.first);
            self.cache.ws.x.clear();
            self.cache.ws.x.extend_from_slice(&self.cache.brake);
            let solver = SolverInfo {
                status: SolveStatus::Exact,
                iterations: 0,
                seconds: clock.elapsed().as_secs_f64(),
            };
            let marks = (None, plan.limits_from, plan.overspeed);
            return Ok(self.finish(from, n + 1, marks, solver));
        }
        self.note_over_at_start(&mut plan, at.travel, changes);
        let (span, stop) = self.place_stop(&plan, changes);
        // The last probe computed the sets of exactly this problem.
        self.cache.ws.sets_ready = true;
        let (mut first, last) = (span.first, span.last);
        let cache = &mut self.cache;
        let chain = Chain {
            stages: &cache.work[first..=last],
            leans: &cache.leans[first..=last],
            sigma: &cache.sigma[first..=last],
            accel: Some(self.problem.base().1),
            ends: (Some(plan.x0), Some(span.end)),
        };
        let mut solver = windowed(chain, &mut cache.ws)?;
        if let Some(schedule) = &self.schedule {
            // From the time the law starts (after a braking start, when the braking ends),
            // the schedule's node times and middles from then: the minimal warp of those, from
            // the fastest law just solved.
            let mut start = state.time;
            if let Some(from) = plan.braked_from {
                for (k, pair) in cache.brake.windows(2).enumerate() {
                    let d = cache.sigma[from + k + 1] - cache.sigma[from + k];
                    start += 2.0 * d / (pair[0].max(0.0).sqrt() + pair[1].max(0.0).sqrt());
                }
            }
            let (work, sigma) = (&cache.work, &cache.sigma);
            warp::schedule_times(
                schedule.law.as_ref(),
                (first..=last).map(|w| {
                    if schedule.by_parameter {
                        sigma[w]
                    } else {
                        work[w].s
                    }
                }),
                start,
                (&mut cache.desired, &mut cache.middles),
                "schedule",
            )?;
            let fastest = std::mem::take(&mut cache.ws.x);
            let mut notes = Vec::new();
            let desired = warp::Desired {
                times: &cache.desired,
                middles: &cache.middles,
                smoothness: schedule.smoothness,
            };
            let (law, info) = warp::minimal_warp_law(chain, desired, &fastest, &mut notes)?;
            cache.ws.x = law;
            solver = info;
        }
        if let Some(from) = plan.braked_from {
            // The braking before the law: its states, then the law's from where it ends.
            let m = cache.brake.len() - 1;
            cache.ws.x.splice(0..0, cache.brake[..m].iter().copied());
            first = from;
        }
        solver.seconds = clock.elapsed().as_secs_f64();
        Ok(self.finish(
            first,
            last,
            (stop, plan.limits_from, plan.overspeed),
            solver,
        ))
    }

    /// The span from work node `first` to the path's end.
    fn to_end(&self, first: usize) -> Span {
        Span {
            first,
            last: self.problem.nodes.len(),
            end: self.problem.end,
        }
    }

    /// Meets the changes from the start at `travel` with squared speed `x0` (`speed` as
    /// given): as asked where the robot can; else from the earliest node it can (the
    /// changes ahead moved there); else, faster than the limits allow even where nothing
    /// changed (a push onto a loop whose wheels turn faster), braking as hard as the
    /// acceleration limit allows until a state the limits can be kept from. Leaves the
    /// stages and sets of the plan's problem.
    fn meet(&mut self, travel: f64, x0: f64, changes: &Changes<'_>, speed: f64) -> Result<Plan> {
        let first = self.start.first;
        let n = self.problem.nodes.len() - 1;
        let requested = first_change(changes, travel);
        let mut plan = Plan {
            first,
            x0,
            shift: travel,
            requested,
            limits_from: None,
            overspeed: None,
            braked_from: None,
        };
        let full = self.to_end(first);
        if self.feasible(full, x0, changes, travel) {
            return Ok(plan);
        }
        // The sets under the changes from the robot on: from any node after p on they are
        // those of the changes moved to node p too, so a probe at p recomputes only the sets
        // up to p (see `moved_to`).
        self.cache.spare.clear();
        self.cache.spare.extend_from_slice(&self.cache.ws.sets);
        if let Some(p) = gallop(self, first + 1, n + 1, |me, p| me.moved_to(p, x0, changes)) {
            plan.shift = self.cache.sigma[p];
            // The probe at p leaves the sets of the law's problem; the stages after p may
            // hold a later probe's, so they are filled again.
            self.moved_to(p, x0, changes);
            self.fill(full, changes, plan.shift, x0);
            plan.limits_from = requested.map(|r| Placement {
                requested: r,
                at: plan.shift,
            });
            return Ok(plan);
        }
        self.feasible(full, x0, changes, travel);
        let at = self.brake(full, x0).ok_or_else(|| Error::BoundaryTooFast {
            field: "state.speed",
            value: speed,
            largest: self
                .cache
                .ws
                .sets
                .first()
                .map_or(0.0, |s| s.1)
                .max(0.0)
                .sqrt(),
            note: " (the wheels cannot slow down in time for the limits ahead)",
        })?;
        plan.overspeed = Some(Placement {
            requested: travel,
            at: self.cache.sigma[at],
        });
        plan.braked_from = Some(first);
        plan.first = at;
        plan.x0 = self.cache.brake[self.cache.brake.len() - 1];
        self.start.first = at;
        self.feasible(self.to_end(at), plan.x0, changes, travel);
        Ok(plan)
    }

    /// A robot already over a new limit where it is meets it from the next node at best: says
    /// so in the plan (a change's placement, or, without a change ahead, an overspeed: the
    /// robot was pushed).
    fn note_over_at_start(&self, plan: &mut Plan, travel: f64, changes: &Changes<'_>) {
        if plan.limits_from.is_some() || plan.overspeed.is_some() {
            return;
        }
        let regime = self.problem.regimes(changes.limits, travel, plan.shift);
        let at = self.cache.sigma[plan.first + 1];
        if plan.x0 <= bound(self.start.unit, (travel, at), &regime, changes.zones) {
            return;
        }
        match plan.requested {
            Some(r) => plan.limits_from = Some(Placement { requested: r, at }),
            None => {
                plan.overspeed = Some(Placement {
                    requested: travel,
                    at,
                })
            }
        }
    }

    /// The span the law solves on, and the stop's placement: at the last grid node at or
    /// before the request, or the earliest after it the robot can stop at. Leaves the span's
    /// stages and sets.
    fn place_stop(&mut self, plan: &Plan, changes: &Changes<'_>) -> (Span, Option<Placement>) {
        let full = self.to_end(plan.first);
        let Some(want) = changes.stop else {
            return (full, None);
        };
        let (first, x0, shift, last) = (plan.first, plan.x0, plan.shift, full.last);
        let asked = self.cache.sigma[first + 1..=last]
            .partition_point(|&x| x <= want * (1.0 + 1e-12) + 1e-12)
            + first;
        // From rest a stop needs two segments (one to start, one to stop).
        let asked = asked.max(first + if x0 == 0.0 { 2 } else { 1 }).min(last);
        let stop_at = |me: &mut Self, k: usize| {
            let s = Span {
                first,
                last: k,
                end: 0.0,
            };
            me.feasible(s, x0, changes, shift)
        };
        // Rest is admissible at every node, so the path's end is always a stop.
        let k = gallop(self, asked, last, stop_at).unwrap_or(last);
        stop_at(self, k);
        let span = Span {
            first,
            last: k,
            end: 0.0,
        };
        let at = self.cache.sigma[k];
        (
            span,
            Some(Placement {
                requested: want,
                at,
            }),
        )
    }

    /// The law of work nodes `first..=last` with the squared speeds in `ws.x`: node times,
    /// and the view.
    fn finish(
        &mut self,
        first: usize,
        last: usize,
        (stop, limits_from, overspeed): (Option<Placement>, Option<Placement>, Option<Placement>),
        solver: SolverInfo,
    ) -> Retimed<'_> {
        let cache = &mut self.cache;
        let x = &cache.ws.x;
        cache.times.clear();
        cache.times.push(0.0);
        for i in 1..x.len() {
            let d = cache.sigma[first + i] - cache.sigma[first + i - 1];
            let v = x[i - 1].max(0.0).sqrt() + x[i].max(0.0).sqrt();
            let t = cache.times[i - 1] + 2.0 * d / v;
            cache.times.push(t);
        }
        self.last_span = Some((first, last));
        Retimed {
            nodes: &cache.sigma[first..=last],
            squared_speeds: &cache.ws.x,
            times: &cache.times,
            stop,
            limits_from,
            overspeed,
            solver,
        }
    }

    /// The hardest braking from `x0` at the start of `span` (the acceleration rows only; where
    /// they cannot be kept at all, halving the squared speed per segment), into `brake`, until
    /// a node whose controllable set (in `ws.sets`, for `span`) holds the state: that node (at
    /// the span's end, the end condition, however hard the last segments then brake).
    fn brake(&mut self, span: Span, x0: f64) -> Option<usize> {
        let am = Some(self.problem.base().1);
        let cache = &mut self.cache;
        cache.brake.clear();
        cache.brake.push(x0);
        let mut x = x0;
        for w in span.first..=span.last {
            let top = cache.ws.sets[w - span.first].1;
            if x <= top * (1.0 + 1e-9) + 1e-15 {
                return Some(w);
            }
            if w == span.last {
                // At the end the end condition holds, whatever the braking could reach.
                if let Some(last) = cache.brake.last_mut() {
                    *last = top;
                }
                return Some(w);
            }
            if w < span.last {
                let y = reachability::lowest_next(&cache.work[w], &cache.leans[w], am, x);
                // Where even the rows cannot be kept at this speed (they would not let it
                // fall), brake harder, beyond the acceleration limit too: rest is in every
                // controllable set, so the braking ends.
                x = if y < x { y } else { 0.5 * x };
                cache.brake.push(x);
            }
        }
        None
    }

    /// Writes the start stage (and a middle node) into the work arrays before grid node
    /// `at.segment + 1`; `point` samples the rows of a partial segment.
    fn place_start<Q, const P: usize>(&mut self, at: Located, point: &mut Q) -> Result<()>
    where
        Q: FnMut(f64, (f64, f64)) -> Result<Stage<P>>,
    {
        let (problem, cache) = (&self.problem, &mut self.cache);
        cache.hold_grid(problem, cache.dirty.0.max(1)..cache.dirty.1);
        let (j, travel) = (at.segment, at.travel);
        // Work index of grid node j is j + 1; the start goes there (or one before, with a
        // middle node after it).
        let w = j + 1;
        cache.dirty = (w - 1, w + 1);
        self.start = Start {
            first: if at.middle { j } else { j + 1 },
            scale: problem.unit[j].1,
            unit: 0.0,
            middle: None,
        };
        if at.at_node {
            cache.work[w] = problem.stages[j];
            cache.leans[w] = problem.leans[j];
            cache.sigma[w] = travel;
            self.start.unit = problem.unit[j].0;
            return Ok(());
        }
        let next = cache.sigma[w + 1];
        // The stage of a partial segment: its rows at the start, the middle and the end (from
        // inside), as the problem's stages have them.
        let mut stage_over = |from: f64, to: f64| -> Result<Stage<R>> {
            let window = (from, to);
            let mut st: Stage<R> = point(from, window)?.widen();
            let delta = to - from;
            st.add_segment_point(&point(0.5 * (from + to), window)?, 0.5, delta);
            st.add_segment_point(&point(to, window)?, 1.0, delta);
            Ok(st)
        };
        if at.middle {
            let mid = 0.5 * (travel + next);
            cache.work[w - 1] = stage_over(travel, mid)?;
            cache.work[w] = stage_over(mid, next)?;
            cache.leans[w - 1] = Lean::new(&cache.work[w - 1], mid - travel, true);
            cache.leans[w] = Lean::new(&cache.work[w], next - mid, true);
            cache.sigma[w - 1] = travel;
            cache.sigma[w] = mid;
            // The middle node's unit bound: the least of the samples around it and of the
            // grid segment's start node, which the linear law between the three nodes stays
            // under.
            let least = [
                cache.work[w - 1].b_max,
                cache.work[w].b_max,
                problem.unit[j].0,
            ]
            .into_iter()
            .fold(f64::INFINITY, f64::min);
            self.start.middle = Some(least);
            self.start.unit = cache.work[w - 1].b_max;
        } else {
            cache.work[w] = stage_over(travel, next)?;
            cache.leans[w] = Lean::new(&cache.work[w], next - travel, true);
            cache.sigma[w] = travel;
            self.start.unit = cache.work[w].b_max;
        }
        Ok(())
    }

    /// Whether the robot at `x0` can meet `changes` (limits and zones from `shift` on) on
    /// `span`: the controllable set of its first node holds `x0`. Leaves the span's stages
    /// filled and its sets in `ws.sets`.
    pub(super) fn feasible(
        &mut self,
        span: Span,
        x0: f64,
        changes: &Changes<'_>,
        shift: f64,
    ) -> bool {
        self.fill(span, changes, shift, x0);
        let (first, last) = (span.first, span.last);
        let cache = &mut self.cache;
        let ok = reachability::backward(
            &cache.work[first..=last],
            &cache.leans[first..=last],
            Some(self.problem.base().1),
            Some(span.end),
            &mut cache.ws.sets,
        )
        .is_ok();
        ok && x0 <= cache.ws.sets[0].1 * (1.0 + 1e-9) + 1e-15
    }

    /// Whether the robot at `x0` meets the changes ahead moved to work node `p`, on the whole
    /// path; leaves that problem's stages and sets.
    ///
    /// With the changes from the robot on, `spare` holds the sets. Moving the changes ahead
    /// to $\sigma_p$ alters no node after `p` (each such node's bound is the lowest limit
    /// on its adjacent segments, which lie after $\sigma_p$ where both problems have the same
    /// limits) nor segment `p`'s acceleration, so the sets from `p + 1` on are `spare`'s and
    /// only those up to `p` are computed again: a probe costs O(p - first).
    fn moved_to(&mut self, p: usize, x0: f64, changes: &Changes<'_>) -> bool {
        let first = self.start.first;
        let span = self.to_end(first);
        let shift = self.cache.sigma[p];
        if p >= span.last || self.cache.spare.len() != span.last - first + 1 {
            return self.feasible(span, x0, changes, shift);
        }
        let prefix = Span {
            first,
            last: p,
            end: 0.0,
        };
        self.fill(prefix, changes, shift, x0);
        let am = self.problem.base().1;
        let cache = &mut self.cache;
        let sets = &mut cache.ws.sets;
        sets.clear();
        sets.extend_from_slice(&cache.spare);
        let ok = reachability::sets_before(
            &cache.work[first..=p + 1],
            &cache.leans[first..=p + 1],
            Some(am),
            &mut sets[..=p + 1 - first],
        )
        .is_ok();
        ok && x0 <= sets[0].1 * (1.0 + 1e-9) + 1e-15
    }

    /// Rescales the stages of `span` for `changes` (those ahead of the start taking effect
    /// from `shift` on at the earliest) and fixes the start's bound at its state `x0`.
    fn fill(&mut self, span: Span, changes: &Changes<'_>, shift: f64, x0: f64) {
        let (problem, cache, start) = (&self.problem, &mut self.cache, &self.start);
        let am0 = problem.base().1;
        let regime = problem.regimes(changes.limits, cache.sigma[span.first], shift);
        for w in span.first..=span.last {
            let here = cache.sigma[w];
            let prev = if w > span.first {
                cache.sigma[w - 1]
            } else {
                here
            };
            // The segment after a stop counts too: a probe's last node is not always the end.
            let next = cache.sigma.get(w + 1).copied().unwrap_or(here);
            // Grid node w - 1, or the start and the middle node of its segment.
            let (unit, strict) = match (w - span.first, start.middle) {
                (0, _) => (x0, start.scale),
                (1, Some(middle)) => (middle, start.scale),
                _ => problem.unit[w - 1],
            };
            let b = if w == span.first {
                x0
            } else {
                bound(unit, (prev, next), &regime, changes.zones)
            };
            let a = regime.lowest(here, next).1;
            let st = &mut cache.work[w];
            st.b_max = b;
            st.accel_scale = strict * a / am0;
        }
    }
}

/// The squared-speed bound of a node with unit bound `unit` whose adjacent segments span
/// `[prev, next]`: the lowest wheel-speed limit in force there, and the zones that reach it
/// (those ahead of the robot moved as the regimes' changes are).
fn bound(unit: f64, (prev, next): (f64, f64), regime: &Regimes<'_>, zones: &[SpeedZone]) -> f64 {
    let u = regime.lowest(prev, next).0;
    let mut b = unit * u * u;
    // Sampled for the problem's limit U0, the rows' inflation F(U0) = 1 + f grows to at most
    // 1 + f (V/U0)^2 when certified for a limit V (its terms are linear and quadratic in V).
    // Any V in [U0, U] certifies the law for the raised limit U; the bound
    // V^2 ((1 + f) / (1 + f (V/U0)^2))^2 is largest at V = U0 / sqrt(f), so a limit raised
    // past that takes the bound there: raising a limit never slows the law.
    let u0 = regime.base.0;
    if u > u0 && regime.inflation > 0.0 {
        let f = regime.inflation;
        let v = u.min(u0 / f.sqrt()).max(u0);
        let ratio = v / u0;
        b = unit * v * v * ((1.0 + f) / (1.0 + f * ratio * ratio)).powi(2);
    }
    for z in zones {
        let from = if z.from >= regime.travel {
            z.from.max(regime.shift)
        } else {
            z.from
        };
        if from <= next && z.to >= prev {
            b = b.min(z.speed * z.speed);
        }
    }
    b
}

/// The limit regimes of a re-time: the refiner's margined limits, then each change from its
/// `from` on (moved to `shift` if it lies ahead of the robot at `travel`).
struct Regimes<'a> {
    limits: &'a [LimitChange],
    travel: f64,
    shift: f64,
    base: (f64, f64),
    /// The problem's margin, which tightens each change as it does the problem's limits.
    margin: f64,
    inflation: f64,
}

impl Regimes<'_> {
    /// The lowest margined $(U_m, A_m)$ in force anywhere on `[lo, hi)` (a regime that starts
    /// where a segment ends does not act on it).
    fn lowest(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (mut u, mut a) = (f64::INFINITY, f64::INFINITY);
        let mut current = self.base;
        let mut start = f64::NEG_INFINITY;
        for c in self.limits {
            let from = if c.from >= self.travel {
                c.from.max(self.shift)
            } else {
                c.from
            };
            // The regime before this change, [start, from), where it is not empty.
            if from > start && start < hi && from > lo {
                u = u.min(current.0);
                a = a.min(current.1);
            }
            let (u_c, a_c) = Limits {
                wheel_speed: c.wheel_speed,
                wheel_accel: c.wheel_accel,
                margin: self.margin,
            }
            .margined();
            current = (u_c, a_c.unwrap_or(current.1));
            start = start.max(from);
        }
        if start < hi {
            u = u.min(current.0);
            a = a.min(current.1);
        }
        (u, a)
    }
}

/// The least `k` in `[lo, hi]` with `ok(k)`, if `ok(hi)`: probes at `lo`, `lo + 1`,
/// `lo + 3`, `lo + 7`, ... and then by bisection within the last step, so that probes whose
/// cost grows with `k - lo` cost a small multiple of the answer's.
fn gallop<T>(
    me: &mut T,
    lo: usize,
    hi: usize,
    mut ok: impl FnMut(&mut T, usize) -> bool,
) -> Option<usize> {
    if lo > hi {
        return None;
    }
    let (mut below, mut at, mut step) = (lo, lo, 1);
    while !ok(me, at) {
        if at == hi {
            return None;
        }
        below = at + 1;
        at = (at + step).min(hi);
        step *= 2;
    }
    // ok(at), and every probe below `below` failed.
    let (mut a, mut b) = (below, at);
    while a < b {
        let mid = a + (b - a) / 2;
        if ok(me, mid) {
            b = mid;
        } else {
            a = mid + 1;
        }
    }
    Some(b)
}

/// The earliest distance a limit change or zone asks to start at.
fn first_change(changes: &Changes<'_>, travel: f64) -> Option<f64> {
    let limits = changes.limits.iter().map(|c| c.from);
    let zones = changes.zones.iter().map(|z| z.from);
    limits
        .chain(zones)
        .filter(|&f| f >= travel)
        .reduce(f64::min)
}
