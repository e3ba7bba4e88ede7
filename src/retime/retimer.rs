//! The [`Retimer`] of one robot: the refiner's stages kept once, a re-time of the rest of the
//! law from a state, and the splice of the closed loop after a push.

use serde::Serialize;
use std::sync::Arc;

use super::changes::{Changes, Goal, RetimeState, Retimed};
use super::engine::{Core, Schedule};
use super::piece::piece_until;
use crate::error::{finite, Error, Result, Why};
use crate::geometry::{ClosedLoopGeometry, GeometrySample, Progress};
use crate::path::Path;
use crate::refine::discretise::{discretise, Discretisation};
use crate::refine::discretise::{sample_point, SampleRule};
use crate::refine::problem::{Stage, NODE_ROWS};
use crate::refine::refiner::Refiner;
use crate::refine::results::{Objective, Refined};
use crate::refine::settings::{Limits, RefineSettings};
use crate::steering::{Pose, Switching};

/// Re-times the rest of a refinement problem's path from the robot's current state.
///
/// Built once from a [`Refiner`] (an acceleration limit is required: without one the speed
/// may jump and there is nothing to re-time): it solves the time-optimal law once
/// ([`Retimer::original`], with `strict`'s tightening if the settings ask for it, which every
/// re-time keeps), and keeps the stages and every buffer a re-time needs.
#[derive(Debug, Clone)]
pub struct Retimer<'g> {
    /// The refiner's closed loop, its limits and settings, and how it samples the loop: what
    /// a splice needs to discretise a piece as the refiner does.
    geometry: &'g ClosedLoopGeometry,
    limits: Limits,
    settings: RefineSettings,
    pub(super) rule: SampleRule,
    original: Refined,
    pub(super) core: Core<NODE_ROWS>,
    /// Pieces of closed loop spliced in after pushes, in order of travelled distance: those
    /// that end after the last push.
    pub(super) pieces: Vec<Piece>,
    /// Where the last piece dropped behind the robot ended and the stored loop's shift after
    /// it: what the pieces no re-time can reach again leave (so that many pushes cost the
    /// pieces ahead, not every one since the start).
    pub(super) behind: Option<(f64, f64)>,
    /// The stored loop, shared with the followers that correct their progress along it.
    stored: Arc<ClosedLoopGeometry>,
}

/// A piece of closed loop integrated from a measured pose (see [`Retimer::splice`]).
#[derive(Debug, Clone)]
pub(super) struct Piece {
    /// The re-timer's travelled distance where it starts and where it rejoins the stored
    /// loop.
    pub(super) from: f64,
    pub(super) to: f64,
    /// The path arc length where its sub-path starts.
    s_from: f64,
    /// Its loop, from 0 at `from`.
    geometry: ClosedLoopGeometry,
    /// How it is sampled (where both chattering directions are constrained on it).
    rule: SampleRule,
    /// How far the stored loop's travelled distance is moved after it.
    shift_after: f64,
}

/// What a splice did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Splice {
    /// The travelled distance where the piece rejoins the stored loop, or `None` when it runs
    /// to the path's end.
    pub rejoin: Option<f64>,
    /// How far the stored loop's travelled distance after the piece moved (m).
    pub delta: f64,
    /// Grid nodes moved onto the piece.
    pub nodes: usize,
}

impl<'g> Retimer<'g> {
    /// Solves the refiner's time-optimal law and keeps what re-timing needs.
    ///
    /// # Errors
    /// [`Error::Unsupported`] without an acceleration limit; the refiner's errors for its
    /// time-optimal law.
    pub fn new(refiner: &Refiner<'g>) -> Result<Self> {
        Self::with_goal(refiner, Goal::Fastest)
    }

    /// A re-timer whose laws minimise `goal`: with [`Goal::Schedule`] the original law is the
    /// refiner's minimal warp of the schedule ([`Objective::MinimalWarp`]), and every re-time
    /// the minimal warp of the schedule's times from the state's [`RetimeState::time`] on.
    ///
    /// # Errors
    /// As [`Retimer::new`], and the refiner's errors for the minimal warp.
    pub fn with_goal(refiner: &Refiner<'g>, goal: Goal) -> Result<Self> {
        let limits = *refiner.limits();
        if limits.wheel_accel.is_none() {
            return Err(Error::Unsupported {
                field: "limits.wheel_accel",
                why: Why::RetimeWithoutAccel,
            });
        }
        let (original, scales) = match &goal {
            Goal::Fastest => refiner.solve_scaled(Objective::TimeOptimal)?,
            Goal::Schedule(law) => refiner.solve_scaled(Objective::MinimalWarp(law.as_ref()))?,
        };
        let end = refiner.settings().boundary.end_speed.map_or(0.0, |v| v * v);
        let inflation = refiner
            .geometry()
            .tick_inflation_bound(refiner.rule().wheel_step);
        let mut core = Core::new(
            (refiner.stages_unscaled(), refiner.nodes()),
            &scales,
            limits,
            (end, inflation),
        );
        if let Goal::Schedule(law) = goal {
            core.schedule = Some(Schedule {
                law,
                by_parameter: false,
                smoothness: refiner.settings().smoothness,
            });
        }
        Ok(Retimer {
            stored: Arc::new(refiner.geometry().clone()),
            geometry: refiner.geometry(),
            limits,
            settings: refiner.settings().clone(),
            rule: refiner.rule(),
            original,
            core,
            pieces: Vec::new(),
            behind: None,
        })
    }

    /// The refiner's law for the goal (time-optimal, or the minimal warp of the schedule), as
    /// [`Refiner::solve`] gives it.
    pub fn original(&self) -> &Refined {
        &self.original
    }

    /// The refiner's limits, which the re-times change.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The refiner's settings.
    pub fn settings(&self) -> &RefineSettings {
        &self.settings
    }

    /// The travelled distance at the path's end, with the splices so far.
    pub fn travel(&self) -> f64 {
        self.core.problem.nodes[self.core.problem.nodes.len() - 1]
    }

    /// Splices in the closed loop from a measured `pose` at travelled distance `travel` (a
    /// robot pushed off its predicted curve): integrated from the pose along the path until
    /// it rejoins the stored loop, whose heading it approaches at $1/(L\sin\phi)$ per metre.
    /// The grid nodes on the piece are moved onto it (as many, evenly in its travelled
    /// distance), and the stored loop after it goes on with its travelled distance moved by
    /// what the piece adds; later re-times and the follower's law use the spliced loop.
    ///
    /// The piece rejoins where its heading is within $10^{-6}$ rad of the stored one at the
    /// same path arc length, with the same switching state (the robot back on the path for the
    /// sign law); the piece is integrated over $15\thinspace L\sin\phi$ plus twice the pose's distance
    /// from the path, doubled until it rejoins or reaches the end.
    ///
    /// # Errors
    /// As [`ClosedLoopGeometry::new`] for the piece, and a `travel` or pose that is not finite.
    pub fn splice(&mut self, path: &Arc<dyn Path>, travel: f64, pose: Pose) -> Result<Splice> {
        let travel = finite("travel", travel)?;
        Pose::new(pose.x, pose.y, pose.heading)?;
        let steering = *self.geometry.steering();
        let here = path.project(pose.position(), Some(self.sample(travel).s));
        let off = (pose.position() - here.point).norm();
        // The grid nodes after the robot.
        let n = self.core.problem.nodes.len() - 1;
        let first = self.core.problem.nodes.partition_point(|&x| x <= travel);
        // The piece and, where it rejoins, its node there, its last grid node (the first at
        // or after the rejoin, whose path arc length the piece must reach) and the piece's
        // travelled distance there.
        let join = |piece: &ClosedLoopGeometry, s_from: f64, x: f64| {
            let s = piece.sample(x).s + s_from;
            let at = self.stored_travel(s)?;
            let r = self.core.problem.nodes.partition_point(|&y| y < at).min(n);
            let s_r = self.core.problem.stages[r].s - s_from;
            let (x_r, _) = piece.travel_at(s_r.max(0.0))?;
            Some((x, r, travel + x_r))
        };
        let (piece, s_from, joined) = piece_until(self.geometry, path, pose, (here.s, off), join)?;
        let (rejoin, last, piece_end) = match joined {
            Some((x, r, end)) => (Some(x), r, end),
            None => (None, n + 1, travel + piece.travel()),
        };
        let count = last.saturating_sub(first);
        let delta = match rejoin {
            Some(_) if last <= n => piece_end - self.core.problem.nodes[last],
            _ => 0.0,
        };
        // The nodes on the piece, evenly in its travelled distance up to the rejoin node, the
        // nearest moved onto each break of the piece's loop (where q'' jumps: the sign law
        // starts sliding, or the boundary layer's edge).
        let span = piece_end - travel;
        let steps = if last <= n { count + 1 } else { count };
        let spacing = span / steps.max(1) as f64;
        let mut places: Vec<f64> = (0..count)
            .map(|k| travel + span * (k + 1) as f64 / steps as f64)
            .collect();
        for &b in piece.breaks() {
            let b = travel + b;
            if let Some(k) =
                (0..count).min_by(|&i, &j| (places[i] - b).abs().total_cmp(&(places[j] - b).abs()))
            {
                if (places[k] - b).abs() < 0.5 * spacing {
                    places[k] = b;
                }
            }
        }
        let at = |k: usize| places.get(k).copied().unwrap_or(piece_end);
        // As the refiner does: both chattering directions just before the sign law slides,
        // since a sampled controller may start chattering a little early.
        let rule = SampleRule {
            chatter_from: match steering.switching {
                Switching::Sign => piece.breaks().first().map(|b| b - 2.0 * spacing),
                Switching::BoundaryLayer(_) => None,
            },
            ..self.rule
        };
        // The piece discretised as the refiner discretises a grid (node bounds from the dense
        // samples of both adjacent segments, rows at each segment's start, middle and end),
        // its grid from the push to the rejoin node in the piece's own travelled distance.
        let mut grid: Vec<f64> = Vec::with_capacity(count + 2);
        grid.push(0.0);
        grid.extend((0..count).map(|k| at(k) - travel));
        grid.push(piece_end - travel);
        if grid.windows(2).any(|w| !(w[1] > w[0])) {
            // A break moved onto a neighbour: evenly, without it.
            for (k, g) in grid.iter_mut().enumerate().take(count + 1).skip(1) {
                *g = span * k as f64 / steps as f64;
            }
        }
        let settings = &self.settings;
        let mut cursor = 0;
        let sample = |y: f64, window: (f64, f64)| {
            let (mut p, _) = sample_point(&piece, rule, y, window, &mut cursor);
            p.s += s_from;
            Ok(p)
        };
        let stops = vec![false; grid.len()];
        let disc: Discretisation<NODE_ROWS, 4> = discretise(
            &grid,
            &stops,
            settings.oversample,
            settings.between_nodes,
            sample,
        )?;
        let um = self.core.problem.base().0;
        let new: Vec<(Stage, f64, f64)> = (1..=count)
            .map(|k| {
                let mut st = disc.nodes[k];
                let unit = st.b_max;
                st.b_max *= um * um;
                st.sigma = travel + grid[k];
                (st, travel + grid[k], unit)
            })
            .collect();
        self.core.splice(first, &new, delta);
        self.pieces.retain(|p| p.from < travel);
        if let Some(last_piece) = self.pieces.last_mut() {
            last_piece.to = last_piece.to.min(travel);
        }
        // Every piece now ends at or before the push: the stored loop's shift there.
        let shift_before = self.loop_at(travel).origin;
        // Every re-time and sample from here on is at or after the push (a re-time's first
        // segment runs from the robot's state): the pieces before it are not reached again.
        let gone = self.pieces.partition_point(|p| p.to <= travel);
        if gone > 0 {
            let last_gone = &self.pieces[gone - 1];
            self.behind = Some((last_gone.to, last_gone.shift_after));
            self.pieces.drain(..gone);
        }
        self.pieces.push(Piece {
            from: travel,
            to: piece_end,
            s_from,
            geometry: piece,
            rule,
            shift_after: shift_before + delta,
        });
        Ok(Splice {
            rejoin: rejoin.map(|_| piece_end),
            delta,
            nodes: count,
        })
    }

    /// The loop at `travel` ([`loop_at`] on this re-timer's pieces).
    fn loop_at(&self, travel: f64) -> LoopAt<'_> {
        loop_at(&self.pieces, self.behind, self.geometry, self.rule, travel)
    }

    /// The stored loop's travelled distance at path arc length `s`, in the re-timer's
    /// travelled distance (moved by the splices before it).
    fn stored_travel(&self, s: f64) -> Option<f64> {
        let (x, _) = self.geometry.travel_at(s)?;
        let shift = self
            .pieces
            .last()
            .map(|p| p.shift_after)
            .or(self.behind.map(|b| b.1))
            .unwrap_or(0.0);
        Some(x + shift)
    }

    /// How far the stored loop's travelled distance is moved at `travel` by the splices.
    /// What a follower of the re-timed laws corrects its odometer by
    /// ([`crate::controller::PathFollower::set_progress`]): the stored loop, moved by the splices from the
    /// end of the last spliced piece on (a piece that runs to the path's end leaves no place
    /// to correct).
    pub fn progress(&self) -> Progress {
        let p = Progress::new(self.stored.clone());
        match (self.pieces.last(), self.behind) {
            (Some(piece), _) => p.spliced(piece.shift_after, piece.to),
            (None, Some((to, shift))) => p.spliced(shift, to),
            (None, None) => p,
        }
    }

    /// The closed loop at the re-timer's travelled distance `travel`: on a spliced piece, or
    /// the stored loop moved by the splices before.
    pub fn sample(&self, travel: f64) -> GeometrySample {
        let on = self.loop_at(travel);
        let mut smp = on.geometry.sample(travel - on.origin);
        smp.s += on.s_from;
        smp.sigma = travel;
        smp
    }

    /// The law from `state` to the end of the path (or to the stop), under `changes`: the
    /// time-optimal one, or with [`Goal::Schedule`] the minimal warp of the schedule's times
    /// from [`RetimeState::time`] on (the Gauss-Newton QPs on Clarabel where its interior
    /// point does not converge, which the status says).
    ///
    /// A state exactly at a grid node reproduces the original law's remainder when nothing
    /// changed; between nodes the first segment runs from the state to the next node. A robot
    /// at rest just before a stop (a corner under the acceleration limit) gets a middle node
    /// on its partial segment, which it could not cross at one path acceleration.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] or [`Error::NotFinite`] for a state or change off the path or
    /// not finite, [`Error::NotIncreasing`] for limit changes out of order or a zone that
    /// ends before it starts, [`Error::BoundaryTooFast`] (field `state.speed`) when the robot
    /// is too fast for the problem's own limits ahead (it cannot slow down in time even if
    /// nothing changed), and [`Error::StartAtEnd`] at the path's end.
    pub fn retime(&mut self, state: RetimeState, changes: &Changes<'_>) -> Result<Retimed<'_>> {
        let (pieces, behind, geometry, rule) =
            (&self.pieces, self.behind, self.geometry, self.rule);
        // The search hint along the stored loop (a piece's own starts afresh).
        let mut cursor = 0;
        let mut point = |x: f64, window: (f64, f64)| {
            let on = loop_at(pieces, behind, geometry, rule, x);
            let mut fresh = 0;
            let hint = if on.piece { &mut fresh } else { &mut cursor };
            let w = (window.0 - on.origin, window.1 - on.origin);
            let (mut pt, _) = sample_point(on.geometry, on.rule, x - on.origin, w, hint);
            pt.s += on.s_from;
            pt.sigma = x;
            Ok(pt)
        };
        self.core.retime(state, changes, &mut point)
    }
}

/// The loop that holds the re-timer's travelled distance `travel`, where its own travelled
/// distance starts (`origin`) and where its path's arc length starts (`s_from`), and how it is
/// sampled: a spliced piece, or the stored loop moved by the splices before it.
pub(super) struct LoopAt<'a> {
    geometry: &'a ClosedLoopGeometry,
    rule: SampleRule,
    pub(super) origin: f64,
    pub(super) s_from: f64,
    pub(super) piece: bool,
}

/// The one answer to "which loop at `travel`", for samples and for a re-time's start
/// (`behind`: the end and shift of the pieces dropped behind the robot).
pub(super) fn loop_at<'a>(
    pieces: &'a [Piece],
    behind: Option<(f64, f64)>,
    stored: &'a ClosedLoopGeometry,
    rule: SampleRule,
    travel: f64,
) -> LoopAt<'a> {
    let on = pieces
        .iter()
        .rev()
        .find(|p| p.from <= travel && travel < p.to);
    match on {
        Some(p) => LoopAt {
            geometry: &p.geometry,
            rule: p.rule,
            origin: p.from,
            s_from: p.s_from,
            piece: true,
        },
        None => LoopAt {
            geometry: stored,
            rule,
            origin: pieces
                .iter()
                .rev()
                .find(|p| p.to <= travel)
                .map(|p| p.shift_after)
                .or(behind.filter(|b| b.0 <= travel).map(|b| b.1))
                .unwrap_or(0.0),
            s_from: 0.0,
            piece: false,
        },
    }
}
