//! Online re-timing: the time-optimal law for the rest of the path, from the robot's current
//! travelled distance and speed, under changed limits, speed zones and stop requests, at
//! control rate.
//!
//! # Why it is cheap
//! The closed-loop geometry does not depend on the timing, so neither do the wheel path
//! $q^\prime(\sigma)$, $q^{\prime\prime}(\sigma)$ at the grid nodes nor the rows of the stages: a [`Retimer`]
//! keeps them from its [`Refiner`]. A change alters only numbers the stages are scaled by:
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
//! use diffdrive_refine::*;
//! use nalgebra::Vector2;
//! let path: Arc<dyn Path> = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0))?);
//! let geo = ClosedLoopGeometry::new(Robot::table_i(), path, Pose::new(0.0, 0.0, 0.0)?,
//!                                   SteeringSettings::default())?;
//! let refiner = Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), RefineSettings::default())?;
//! let mut retimer = Retimer::new(&refiner)?;
//! let law = retimer.original().timing.clone();
//! // Halfway, the battery sags: the wheel-speed limit drops to 6 rad/s from there on.
//! let here = 2.0;
//! let state = RetimeState { travel: here, speed: law.speed_at(here) };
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

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::chain::Chain;
use super::discretise::{discretise, Discretisation};
use super::discretise::{sample_point, SampleRule};
use super::problem::{Stage, NODE_ROWS, SHARED_ROWS};
use super::reachability::{self, Lean, Workspace};
use super::refiner::Refiner;
use super::results::{Objective, Refined, SolveStatus, SolverInfo};
use super::settings::Limits;
use super::shared::{member_laws, SharedProblem};
use super::shared::{SharedMember, SharedRefined, SharedSettings};
use super::timing::RefinedTiming;
use super::windowed::windowed;
use crate::error::{finite, non_negative, scale, Error, Result, Why};
use crate::geometry::{ClosedLoopGeometry, GeometrySample, Progress};
use crate::path::{wrap_angle, Path, SubPath};
use crate::steering::{Pose, Switching};

/// Where the robot is on its law: the distance it has travelled (the geometry's $\sigma$, the
/// follower's odometer) and its speed $\dot\sigma$ there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetimeState {
    /// Travelled distance $\sigma$ (m).
    pub travel: f64,
    /// Speed $\dot\sigma$ (m/s), at least 0.
    pub speed: f64,
}

/// New wheel limits from a travelled distance on (the margin of the refiner's limits applies
/// to them too).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitChange {
    /// Travelled distance from which the limits hold (m).
    pub from: f64,
    /// $U_m$ from there on (rad/s).
    pub wheel_speed: f64,
    /// $A_m$ from there on (rad/s^2); `None` keeps the one in force.
    #[serde(default)]
    pub wheel_accel: Option<f64>,
}

/// A largest CoM speed over a range of travelled distance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedZone {
    /// Start of the zone (travelled distance, m).
    pub from: f64,
    /// End of the zone (m), above `from`.
    pub to: f64,
    /// Largest speed $\dot\sigma$ in the zone (m/s).
    pub speed: f64,
}

/// What has changed since the re-timer's problem, all by travelled distance. Borrowed slices,
/// so a control loop keeps its own buffers and a re-time allocates nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Changes<'a> {
    /// Limit changes, in increasing order of `from`; each holds until the next.
    pub limits: &'a [LimitChange],
    /// Speed zones (they may overlap: the lowest speed holds).
    pub zones: &'a [SpeedZone],
    /// Be at rest at or before this travelled distance (at once, as early as the
    /// acceleration limit allows, if it is behind the robot). The law ends there.
    pub stop: Option<f64>,
}

impl<'a> Changes<'a> {
    /// These changes with the limit changes `limits`.
    pub fn with_limits(self, limits: &'a [LimitChange]) -> Self {
        Changes { limits, ..self }
    }

    /// These changes with the speed zones `zones`.
    pub fn with_zones(self, zones: &'a [SpeedZone]) -> Self {
        Changes { zones, ..self }
    }

    /// These changes with a stop at or before travelled distance `at`.
    pub fn with_stop(self, at: f64) -> Self {
        Changes {
            stop: Some(at),
            ..self
        }
    }
}

/// A request and where it was met.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// The travelled distance asked for (m).
    pub requested: f64,
    /// Where it holds in the law (m): at or before `requested` when it could be met there.
    pub at: f64,
}

impl Placement {
    /// Whether the request was met where it was asked for.
    pub fn honoured(&self) -> bool {
        self.at <= self.requested
    }
}

/// A re-timed law for the rest of the path, borrowed from the [`Retimer`]'s buffers.
#[derive(Debug, Clone, Copy)]
pub struct Retimed<'r> {
    /// Nodes: the current travelled distance, then the grid's nodes ahead (m).
    pub nodes: &'r [f64],
    /// Squared speeds $\dot\sigma^2$ at the nodes; the path acceleration is constant between.
    pub squared_speeds: &'r [f64],
    /// Times at the nodes from now (s).
    pub times: &'r [f64],
    /// The stop asked for and where the law stops (its last node), if one was asked.
    pub stop: Option<Placement>,
    /// Where the earliest limit change or zone was asked to start and where it starts, when
    /// the robot could not meet it there.
    pub limits_from: Option<Placement>,
    /// When the robot is faster than the limits allow even where nothing changed (pushed
    /// onto a loop whose wheels turn faster): from its state (`requested`) the law brakes as
    /// hard as the acceleration limit allows (harder where even that cannot bring it within
    /// the limits in time), its wheel speeds over the limit, until `at`, from where it keeps
    /// every limit.
    pub overspeed: Option<Placement>,
    /// The pass's status, iterations and time.
    pub solver: SolverInfo,
}

impl Retimed<'_> {
    /// Time from now to the law's end (s).
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// The speed $\dot\sigma$ at travelled distance `travel`, within the law's nodes.
    pub fn speed_at(&self, travel: f64) -> f64 {
        let n = self.nodes.len() - 1;
        let i = self
            .nodes
            .partition_point(|&x| x <= travel)
            .saturating_sub(1)
            .min(n - 1);
        let f = ((travel - self.nodes[i]) / (self.nodes[i + 1] - self.nodes[i])).clamp(0.0, 1.0);
        let b = (1.0 - f) * self.squared_speeds[i] + f * self.squared_speeds[i + 1];
        b.max(0.0).sqrt()
    }

    /// The law as a [`RefinedTiming`] over absolute travelled distance, for the path follower
    /// ([`crate::SpeedSource::Travel`]). Allocates: call it outside the control loop's hot
    /// path, or read the slices.
    pub fn to_timing(&self) -> RefinedTiming {
        RefinedTiming::from_squared_speeds(self.nodes.to_vec(), self.squared_speeds)
    }
}

/// Re-times the rest of a refinement problem's path from the robot's current state.
///
/// Built once from a [`Refiner`] (an acceleration limit is required: without one the speed
/// may jump and there is nothing to re-time): it solves the time-optimal law once
/// ([`Retimer::original`], with `strict`'s tightening if the settings ask for it, which every
/// re-time keeps), and keeps the stages and every buffer a re-time needs.
#[derive(Debug, Clone)]
pub struct Retimer<'g> {
    refiner: Refiner<'g>,
    original: Refined,
    core: Core<NODE_ROWS>,
    /// Pieces of closed loop spliced in after pushes, in order of travelled distance.
    pieces: Vec<Piece>,
    /// The stored loop, shared with the followers that correct their progress along it.
    stored: Arc<ClosedLoopGeometry>,
}

/// A piece of closed loop integrated from a measured pose (see [`Retimer::splice`]).
#[derive(Debug, Clone)]
struct Piece {
    /// The re-timer's travelled distance where it starts and where it rejoins the stored
    /// loop.
    from: f64,
    to: f64,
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

/// The re-timing machinery of one problem (one robot's, or a shared warp's with `R` rows),
/// whatever samples the rows of a partial segment at the start.
#[derive(Debug, Clone)]
pub(crate) struct Core<const R: usize> {
    /// The problem's node stages (speed bounds for its margined limit), their rows for the
    /// pass and the grid.
    stages: Vec<Stage<R>>,
    base_leans: Vec<Lean<R>>,
    nodes: Vec<f64>,
    /// Per node the speed bound at a unit wheel-speed limit and `strict`'s acceleration scale.
    unit: Vec<(f64, f64)>,
    /// The stages a re-time solves: the problem's, rescaled. Index `i + 1` holds grid node
    /// `i`, so that the start (and a middle node, see [`Retimer::retime`]) fit before it.
    work: Vec<Stage<R>>,
    /// The work stages' rows for the pass, aligned with `work`.
    leans: Vec<Lean<R>>,
    sigma: Vec<f64>,
    ws: Workspace,
    times: Vec<f64>,
    /// Margined $(U_m, A_m)$ of the problem.
    base: (f64, f64),
    /// The problem's limits: their margin tightens every change.
    limits: Limits,
    /// A bound of the sampled loop's inflation $F - 1$ at the problem's limit
    /// ([`ClosedLoopGeometry::tick_inflation_bound`]): the bounds were sampled for that limit,
    /// and a raised one scales them down by it.
    inflation: f64,
    /// Squared end speed of the problem.
    end: f64,
    /// `strict`'s acceleration scale of the grid segment the start is in.
    start_scale: f64,
    /// The unit speed bound of the middle node, when the start has one.
    middle: Option<f64>,
    /// The unit speed bound at the start itself.
    start_unit: f64,
    /// The work slots the last start overwrote, which hold grid nodes again before the next.
    dirty: (usize, usize),
    /// The controllable sets under the changes from the robot on (see `moved_to`).
    spare: Vec<(f64, f64)>,
    /// The work index of this re-time's start.
    first: usize,
    /// The states of a braking start (see `brake`).
    brake: Vec<f64>,
    /// The work span of the last re-time's law.
    last_span: Option<(usize, usize)>,
}

/// Re-times the shared law of several robots that move in step (a cooperative carry, see
/// [`shared_time_optimal`](crate::shared_time_optimal)): one law of the common parameter $p$ for all of them, so that the
/// rod stays rigid; each robot follows its member law ([`SharedRetimer::member_laws`]).
///
/// The state, the changes and the stop are in the common parameter ($p$ and $\dot p$; for a
/// carrying plan, the rotation angle), the new wheel limits hold for every robot. The rows of
/// every member at the start are sampled from their closed loops (a few small allocations);
/// the rest is the one-robot [`Retimer`]'s machinery.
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
    /// Discretises and solves the shared warp once (as [`shared_time_optimal`](crate::shared_time_optimal)) and keeps
    /// what re-timing needs.
    ///
    /// # Errors
    /// [`Error::Unsupported`] without an acceleration limit; as [`shared_time_optimal`](crate::shared_time_optimal).
    pub fn new(
        members: &'m [SharedMember<'g>],
        p_end: f64,
        limits: Limits,
        settings: SharedSettings,
    ) -> Result<Self> {
        if limits.wheel_accel.is_none() {
            return Err(Error::Unsupported {
                field: "limits.wheel_accel",
                why: Why::RetimeWithoutAccel,
            });
        }
        let problem = SharedProblem::new(members, p_end, limits, settings)?;
        let (original, scales) = problem.solve()?;
        let mut core = Core::new((&problem.disc.nodes, &problem.grid), &scales, limits, 0.0);
        core.inflation = problem.inflation_bound();
        Ok(SharedRetimer {
            problem,
            original,
            core,
        })
    }

    /// The shared law as [`shared_time_optimal`](crate::shared_time_optimal) gives it.
    pub fn original(&self) -> &SharedRefined {
        &self.original
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.problem.limits
    }

    /// The time-optimal law of the common parameter from `state` ($p$, $\dot p$) to the end
    /// (or the stop) under `changes`, as [`Retimer::retime`]; the robots' laws are
    /// [`SharedRetimer::member_laws`].
    ///
    /// # Errors
    /// As [`Retimer::retime`] (the fields named `state.travel` and `state.speed` are $p$ and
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
        let sigma = &self.core.sigma;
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
        let pdot: Vec<f64> = self.core.ws.x.iter().map(|b| b.max(0.0).sqrt()).collect();
        member_laws(&travels, &self.core.times, &pdot)
    }
}

/// Where a re-time solves: the slice of the work arrays and its end condition.
#[derive(Debug, Clone, Copy)]
struct Span {
    first: usize,
    last: usize,
    end: f64,
}

impl<'g> Retimer<'g> {
    /// Solves the refiner's time-optimal law and keeps what re-timing needs.
    ///
    /// # Errors
    /// [`Error::Unsupported`] without an acceleration limit; the refiner's errors for its
    /// time-optimal law.
    pub fn new(refiner: &Refiner<'g>) -> Result<Self> {
        let limits = *refiner.limits();
        if limits.wheel_accel.is_none() {
            return Err(Error::Unsupported {
                field: "limits.wheel_accel",
                why: Why::RetimeWithoutAccel,
            });
        }
        let (original, scales) = refiner.solve_scaled(Objective::TimeOptimal)?;
        let end = refiner.settings().boundary.end_speed.map_or(0.0, |v| v * v);
        let mut core = Core::new(
            (refiner.stages_unscaled(), refiner.nodes()),
            &scales,
            limits,
            end,
        );
        core.inflation = refiner
            .geometry()
            .tick_inflation_bound(refiner.rule().wheel_step);
        Ok(Retimer {
            stored: Arc::new(refiner.geometry().clone()),
            refiner: refiner.clone(),
            original,
            core,
            pieces: Vec::new(),
        })
    }

    /// The time-optimal law of the refiner's problem, as [`Refiner::solve`] gives it.
    pub fn original(&self) -> &Refined {
        &self.original
    }

    /// The refiner.
    pub fn refiner(&self) -> &Refiner<'g> {
        &self.refiner
    }

    /// The travelled distance at the path's end, with the splices so far.
    pub fn travel(&self) -> f64 {
        self.core.nodes[self.core.nodes.len() - 1]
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
        let stored = self.refiner.geometry();
        let (robot, steering) = (*stored.robot(), *stored.steering());
        let len = path.length();
        let here = path.project(pose.position(), Some(self.sample(travel).s));
        let off = (pose.position() - here.point).norm();
        let mut reach = 15.0 * robot.axle_offset() + 2.0 * off;
        // The grid nodes after the robot.
        let n = self.core.nodes.len() - 1;
        let first = self.core.nodes.partition_point(|&x| x <= travel);
        // The piece, its last grid node (the first at or after the rejoin, whose path arc
        // length the piece must reach) and the piece's travelled distance there.
        let (piece, rejoin, last, piece_end) = loop {
            let to = (here.s + reach).min(len);
            let sub: Arc<dyn Path> = Arc::new(SubPath::new(path.clone(), here.s, to));
            let piece = ClosedLoopGeometry::new(robot, sub, pose, steering)?;
            // The stored loop's distance at each piece node's path arc length, by Newton
            // steps from the last (the nodes advance along the path).
            let stored = self.refiner.geometry();
            let mut guess: Option<f64> = None;
            let rejoin = piece.node_sigmas().find(|&x| {
                let a = piece.sample(x);
                let s = a.s + here.s;
                let b = match guess {
                    Some(g) => stored_near(stored, s, g),
                    None => self.stored_at(s),
                };
                guess = b.map(|b| b.sigma);
                b.is_some_and(|b| {
                    a.sliding == b.sliding
                        && wrap_angle(a.heading - b.heading).abs() <= 1e-6
                        && (a.offset - b.offset).abs() <= 1e-6 * (1.0 + robot.axle_offset())
                })
            });
            let joined = rejoin.and_then(|x| {
                let s = piece.sample(x).s + here.s;
                let at = self.stored_travel(s)?;
                let r = self.core.nodes.partition_point(|&y| y < at).min(n);
                let s_r = self.core.stages[r].s - here.s;
                let (x_r, _) = piece.travel_at(s_r.max(0.0))?;
                Some((r, travel + x_r))
            });
            match (rejoin, joined) {
                (Some(x), Some((r, end))) => break (piece, Some(x), r, end),
                _ if to >= len => {
                    let end = travel + piece.travel();
                    break (piece, None, n + 1, end);
                }
                _ => reach *= 2.0,
            }
        };
        let count = last.saturating_sub(first);
        let delta = match rejoin {
            Some(_) if last <= n => piece_end - self.core.nodes[last],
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
            ..self.refiner.rule()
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
        let settings = self.refiner.settings();
        let mut cursor = 0;
        let sample = |y: f64, window: (f64, f64)| {
            let (mut p, _) = sample_point(&piece, rule, y, window, &mut cursor);
            p.s += here.s;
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
        let um = self.core.base.0;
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
        let shift_before = self.shift_at(travel);
        self.pieces.push(Piece {
            from: travel,
            to: piece_end,
            s_from: here.s,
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

    /// The stored loop's travelled distance at path arc length `s`, in the re-timer's
    /// travelled distance (moved by the splices before it).
    fn stored_travel(&self, s: f64) -> Option<f64> {
        let (x, _) = self.refiner.geometry().travel_at(s)?;
        let shift = self.pieces.last().map_or(0.0, |p| p.shift_after);
        Some(x + shift)
    }

    /// The stored loop's sample at path arc length `s`.
    fn stored_at(&self, s: f64) -> Option<GeometrySample> {
        let g = self.refiner.geometry();
        g.travel_at(s).map(|(x, _)| g.sample(x))
    }

    /// How far the stored loop's travelled distance is moved at `travel` by the splices.
    /// What a follower of the re-timed laws corrects its odometer by
    /// ([`crate::PathFollower::set_progress`]): the stored loop, moved by the splices from the
    /// end of the last spliced piece on (a piece that runs to the path's end leaves no place
    /// to correct).
    pub fn progress(&self) -> Progress {
        let p = Progress::new(self.stored.clone());
        match self.pieces.last() {
            Some(piece) => p.spliced(piece.shift_after, piece.to),
            None => p,
        }
    }

    fn shift_at(&self, travel: f64) -> f64 {
        self.pieces
            .iter()
            .rev()
            .find(|p| p.to <= travel)
            .map_or(0.0, |p| p.shift_after)
    }

    /// The closed loop at the re-timer's travelled distance `travel`: on a spliced piece, or
    /// the stored loop moved by the splices before.
    pub fn sample(&self, travel: f64) -> GeometrySample {
        match self
            .pieces
            .iter()
            .rev()
            .find(|p| p.from <= travel && travel < p.to)
        {
            Some(p) => {
                let mut smp = p.geometry.sample(travel - p.from);
                smp.s += p.s_from;
                smp.sigma = travel;
                smp
            }
            None => {
                let shift = self.shift_at(travel);
                let mut smp = self.refiner.geometry().sample(travel - shift);
                smp.sigma = travel;
                smp
            }
        }
    }

    /// The time-optimal law from `state` to the end of the path (or to the stop), under
    /// `changes`.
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
        let geometry = self.refiner.geometry();
        let rule = self.refiner.rule();
        let pieces = &self.pieces;
        let mut cursor = 0;
        let mut point = |x: f64, window: (f64, f64)| {
            // On a spliced piece its own loop, else the stored one moved by the splices.
            let on = pieces.iter().rev().find(|p| p.from <= x && x < p.to);
            Ok(match on {
                Some(p) => {
                    let w = (window.0 - p.from, window.1 - p.from);
                    let mut c = 0;
                    let (mut pt, _) = sample_point(&p.geometry, p.rule, x - p.from, w, &mut c);
                    pt.s += p.s_from;
                    pt.sigma = x;
                    pt
                }
                None => {
                    let shift = pieces
                        .iter()
                        .rev()
                        .find(|p| p.to <= x)
                        .map_or(0.0, |p| p.shift_after);
                    let w = (window.0 - shift, window.1 - shift);
                    let (mut pt, _) = sample_point(geometry, rule, x - shift, w, &mut cursor);
                    pt.sigma = x;
                    pt
                }
            })
        };
        self.core.retime(state, changes, &mut point)
    }
}

impl<const R: usize> Core<R> {
    /// The limits in force along the grid: `limits` from their places (those ahead of
    /// `travel` from `shift` on at the earliest) over this core's own.
    fn regimes<'c>(&self, limits: &'c [LimitChange], travel: f64, shift: f64) -> Regimes<'c> {
        Regimes {
            limits,
            travel,
            shift,
            base: self.base,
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
        let (um, am) = limits.margined();
        let am = am.unwrap_or(f64::INFINITY);
        let unit = stages
            .iter()
            .enumerate()
            .map(|(i, s)| (s.b_max / (um * um), scales.get(i).copied().unwrap_or(1.0)))
            .collect();
        // Pruned once: every re-time runs the passes on them.
        let leans = reachability::leans(stages, nodes, true);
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
            base: (um, am),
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
            accel: Some(self.base.1),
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
        let am = Some(self.base.1);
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
    fn feasible(&mut self, span: Span, x0: f64, changes: &Changes<'_>, shift: f64) -> bool {
        self.fill(span, changes, shift, x0);
        let (first, last) = (span.first, span.last);
        let ok = reachability::backward(
            &self.work[first..=last],
            &self.leans[first..=last],
            Some(self.base.1),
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
        let sets = &mut self.ws.sets;
        sets.clear();
        sets.extend_from_slice(&self.spare);
        let ok = reachability::sets_before(
            &self.work[first..=p + 1],
            &self.leans[first..=p + 1],
            Some(self.base.1),
            &mut sets[..=p + 1 - first],
        )
        .is_ok();
        ok && x0 <= sets[0].1 * (1.0 + 1e-9) + 1e-15
    }

    /// Rescales the stages of `span` for `changes` (those ahead of the start taking effect
    /// from `shift` on at the earliest) and fixes the start's bound at its state `x0`.
    fn fill(&mut self, span: Span, changes: &Changes<'_>, shift: f64, x0: f64) {
        let am0 = self.base.1;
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

/// The sample of `geometry` whose path arc length is `s`, by Newton steps from `sigma`
/// (a nearby distance), or by bisection where those do not settle.
fn stored_near(geometry: &ClosedLoopGeometry, s: f64, sigma: f64) -> Option<GeometrySample> {
    let mut x = sigma;
    for _ in 0..4 {
        let smp = geometry.sample(x);
        if (smp.s - s).abs() <= 1e-12 * (1.0 + s.abs()) {
            return Some(smp);
        }
        if !(smp.s_rate > 0.0) {
            break;
        }
        x = (x + (s - smp.s) / smp.s_rate).clamp(0.0, geometry.travel());
    }
    let smp = geometry.sample(x);
    if (smp.s - s).abs() <= 1e-9 * (1.0 + s.abs()) {
        return Some(smp);
    }
    geometry.travel_at(s).map(|(x, _)| geometry.sample(x))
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

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use nalgebra::Vector2;

    use super::*;
    use crate::refine::convex::time_optimal_socp;
    use crate::{CircularArc, SteeringSettings};
    use crate::{ClosedLoopGeometry, Grid, Limits, Line, Path, Pose, RefineSettings, Robot};

    /// From a state at a grid node under lowered limits, the re-time equals the SOCP on the
    /// stages a fresh refiner builds for those limits (an independent discretisation: the
    /// re-timer rescales the old one), from the same state to rest.
    #[test]
    fn lowered_limits_from_a_moving_state_equal_the_socp_of_a_fresh_problem() {
        let line: Arc<dyn Path> =
            Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0)).expect("valid"));
        let arc: Arc<dyn Path> =
            Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 1.0, 0.0, 3.0).expect("valid"));
        let starts = [
            (line, Pose::new(0.0, 0.0, 1.5).expect("valid")),
            (arc, Pose::new(1.05, 0.0, 2.0).expect("valid")),
        ];
        let mut compared = 0;
        for (path, start) in starts {
            let robot = Robot::table_i();
            let geo = ClosedLoopGeometry::new(robot, path, start, SteeringSettings::default())
                .expect("reaches the end");
            let settings = RefineSettings {
                grid: Grid::Uniform(300),
                ..RefineSettings::default()
            };
            let limits = Limits::new(10.0).with_accel(40.0);
            let refiner = Refiner::new(&geo, limits, settings.clone()).expect("valid");
            let mut retimer = Retimer::new(&refiner).expect("valid");
            let law = retimer.original().timing.clone();
            let (sigma, v) = (law.nodes().to_vec(), law.node_speeds());
            for (j, um, am) in [(40, 7.0, 30.0), (150, 9.0, 20.0), (220, 10.0, 40.0)] {
                let state = RetimeState {
                    travel: sigma[j],
                    speed: (v[j] * 0.9).min(1.0),
                };
                let change = [LimitChange {
                    from: sigma[j],
                    wheel_speed: um,
                    wheel_accel: Some(am),
                }];
                let changes = Changes::default().with_limits(&change);
                let r = retimer.retime(state, &changes).expect("feasible");
                let (duration, limits_from) = (r.duration(), r.limits_from);
                // The re-timer keeps the rows sampled for the problem's limit: at a lowered
                // one they are those of a controller whose period is longer by 10 / um (the
                // same wheel step), conservative for the controller that runs.
                let same_step = RefineSettings {
                    period: settings.period * 10.0 / um,
                    ..settings.clone()
                };
                let fresh =
                    Refiner::new(&geo, Limits::new(um).with_accel(am), same_step).expect("valid");
                let stages = &fresh.stages_unscaled()[j..];
                let x0 = state.speed * state.speed;
                // The SOCP does not read the pass's rows.
                let chain = Chain {
                    stages,
                    leans: &[],
                    sigma: &sigma[j..],
                    accel: Some(am * (1.0 - limits.margin)),
                    ends: (Some(x0), Some(0.0)),
                };
                let Ok((b, _)) = time_optimal_socp(chain) else {
                    // Too fast for the lowered limits here: the re-time moved them.
                    assert!(limits_from.is_some_and(|p| p.at > sigma[j]));
                    continue;
                };
                let t = RefinedTiming::from_squared_speeds(sigma[j..].to_vec(), &b);
                use crate::TimingLaw;
                let gap = (duration - t.duration()) / t.duration();
                assert!(gap.abs() < 1e-9, "node {j}: gap {gap:e}");
                // A state over the new speed bound where it is meets it from the next node.
                let over = x0 > stages[0].b_max * (1.0 + 1e-12);
                assert_eq!(limits_from.map(|p| p.at), over.then_some(sigma[j + 1]));
                compared += 1;
            }
        }
        assert!(compared >= 4, "{compared}");
    }

    /// The earliest node from which the robot meets changes it cannot meet at once, found by
    /// galloping with probes that reuse the sets after the probe, equals a scan that solves
    /// the whole problem again for each node: limits that drop and rise again, and a zone.
    #[test]
    fn moved_changes_start_where_a_full_scan_says() {
        use crate::TimingLaw;
        let path: Arc<dyn Path> =
            Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 1.0, 0.0, 3.0).expect("valid"));
        let start = Pose::new(1.05, 0.0, 2.0).expect("valid");
        let geo =
            ClosedLoopGeometry::new(Robot::table_i(), path, start, SteeringSettings::default())
                .expect("reaches the end");
        let settings = RefineSettings {
            grid: Grid::Uniform(400),
            ..RefineSettings::default()
        };
        let refiner =
            Refiner::new(&geo, Limits::new(10.0).with_accel(40.0), settings).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let law = retimer.original().timing.clone();
        let mut moved = 0;
        for f in [0.2, 0.45, 0.6] {
            let here = f * geo.travel();
            let state = RetimeState {
                travel: here,
                speed: law.speed_at(here),
            };
            let drops = [
                LimitChange {
                    from: here,
                    wheel_speed: 6.0,
                    wheel_accel: Some(30.0),
                },
                LimitChange {
                    from: here + 0.3,
                    wheel_speed: 9.0,
                    wheel_accel: None,
                },
            ];
            let zone = [SpeedZone {
                from: here + 0.05,
                to: here + 0.5,
                speed: 0.3,
            }];
            let changes = Changes {
                limits: &drops,
                zones: &zone,
                stop: None,
            };
            let r = retimer.retime(state, &changes).expect("feasible");
            let at = r.limits_from.map(|p| p.at);
            let x0 = state.speed * state.speed;
            let first = retimer.core.first;
            let last = retimer.core.sigma.len() - 1;
            let span = Span {
                first,
                last,
                end: 0.0,
            };
            let scan = (first..=last)
                .find(|&p| {
                    let shift = if p == first {
                        here
                    } else {
                        retimer.core.sigma[p]
                    };
                    retimer.core.feasible(span, x0, &changes, shift)
                })
                .map(|p| retimer.core.sigma[p]);
            match at {
                Some(a) => {
                    moved += 1;
                    assert_eq!(Some(a), scan, "at {f}");
                }
                None => assert_eq!(scan, Some(here), "at {f}"),
            }
        }
        assert!(moved >= 2, "{moved}");
    }
}
