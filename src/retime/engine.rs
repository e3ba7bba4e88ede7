//! The re-timing engine both re-timers share: the problem's stages with their unit bounds,
//! the work buffers a re-time fills (so that it allocates nothing), the limit regimes in
//! force along the grid, and the passes on the rest of the chain.

use super::changes::{Changes, LimitChange, Placement, RetimeState, Retimed, SpeedZone};
use crate::error::{finite, non_negative, scale, Error, Result};
use crate::refine::chain::Chain;
use crate::refine::chain::{self, Lean};
use crate::refine::problem::Stage;
use crate::refine::reachability::{self, Workspace};
use crate::refine::results::{SolveStatus, SolverInfo};
use crate::refine::settings::Limits;
use crate::refine::windowed::windowed;

/// The re-timing machinery of one problem (one robot's, or a shared warp's with `R` rows),
/// whatever samples the rows of a partial segment at the start.
#[derive(Debug, Clone)]
pub(crate) struct Core<const R: usize> {
    /// The problem's node stages (speed bounds for its margined limit), their rows for the
    /// pass and the grid.
    pub(super) stages: Vec<Stage<R>>,
    pub(super) base_leans: Vec<Lean<R>>,
    pub(super) nodes: Vec<f64>,
    /// Per node the speed bound at a unit wheel-speed limit and `strict`'s acceleration scale.
    pub(super) unit: Vec<(f64, f64)>,
    /// The stages a re-time solves: the problem's, rescaled. Index `i + 1` holds grid node
    /// `i`, so that the start (and a middle node, see [`Retimer::retime`]) fit before it.
    pub(super) work: Vec<Stage<R>>,
    /// The work stages' rows for the pass, aligned with `work`.
    pub(super) leans: Vec<Lean<R>>,
    pub(super) sigma: Vec<f64>,
    pub(super) ws: Workspace,
    pub(super) times: Vec<f64>,
    /// The problem's limits (an acceleration limit among them): their margin tightens every
    /// change.
    pub(super) limits: Limits,
    /// A bound of the sampled loop's inflation $F - 1$ at the problem's limit
    /// ([`ClosedLoopGeometry::tick_inflation_bound`]): the bounds were sampled for that limit,
    /// and a raised one scales them down by it.
    pub(super) inflation: f64,
    /// Squared end speed of the problem.
    pub(super) end: f64,
    /// `strict`'s acceleration scale of the grid segment the start is in.
    pub(super) start_scale: f64,
    /// The unit speed bound of the middle node, when the start has one.
    pub(super) middle: Option<f64>,
    /// The unit speed bound at the start itself.
    pub(super) start_unit: f64,
    /// The work slots the last start overwrote, which hold grid nodes again before the next.
    pub(super) dirty: (usize, usize),
    /// The controllable sets under the changes from the robot on (see `moved_to`).
    pub(super) spare: Vec<(f64, f64)>,
    /// The work index of this re-time's start.
    pub(super) first: usize,
    /// The states of a braking start (see `brake`).
    pub(super) brake: Vec<f64>,
    /// The work span of the last re-time's law.
    pub(super) last_span: Option<(usize, usize)>,
}

/// Where a re-time solves: the slice of the work arrays and its end condition.
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub(super) first: usize,
    pub(super) last: usize,
    pub(super) end: f64,
}

impl<const R: usize> Core<R> {
    /// The problem's margined $(U_m, A_m)$.
    pub(super) fn base(&self) -> (f64, f64) {
        let (um, am) = self.limits.margined();
        (um, am.unwrap_or(f64::INFINITY))
    }

    /// The limits in force along the grid: `limits` from their places (those ahead of
    /// `travel` from `shift` on at the earliest) over this core's own.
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

    /// The machinery for the problem of `stages` and `nodes` (speed bounds for the
    /// margined limit), with `strict`'s acceleration `scales` per segment, the problem's
    /// `limits` (an acceleration limit among them) and the squared end speed.
    pub(crate) fn new(
        (stages, nodes): (&[Stage<R>], &[f64]),
        scales: &[f64],
        limits: Limits,
        end: f64,
    ) -> Self {
        let um = limits.margined().0;
        let unit = stages
            .iter()
            .enumerate()
            .map(|(i, s)| (s.b_max / (um * um), scales.get(i).copied().unwrap_or(1.0)))
            .collect();
        // Pruned once: every re-time runs the passes on them.
        let leans = chain::leans(stages, nodes, true);
        let leans = &leans[..];
        let mut work = Vec::with_capacity(stages.len() + 1);
        work.push(stages[0]);
        work.extend_from_slice(stages);
        let mut sigma = Vec::with_capacity(stages.len() + 1);
        sigma.push(0.0);
        sigma.extend_from_slice(nodes);
        let mut work_leans = Vec::with_capacity(stages.len() + 1);
        work_leans.push(Lean::empty());
        work_leans.extend_from_slice(leans);
        let n = work.len();
        let ws = Workspace {
            x: Vec::with_capacity(n),
            sets: Vec::with_capacity(n),
            feasible: Vec::with_capacity(n),
            sets_ready: false,
        };
        Core {
            stages: stages.to_vec(),
            base_leans: leans.to_vec(),
            nodes: nodes.to_vec(),
            unit,
            work,
            leans: work_leans,
            sigma,
            ws,
            times: Vec::with_capacity(n),
            limits,
            inflation: 0.0,
            end,
            start_scale: 1.0,
            middle: None,
            start_unit: 0.0,
            dirty: (0, 0),
            spare: Vec::with_capacity(n),
            first: 0,
            brake: Vec::with_capacity(n),
            last_span: None,
        }
    }

    /// Replaces grid nodes `from..from + new.len()` by `new` (stage, travelled distance and
    /// unit speed bound each, no `strict` tightening) and moves every node from `from +
    /// new.len()` on by `delta`: a piece of closed loop spliced in (see [`Retimer::splice`]).
    /// The rows of the segments into and out of the piece are recomputed.
    pub(crate) fn splice(&mut self, from: usize, new: &[(Stage<R>, f64, f64)], delta: f64) {
        let n = self.nodes.len() - 1;
        let end = (from + new.len()).min(n + 1);
        for (k, &(stage, sigma, unit)) in new.iter().enumerate() {
            let i = from + k;
            self.stages[i] = stage;
            self.nodes[i] = sigma;
            self.unit[i] = (unit, 1.0);
        }
        for i in end..=n {
            self.nodes[i] += delta;
        }
        // Segment lengths change into, within and out of the piece.
        for i in from.saturating_sub(1)..end.min(n) {
            self.base_leans[i] =
                Lean::new(&self.stages[i], self.nodes[i + 1] - self.nodes[i], true);
        }
        // The work arrays hold the grid again, from the slot before the piece on.
        for i in from.saturating_sub(1)..=n {
            self.work[i + 1] = self.stages[i];
            self.leans[i + 1] = self.base_leans[i];
            self.sigma[i + 1] = self.nodes[i];
        }
        self.dirty = (0, 0);
    }

    /// As [`Retimer::retime`], with `point` giving the rows at a point of a partial segment
    /// (`point(x, (from, to))`) for the start.
    pub(crate) fn retime<Q, const P: usize>(
        &mut self,
        state: RetimeState,
        changes: &Changes<'_>,
        point: &mut Q,
    ) -> Result<Retimed<'_>>
    where
        Q: FnMut(f64, (f64, f64)) -> Result<Stage<P>>,
    {
        let solver_start = std::time::Instant::now();
        self.last_span = None;
        let travel = self.check(state, changes)?;
        let mut x0 = state.speed * state.speed;
        // The grid node at or before the state, and whether the state is that node.
        let nodes = &self.nodes;
        let n = nodes.len() - 1;
        let span_of = |i: usize| nodes[i + 1] - nodes[i];
        let mut j = nodes
            .partition_point(|&x| x <= travel)
            .saturating_sub(1)
            .min(n - 1);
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
        let travel = if at_node { nodes[j] } else { travel };
        // Work index of grid node j is j + 1; the start goes there (or one before, with a
        // middle node after it).
        // From rest, a segment that ends at rest (a corner, or the path's end) cannot be
        // crossed at one path acceleration: a middle node splits it.
        let rest_next = self.unit[j + 1].0 == 0.0 || (j + 1 == n && self.end == 0.0);
        let needs_middle = x0 == 0.0 && rest_next;
        // At rest on a node before such a segment: the partial start, split.
        let at_node = at_node && !needs_middle;
        let mut first = if needs_middle { j } else { j + 1 };
        self.first = first;
        self.place_start(j, travel, (at_node, needs_middle), point)?;
        // The limits and zones as asked; where the robot cannot meet them, from the earliest
        // node it can.
        let requested = first_change(changes, travel);
        let mut shift = travel;
        let mut limits_from = None;
        let mut full = Span {
            first,
            last: n + 1,
            end: self.end,
        };
        // Where a robot too fast for the limits brakes, and from which node it keeps them.
        let mut overspeed = None;
        let mut braked_from = None;
        if !self.feasible(full, x0, changes, travel) {
            // The sets under the changes from the robot on: from any node after p on they are
            // those of the changes moved to node p too, so a probe at p recomputes only the
            // sets up to p (see `moved_to`).
            self.spare.clear();
            self.spare.extend_from_slice(&self.ws.sets);
            let found = gallop(self, first + 1, n + 1, |me, p| me.moved_to(p, x0, changes));
            if let Some(p) = found {
                shift = self.sigma[p];
                // The probe at p leaves the sets of the law's problem; the stages after p may
                // hold a later probe's, so they are filled again.
                self.moved_to(p, x0, changes);
                self.fill(full, changes, shift, x0);
                limits_from = requested.map(|r| Placement {
                    requested: r,
                    at: shift,
                });
            } else {
                // Faster than the limits allow even where nothing changed (a push onto a
                // loop whose wheels turn faster): brake as hard as the acceleration limit
                // allows until the state is one the limits can be kept from, and say where.
                self.feasible(full, x0, changes, travel);
                let at = self.brake(full, x0).ok_or_else(|| Error::BoundaryTooFast {
                    field: "state.speed",
                    value: state.speed,
                    largest: self.ws.sets.first().map_or(0.0, |s| s.1).max(0.0).sqrt(),
                    note: " (the wheels cannot slow down in time for the limits ahead)",
                })?;
                overspeed = Some(Placement {
                    requested: travel,
                    at: self.sigma[at],
                });
                braked_from = Some(first);
                first = at;
                x0 = self.brake[self.brake.len() - 1];
                self.first = first;
                full = Span {
                    first,
                    last: n + 1,
                    end: self.end,
                };
                self.feasible(full, x0, changes, travel);
            }
        }
        if first == n + 1 {
            // The braking runs to the path's end: that is the law.
            let from = braked_from.unwrap_or(first);
            self.ws.x.clear();
            self.ws.x.extend_from_slice(&self.brake);
            let solver = SolverInfo {
                status: SolveStatus::Exact,
                iterations: 0,
                seconds: solver_start.elapsed().as_secs_f64(),
            };
            return Ok(self.finish(from, n + 1, (None, limits_from, overspeed), solver));
        }
        // A robot already over a new limit where it is meets it from the next node at best.
        let regime = self.regimes(changes.limits, travel, shift);
        let here = (travel, self.sigma[first + 1]);
        let over = x0 > bound(self.start_unit, here, &regime, changes.zones);
        if limits_from.is_none() && overspeed.is_none() && over {
            let at = self.sigma[first + 1];
            match requested {
                Some(r) => limits_from = Some(Placement { requested: r, at }),
                // Over the limits in force without a change ahead: the robot was pushed.
                None => {
                    overspeed = Some(Placement {
                        requested: travel,
                        at,
                    })
                }
            }
        }
        // The stop: at the last grid node at or before the request, or the earliest after it.
        let mut span = full;
        let mut stop = None;
        if let Some(want) = changes.stop {
            let asked = self.sigma[first + 1..=n + 1]
                .partition_point(|&x| x <= want * (1.0 + 1e-12) + 1e-12)
                + first;
            // From rest a stop needs two segments (one to start, one to stop).
            let asked = asked.max(first + if x0 == 0.0 { 2 } else { 1 }).min(n + 1);
            let stop_at = |me: &mut Self, k: usize| {
                let s = Span {
                    first,
                    last: k,
                    end: 0.0,
                };
                me.feasible(s, x0, changes, shift)
            };
            // Rest is admissible at every node, so the path's end is always a stop.
            let k = gallop(self, asked, n + 1, stop_at).unwrap_or(n + 1);
            stop_at(self, k);
            span = Span {
                first,
                last: k,
                end: 0.0,
            };
            stop = Some(Placement {
                requested: want,
                at: self.sigma[k],
            });
        }
        // The last probe computed the sets of exactly this problem.
        self.ws.sets_ready = true;
        let (mut first, last) = (span.first, span.last);
        let chain = Chain {
            stages: &self.work[first..=last],
            leans: &self.leans[first..=last],
            sigma: &self.sigma[first..=last],
            accel: Some(self.base().1),
            ends: (Some(x0), Some(span.end)),
        };
        let mut solver = windowed(chain, &mut self.ws)?;
        if let Some(from) = braked_from {
            // The braking before the law: its states, then the law's from where it ends.
            let m = self.brake.len() - 1;
            self.ws.x.splice(0..0, self.brake[..m].iter().copied());
            first = from;
        }
        solver.seconds = solver_start.elapsed().as_secs_f64();
        Ok(self.finish(first, last, (stop, limits_from, overspeed), solver))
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
        let x = &self.ws.x;
        self.times.clear();
        self.times.push(0.0);
        for i in 1..x.len() {
            let d = self.sigma[first + i] - self.sigma[first + i - 1];
            let v = x[i - 1].max(0.0).sqrt() + x[i].max(0.0).sqrt();
            let t = self.times[i - 1] + 2.0 * d / v;
            self.times.push(t);
        }
        self.last_span = Some((first, last));
        Retimed {
            nodes: &self.sigma[first..=last],
            squared_speeds: &self.ws.x,
            times: &self.times,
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
        self.brake.clear();
        self.brake.push(x0);
        let mut x = x0;
        let am = Some(self.base().1);
        for w in span.first..=span.last {
            let top = self.ws.sets[w - span.first].1;
            if x <= top * (1.0 + 1e-9) + 1e-15 {
                return Some(w);
            }
            if w == span.last {
                // At the end the end condition holds, whatever the braking could reach.
                if let Some(last) = self.brake.last_mut() {
                    *last = top;
                }
                return Some(w);
            }
            if w < span.last {
                let y = reachability::lowest_next(&self.work[w], &self.leans[w], am, x);
                // Where even the rows cannot be kept at this speed (they would not let it
                // fall), brake harder, beyond the acceleration limit too: rest is in every
                // controllable set, so the braking ends.
                x = if y < x { y } else { 0.5 * x };
                self.brake.push(x);
            }
        }
        None
    }

    /// Validates the state and the changes; returns the travelled distance.
    fn check(&self, state: RetimeState, changes: &Changes<'_>) -> Result<f64> {
        let total = self.nodes[self.nodes.len() - 1];
        let travel = finite("state.travel", state.travel)?;
        if !(0.0..=total).contains(&travel) {
            return Err(Error::OutOfRange {
                field: "state.travel",
                range: "[0, the geometry's travel]",
                value: travel,
                note: "",
            });
        }
        non_negative("state.speed", state.speed)?;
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

    /// Writes the start stage (and a middle node) into the work arrays before grid node
    /// `j + 1`: `travel` is in grid segment `j` (at its start node when `at_node`); `point`
    /// samples the rows of a partial segment.
    fn place_start<Q, const P: usize>(
        &mut self,
        j: usize,
        travel: f64,
        (at_node, middle): (bool, bool),
        point: &mut Q,
    ) -> Result<()>
    where
        Q: FnMut(f64, (f64, f64)) -> Result<Stage<P>>,
    {
        for w in self.dirty.0.max(1)..self.dirty.1 {
            self.work[w] = self.stages[w - 1];
            self.leans[w] = self.base_leans[w - 1];
            self.sigma[w] = self.nodes[w - 1];
        }
        let w = j + 1;
        self.dirty = (w - 1, w + 1);
        self.start_scale = self.unit[j].1;
        self.middle = None;
        if at_node {
            self.work[w] = self.stages[j];
            self.leans[w] = self.base_leans[j];
            self.sigma[w] = travel;
            self.start_unit = self.unit[j].0;
            return Ok(());
        }
        let next = self.sigma[w + 1];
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
        if middle {
            let mid = 0.5 * (travel + next);
            self.work[w - 1] = stage_over(travel, mid)?;
            self.work[w] = stage_over(mid, next)?;
            self.leans[w - 1] = Lean::new(&self.work[w - 1], mid - travel, true);
            self.leans[w] = Lean::new(&self.work[w], next - mid, true);
            self.sigma[w - 1] = travel;
            self.sigma[w] = mid;
            // The middle node's unit bound: the least of the samples around it and of the
            // grid segment's start node, which the linear law between the three nodes stays
            // under.
            let least = [self.work[w - 1].b_max, self.work[w].b_max, self.unit[j].0]
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            self.middle = Some(least);
            self.start_unit = self.work[w - 1].b_max;
        } else {
            self.work[w] = stage_over(travel, next)?;
            self.leans[w] = Lean::new(&self.work[w], next - travel, true);
            self.sigma[w] = travel;
            self.start_unit = self.work[w].b_max;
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
        let ok = reachability::backward(
            &self.work[first..=last],
            &self.leans[first..=last],
            Some(self.base().1),
            Some(span.end),
            &mut self.ws.sets,
        )
        .is_ok();
        ok && x0 <= self.ws.sets[0].1 * (1.0 + 1e-9) + 1e-15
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
        let first = self.first;
        let last = self.sigma.len() - 1;
        let shift = self.sigma[p];
        let span = Span {
            first,
            last,
            end: self.end,
        };
        if p >= last || self.spare.len() != last - first + 1 {
            return self.feasible(span, x0, changes, shift);
        }
        let prefix = Span {
            first,
            last: p,
            end: 0.0,
        };
        self.fill(prefix, changes, shift, x0);
        let am = self.base().1;
        let sets = &mut self.ws.sets;
        sets.clear();
        sets.extend_from_slice(&self.spare);
        let ok = reachability::sets_before(
            &self.work[first..=p + 1],
            &self.leans[first..=p + 1],
            Some(am),
            &mut sets[..=p + 1 - first],
        )
        .is_ok();
        ok && x0 <= sets[0].1 * (1.0 + 1e-9) + 1e-15
    }

    /// Rescales the stages of `span` for `changes` (those ahead of the start taking effect
    /// from `shift` on at the earliest) and fixes the start's bound at its state `x0`.
    fn fill(&mut self, span: Span, changes: &Changes<'_>, shift: f64, x0: f64) {
        let am0 = self.base().1;
        let regime = self.regimes(changes.limits, self.sigma[span.first], shift);
        for w in span.first..=span.last {
            let here = self.sigma[w];
            let prev = if w > span.first {
                self.sigma[w - 1]
            } else {
                here
            };
            // The segment after a stop counts too: a probe's last node is not always the end.
            let next = self.sigma.get(w + 1).copied().unwrap_or(here);
            // Grid node w - 1, or the start and the middle node of its segment.
            let (unit, strict) = match w - span.first {
                0 => (x0, self.start_scale),
                1 if self.middle.is_some() => (self.middle.unwrap_or(0.0), self.start_scale),
                _ => self.unit[w - 1],
            };
            let b = if w == span.first {
                x0
            } else {
                bound(unit, (prev, next), &regime, changes.zones)
            };
            let a = regime.lowest(here, next).1;
            let st = &mut self.work[w];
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
