//! One timing law for several robots: the shared warp.
//!
//! Robots that must move in step (two robots carrying a rod) have paths parameterised by one
//! common parameter $p$ (for the carrying plans, the rotation angle about the current pole):
//! robot $j$ is at path arc length $s_j(p)$, hence at travelled distance
//! $\sigma_j(p) = \sigma_j(s_j(p))$ of its own closed loop. One law $p(t)$ drives them all, and
//! with $b = \dot p^2$, $a = \ddot p$ robot $j$'s wheels see
//! $$u = q_j'(\sigma_j)\,\sigma_j'\,\dot p, \qquad
//! \dot u = q_j'\sigma_j'\,\ddot p + \big(q_j''\sigma_j'^2 + q_j'\sigma_j''\big)\dot p^2,$$
//! linear in $(a, b)$ as for one robot, so the same reachability pass solves it with every
//! robot's rows at every node. $\sigma_j^\prime$ is exact ($d\sigma/ds$ of the loop times
//! $ds_j/dp$); $\sigma_j^{\prime\prime}$ is a central difference at a step far below the grid's.
//!
//! The grid is uniform in $p$ plus a node wherever a member passes a corner of its path or a
//! break of its closed loop (where $q^{\prime\prime}$ jumps); with an acceleration limit the law stops at
//! the corners, as for one robot. The grid is discretised by the one robot's discretisation
//! (`discretise`: node bounds from the dense samples of both adjacent segments, each
//! segment's acceleration constrained at its start, middle and end), with every member's
//! rows at each sample, and the report measures the same dense resampling
//! (`SharedSettings::oversample` points per segment and each segment's end).
//!
//! After a push a member's loop is spliced (`SharedProblem::splice`, for
//! [`SharedRetimer::splice`](crate::retime::SharedRetimer::splice)): from the common parameter
//! of the push on it follows the loop integrated from its measured pose, at the path arc
//! length $\tilde s_j(p) = s_j(p) + \ell\thinspace w(p)$, where $\ell$ is how far its
//! projection leads its place in the formation at the push and $w$ a smoothstep from 1 to 0
//! (flat at both ends) up to where the piece has rejoined the stored loop: its travelled
//! distance and rate stay continuous, and from there on it is in its place again, its
//! distance the stored loop's moved by what the piece added. The rows of the nodes on the
//! piece are sampled again; the grid stays, the node nearest each break of the piece's loop
//! moved onto it.

use std::sync::Arc;

use super::chain::Chain;
use super::chain::Lean;
use super::discretise::check_strain;
use super::discretise::{discretise, Discretisation};
use super::problem::{segment_extremes, until_within, Stage, NODE_ROWS, SHARED_ROWS};
use super::settings::{
    check_oversample, check_period, check_rounds, Limits, TimeOptimalSolver, DEFAULT_MAX_ROUNDS,
    DEFAULT_PERIOD, ROUNDING_EXCESS,
};
use super::timing::RefinedTiming;
use super::warp;
use super::windowed::time_optimal;
use crate::error::{finite, positive, Error, Result, Why};
use crate::geometry::{ClosedLoopGeometry, GeometrySample};
use crate::timing::TimingLaw;
use crate::warning::Warning;

/// One robot of a shared warp.
pub struct SharedMember<'g> {
    /// Its closed loop.
    pub geometry: &'g ClosedLoopGeometry,
    /// Its path arc length $s_j(p)$ and $ds_j/dp$ at the common parameter $p$, increasing.
    pub path_arc_length: Box<dyn Fn(f64) -> (f64, f64) + 'g>,
}

impl std::fmt::Debug for SharedMember<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedMember")
            .field("travel", &self.geometry.travel())
            .finish_non_exhaustive()
    }
}

/// The shared law and what each robot follows.
#[derive(Debug, Clone)]
pub struct SharedRefined {
    /// The law of the common parameter, $p(t)$.
    pub parameter: Arc<RefinedTiming>,
    /// Each robot's law by its own travelled distance, with the same node times.
    pub members: Vec<Arc<RefinedTiming>>,
    /// Duration (s).
    pub duration: f64,
    /// Largest wheel speed of any robot on the dense resampling.
    pub max_wheel_speed: f64,
    /// Largest wheel acceleration, when limited.
    pub max_wheel_accel: Option<f64>,
    /// Things the user should know (as [`super::Report::warnings`]).
    pub warnings: Vec<Warning>,
    /// Solves run (more than one only with `strict`).
    pub rounds: usize,
}

/// Settings of the shared warp.
///
/// # Examples
/// ```
/// use diffdrive_refine::refine::SharedSettings;
/// let s = SharedSettings::default();
/// assert_eq!((s.segments, s.strict, s.oversample), (1000, false, 10));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SharedSettings {
    /// Uniform segments of the common parameter (nodes at corners and breaks are added).
    /// Default 1000.
    pub segments: usize,
    /// Tighten the acceleration limit where the dense resampling exceeds it and solve again,
    /// until it does not, or fail with [`crate::Error::StrictNotMet`]. Default off (an excess
    /// is then reported in the warnings).
    pub strict: bool,
    /// Dense resampling points per segment for the node bounds and the report (at least 10),
    /// as [`super::RefineSettings::oversample`]. Default 10.
    pub oversample: usize,
    /// Most solves `strict` runs, as [`super::RefineSettings::max_rounds`]. Default 30.
    pub max_rounds: usize,
    /// The control period of the followers (s), as [`super::RefineSettings::period`].
    /// Default $10^{-3}$.
    pub period: f64,
}

/// Most segments a shared warp may have: each keeps every member's rows at its dense
/// samples (BENCHMARKS.md has the memory per segment).
pub const MAX_SHARED_SEGMENTS: usize = 20_000;
// The range in the error's text.
const _: () = assert!(MAX_SHARED_SEGMENTS == 20_000);

impl SharedSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for `segments` outside `[1, MAX_SHARED_SEGMENTS]`, and the
    /// refiner's rules for `oversample`, `max_rounds` and `period`.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SHARED_SEGMENTS).contains(&self.segments) {
            return Err(Error::OutOfRange {
                field: "segments",
                range: "[1, 20000] segments",
                value: self.segments as f64,
                note: " (a shared warp keeps about 13 KB of memory per segment)",
            });
        }
        check_oversample(self.oversample)?;
        check_rounds(self.max_rounds)?;
        check_period("period", self.period)
    }
}

impl Default for SharedSettings {
    fn default() -> Self {
        SharedSettings {
            segments: 1000,
            strict: false,
            oversample: 10,
            max_rounds: DEFAULT_MAX_ROUNDS,
            period: DEFAULT_PERIOD,
        }
    }
}

/// A piece of a member's closed loop spliced in after a push
/// ([`SharedRetimer::splice`](crate::retime::SharedRetimer::splice)), from the common
/// parameter `p_from` (the push) to `p_to`.
///
/// The pushed robot's projection leads its place in the formation, $s_j(p)$, by `lead`
/// ($\ell$, negative behind); on the piece it is taken at
/// $\tilde s_j(p) = s_j(p) + \ell\thinspace w(p)$, with $w$ the smoothstep from 1 at `p_from` to 0
/// at `fade_to`, flat at both ends: the robot falls back into its place by `fade_to`, its
/// travelled distance and its rate $d\sigma_j/dp$ continuous there. Its travelled distance
/// is `from` plus the piece's at $\tilde s_j$; after the piece, the stored loop's plus
/// `shift_after`.
#[derive(Debug, Clone)]
pub(crate) struct MemberPiece {
    p_from: f64,
    /// Where the piece stops holding the member: `fade_to`, or a later push.
    p_to: f64,
    fade_to: f64,
    /// Whether the member is back on its stored loop at `fade_to` (otherwise the piece runs
    /// to the path's end and holds the end too).
    rejoined: bool,
    /// The path arc length where the piece's sub-path starts (just before the pushed pose's
    /// projection), and the piece's last arc length on it.
    s_from: f64,
    s_end: f64,
    lead: f64,
    from: f64,
    /// The member's travelled distance where the piece stops holding it.
    to_travel: f64,
    geometry: ClosedLoopGeometry,
    shift_after: f64,
}

/// Where a member is at one common parameter: its travelled distance and rate
/// $d\sigma_j/dp$, the loop that holds it (a spliced piece or its stored loop) and the
/// distance along that loop.
struct MemberAt<'a> {
    sigma: f64,
    rate: f64,
    geometry: &'a ClosedLoopGeometry,
    local: f64,
}

/// Member `m` with its spliced `pieces` (in order) at common parameter `p`.
fn member_at<'a>(
    m: &'a SharedMember<'_>,
    pieces: &'a [MemberPiece],
    p: f64,
) -> Result<MemberAt<'a>> {
    let (s, ds) = (m.path_arc_length)(p);
    let still = || Error::Infeasible {
        sigma: p,
        s,
        reason: STANDS_STILL,
    };
    let on = pieces
        .iter()
        .rev()
        .find(|c| c.p_from <= p && (p < c.p_to || (!c.rejoined && p <= c.p_to)));
    if let Some(c) = on {
        let span = c.fade_to - c.p_from;
        let t = ((p - c.p_from) / span).clamp(0.0, 1.0);
        let (w, dw) = (1.0 - t * t * (3.0 - 2.0 * t), -6.0 * t * (1.0 - t) / span);
        // Within the piece's own arc lengths: at the path's end the two differ by rounding.
        let own = (s + c.lead * w - c.s_from).clamp(0.0, c.s_end);
        let (x, dx) = c.geometry.travel_at(own).ok_or_else(still)?;
        return Ok(MemberAt {
            sigma: c.from + x,
            rate: dx * (ds + c.lead * dw),
            geometry: &c.geometry,
            local: x,
        });
    }
    let shift = pieces
        .iter()
        .rev()
        .find(|c| c.p_to <= p)
        .map_or(0.0, |c| c.shift_after);
    let (x, dx) = m.geometry.travel_at(s).ok_or_else(still)?;
    Ok(MemberAt {
        sigma: shift + x,
        rate: dx * ds,
        geometry: m.geometry,
        local: x,
    })
}

/// Every member's rows at one parameter, each member's travelled distance and rate there,
/// and the largest strain of their sampled loops (`ClosedLoopGeometry::tick_inflation`).
pub(crate) struct SharedRows {
    pub stage: Stage<SHARED_ROWS>,
    pub travels: Vec<(f64, f64)>,
    strain: f64,
}

/// What [`SharedProblem::splice`] changed: the stages of the nodes from `first` on (stage,
/// common parameter, unit speed bound each), and what the splice reports.
pub(crate) struct SplicedNodes {
    pub first: usize,
    pub stages: Vec<(Stage<SHARED_ROWS>, f64, f64)>,
    /// The common parameter where the pushed member is back on its stored loop and in its
    /// place in the formation, or `None` when the piece runs to the path's end.
    pub rejoin: Option<f64>,
    /// How far the pushed member's travelled distance after the piece moved (m).
    pub delta: f64,
    /// Nodes after the push whose rows changed.
    pub nodes: usize,
}

/// The rows of every member (with its spliced `pieces`) at parameter `p` in the grid segment
/// `window`, and each member's travelled distance and rate. The difference for
/// $\sigma_j^{\prime\prime}$ stays inside the window: at a corner $ds_j/dp$ jumps, and a stencil across
/// it would see the jump.
fn rows_at(
    members: &[SharedMember<'_>],
    pieces: &[Vec<MemberPiece>],
    p: f64,
    window: (f64, f64),
    h: f64,
    (um, wheel_step): (f64, f64),
) -> Result<SharedRows> {
    let mut st = Stage {
        sigma: p,
        s: p,
        b_max: f64::INFINITY,
        a: [0.0; SHARED_ROWS],
        c: [0.0; SHARED_ROWS],
        rows: 0,
        accel_scale: 1.0,
    };
    let mut at = vec![];
    let mut strain: f64 = 0.0;
    // Strictly inside the segment: at a corner the parameter maps jump, and each segment
    // must see its own side (the node's rows are the right limit, the end's the left one).
    let inset = 1e-9 * (window.1 - window.0);
    let window = (window.0 + inset, window.1 - inset);
    let p = p.clamp(window.0, window.1);
    for (j, m) in members.iter().enumerate() {
        let pieces = pieces.get(j).map_or(&[][..], Vec::as_slice);
        let here = member_at(m, pieces, p)?;
        let (sigma, d1) = (here.sigma, here.rate);
        let (lo, hi) = ((p - h).max(window.0), (p + h).min(window.1));
        let rate = |q: f64| member_at(m, pieces, q).map_or(d1, |a| a.rate);
        let d2 = if hi > lo {
            (rate(hi) - rate(lo)) / (hi - lo)
        } else {
            0.0
        };
        let smp = here.geometry.sample(here.local);
        // The sampled loop's wheel speeds, as for one robot (`Stage::at`).
        let (wp, tick) = here.geometry.wheel_rows(&smp, wheel_step);
        let factor = tick.factor;
        strain = strain.max(tick.strain);
        for k in 0..wp.count {
            for (q1, q2) in [
                (wp.first[k].left * factor, wp.second[k].left),
                (wp.first[k].right * factor, wp.second[k].right),
            ] {
                // `shared_time_optimal` admits only as many members as the rows hold.
                st.a[st.rows] = q1 * d1;
                st.c[st.rows] = q2 * d1 * d1 + q1 * d2;
                st.rows += 1;
                st.b_max = st.b_max.min((um / (q1 * d1).abs()).powi(2));
            }
        }
        at.push((sigma, d1));
    }
    Ok(SharedRows {
        stage: st,
        travels: at,
        strain,
    })
}

/// Each member's travelled distance must be a smooth function of the common parameter: on
/// every segment its increment must agree with the trapezoid of its rate. Where a robot is
/// off its path its projection can stand still (at the start, while it turns towards the
/// path; outside a corner) or jump (inside a corner) while the robot moves, which no law of
/// the common parameter can express.
fn check_smooth(
    members: &[SharedMember<'_>],
    travels: &[Vec<(f64, f64)>],
    grid: &[f64],
    reason: &'static str,
) -> Result<()> {
    for (i, w) in travels.windows(2).enumerate() {
        let delta = grid[i + 1] - grid[i];
        for ((a, b), m) in w[0].iter().zip(&w[1]).zip(members) {
            let step = b.0 - a.0;
            let trapezoid = 0.5 * (a.1 + b.1) * delta;
            if (step - trapezoid).abs() > 0.5 * trapezoid.abs() + 1e-9 * (1.0 + b.0) {
                return Err(Error::Infeasible {
                    sigma: a.0,
                    s: (m.path_arc_length)(grid[i]).0,
                    reason,
                });
            }
        }
    }
    Ok(())
}

/// Why a member has no travelled distance at a common parameter.
const STANDS_STILL: &str =
    "a member's projection does not move there (it starts off its path's start, or stands still)";

/// Why a member's loop cannot follow the common parameter from the start.
const NOT_SMOOTH: &str = "a member's closed loop does not advance smoothly with the common parameter here: its projection stands still or jumps while the robot moves off its path (turning towards it at the start, or around a corner); start the robots on their paths, and use the sign law, which slides through corners on the path";

/// Why a pushed member's spliced loop cannot follow the common parameter.
const PUSHED_NOT_SMOOTH: &str = "after the push a member's closed loop does not advance smoothly with the common parameter: its projection stands still, runs back or jumps (the robot turning towards its path, behind the path's start, or beside a corner of it), or it was pushed so far along its path that it would have to wait for the others";

/// The common parameter at which `member` reaches path arc length `s` (bisection: the map is
/// increasing).
fn parameter_at(member: &SharedMember<'_>, s: f64, p_end: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, p_end);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if (member.path_arc_length)(mid).0 < s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The grid in the common parameter: `n` uniform segments, plus a node wherever a member
/// passes a corner or a break of its closed loop (flagged when it is a corner).
fn shared_grid(members: &[SharedMember<'_>], p_end: f64, n: usize) -> (Vec<f64>, Vec<bool>) {
    let mut grid: Vec<f64> = (0..=n).map(|i| p_end * i as f64 / n as f64).collect();
    let mut corner = vec![false; n + 1];
    let gap = 1e-9 * p_end;
    for m in members {
        let geo = m.geometry;
        let events = geo.corners().iter().map(|&c| (c, true));
        for (sigma, is_corner) in events.chain(geo.breaks().iter().map(|&b| (b, false))) {
            let p = parameter_at(m, geo.sample(sigma).s, p_end);
            let k = grid.partition_point(|&x| x < p);
            let near = |j: usize| grid.get(j).is_some_and(|&x| (x - p).abs() <= gap);
            if near(k) || (k > 0 && near(k - 1)) {
                let j = if near(k) { k } else { k - 1 };
                corner[j] |= is_corner;
            } else if p > 0.0 && p < p_end {
                grid.insert(k, p);
                corner.insert(k, is_corner);
            }
        }
    }
    (grid, corner)
}

/// The time-optimal shared law over $p \in [0, p_{end}]$, rest to rest with an acceleration
/// limit, free ends without.
///
/// # Errors
/// Invalid limits or settings ([`SharedSettings::validate`]: at most
/// [`MAX_SHARED_SEGMENTS`] segments), fewer than two or more than six members, a parameter
/// map that leaves a member's path, a member whose closed loop does not advance smoothly
/// with the parameter (its projection standing still or jumping while the robot moves off
/// the path: at the start, or at a corner with a boundary layer), and [`Error::Infeasible`]
/// as for one robot.
pub fn shared_time_optimal(
    members: &[SharedMember<'_>],
    p_end: f64,
    limits: Limits,
    settings: SharedSettings,
) -> Result<SharedRefined> {
    Ok(SharedProblem::new(members, p_end, limits, settings)?
        .solve(None)?
        .0)
}

/// The discretised shared warp: the grid in the common parameter, each member's travelled
/// distance and rate at the nodes, the node stages and their rows for the pass.
#[derive(Clone)]
pub(crate) struct SharedProblem<'m, 'g> {
    members: &'m [SharedMember<'g>],
    pub(crate) limits: Limits,
    settings: SharedSettings,
    /// The step of the difference for $\sigma_j^{\prime\prime}$.
    h: f64,
    /// Margined wheel-speed limit, and how far a wheel at it turns in a control period.
    um: (f64, f64),
    pub(crate) grid: Vec<f64>,
    pub(crate) travels: Vec<Vec<(f64, f64)>>,
    pub(crate) disc: Discretisation<SHARED_ROWS, SHARED_ROWS>,
    pub(crate) leans: Vec<Lean<SHARED_ROWS>>,
    /// The nodes where the law stops (corners under an acceleration limit).
    stops: Vec<bool>,
    /// Each member's pieces of closed loop spliced in after pushes, in order.
    pieces: Vec<Vec<MemberPiece>>,
}

impl<'m, 'g> SharedProblem<'m, 'g> {
    /// Discretises the shared warp (errors as [`shared_time_optimal`]).
    pub(crate) fn new(
        members: &'m [SharedMember<'g>],
        p_end: f64,
        limits: Limits,
        settings: SharedSettings,
    ) -> Result<Self> {
        limits.validate()?;
        positive("p_end", p_end)?;
        settings.validate()?;
        let n = settings.segments;
        if members.len() < 2 {
            return Err(Error::OutOfRange {
                field: "members",
                range: "[2, 6] robots",
                value: members.len() as f64,
                note: " (a shared law is for robots that move in step; one robot's is refine's)",
            });
        }
        if members.len() > SHARED_ROWS / NODE_ROWS {
            return Err(Error::Unsupported {
                field: "members",
                why: Why::TooManyRobots,
            });
        }
        let (um, am) = limits.margined();
        let um = (um, um * settings.period);
        let h = 1e-7 * p_end;
        let (grid, corner) = shared_grid(members, p_end, n);
        let n = grid.len() - 1;
        // Each member's travelled distance and rate at the nodes (for its own law).
        let mut travels = Vec::with_capacity(n + 1);
        for (i, &p) in grid.iter().enumerate() {
            let window = (grid[i.min(n - 1)], grid[(i + 1).min(n)]);
            travels.push(rows_at(members, &[], p.min(p_end), window, h, um)?.travels);
        }
        check_smooth(members, &travels, &grid, NOT_SMOOTH)?;
        let stops: Vec<bool> = corner.iter().map(|&c| c && am.is_some()).collect();
        let mut strain: f64 = 0.0;
        let sample = |p: f64, window: (f64, f64)| {
            let rows = rows_at(members, &[], p, window, h, um)?;
            strain = strain.max(rows.strain);
            Ok(rows.stage)
        };
        let disc: Discretisation<SHARED_ROWS, SHARED_ROWS> =
            discretise(&grid, &stops, settings.oversample, true, sample)?;
        check_strain("period", strain, settings.period)?;
        // The rows for the pass do not depend on the acceleration scales strict changes.
        let leans = super::chain::leans(&disc.nodes, &grid, false);
        Ok(SharedProblem {
            members,
            limits,
            settings,
            h,
            um,
            grid,
            travels,
            disc,
            leans,
            pieces: vec![Vec::new(); members.len()],
            stops,
        })
    }

    /// The bound of every member's sampled-loop inflation ([`ClosedLoopGeometry::tick_inflation_bound`]).
    pub(crate) fn inflation_bound(&self) -> f64 {
        self.members
            .iter()
            .map(|m| m.geometry.tick_inflation_bound(self.um.1))
            .fold(0.0, f64::max)
    }

    /// Every member's rows at parameter `p` in the grid segment `window`, and each member's
    /// travelled distance and rate there.
    pub(crate) fn rows_at(&self, p: f64, window: (f64, f64)) -> Result<SharedRows> {
        rows_at(self.members, &self.pieces, p, window, self.h, self.um)
    }

    /// Where member `j` is on its closed loop at common parameter `p` (with its splices).
    ///
    /// # Errors
    /// A member's projection that does not move at `p`.
    pub(crate) fn member_sample(&self, j: usize, p: f64) -> Result<GeometrySample> {
        let at = member_at(&self.members[j], &self.pieces[j], p)?;
        Ok(at.geometry.sample(at.local))
    }

    /// Where member `j`'s stored loop holds it again after its splices: the shift of its
    /// travelled distance against the stored loop's and the travelled distance from which
    /// it holds (`None` without a splice; infinite where a piece runs to the path's end).
    pub(crate) fn member_shift(&self, j: usize) -> Option<(f64, f64)> {
        self.pieces[j].last().map(|c| {
            let from = if c.rejoined {
                c.to_travel
            } else {
                f64::INFINITY
            };
            (c.shift_after, from)
        })
    }

    /// Checks that there is a member `j`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] (field `member`).
    pub(crate) fn check_member(&self, j: usize) -> Result<()> {
        if j >= self.members.len() {
            return Err(Error::OutOfRange {
                field: "member",
                range: "[0, robots)",
                value: j as f64,
                note: "",
            });
        }
        Ok(())
    }

    /// The common parameter's end.
    pub(crate) fn p_end(&self) -> f64 {
        self.grid[self.grid.len() - 1]
    }

    /// Checks that member `j` and common parameter `p` are in the problem, before a splice.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] (fields `member`, `state.travel`) or [`Error::NotFinite`].
    pub(crate) fn check_splice(&self, j: usize, p: f64) -> Result<()> {
        let p_end = self.p_end();
        self.check_member(j)?;
        let p = finite("state.travel", p)?;
        if !(0.0..p_end).contains(&p) {
            return Err(Error::OutOfRange {
                field: "state.travel",
                range: "[0, end) of the common parameter",
                value: p,
                note: "",
            });
        }
        Ok(())
    }

    /// Member `j`'s stored closed loop.
    pub(crate) fn member_geometry(&self, j: usize) -> &ClosedLoopGeometry {
        self.members[j].geometry
    }

    /// Splices into member `j`'s closed loop a `piece` integrated from a measured pose (it
    /// was pushed) at the common parameter `p`, where its odometer reads `travel`: the piece
    /// starts from the pose's projection at path arc length `here_s`, its path at `s_from`, and
    /// rejoins the stored loop at its node `rejoin`
    /// (`None`: it runs to the path's end). [`MemberPiece`] says how the member falls back
    /// into its place in the formation. The nodes whose rows change, from the one before the
    /// push to the end of the piece (and of any piece it cuts short), are discretised again,
    /// the node nearest each break of the piece's loop moved onto it; their stages (bounds
    /// for the margined limit), parameters and unit bounds go to the re-timer's core.
    ///
    /// # Errors
    /// [`Error::Infeasible`] where the spliced loop does not advance smoothly with the
    /// common parameter, or a member's projection does not move; a control period too long
    /// for the piece's sampled loop ([`check_splice`](Self::check_splice) first).
    pub(crate) fn splice(
        &mut self,
        j: usize,
        (p, travel): (f64, f64),
        (piece, (s_from, here_s), rejoin): (ClosedLoopGeometry, (f64, f64), Option<f64>),
    ) -> Result<SplicedNodes> {
        let n = self.grid.len() - 1;
        let p_end = self.grid[n];
        let m = &self.members[j];
        let stored = m.geometry;
        let (s_p, _) = (m.path_arc_length)(p);
        let lead = here_s - s_p;
        // The piece must carry the member on from where it is: a pose whose projection stands
        // still (behind the path's start, or turning towards it) would have the member's
        // distance jump to where it moves again.
        let continues = piece
            .travel_at(here_s - s_from)
            .is_some_and(|(x, _)| x <= 1e-6 * (1.0 + travel.abs()));
        if !continues {
            return Err(Error::Infeasible {
                sigma: travel,
                s: here_s,
                reason: PUSHED_NOT_SMOOTH,
            });
        }
        // The fade ends where the piece has rejoined and at least three leads on (the fade's
        // steepest slope, 1.5 leads over its span, then takes at most half the member's pace),
        // within the piece (which after its rejoin node is the stored loop). Without a rejoin
        // it runs to the path's end.
        let piece_end_s = s_from + piece.sample(piece.travel()).s;
        let fade_s = rejoin.map(|x| {
            let s = s_from + piece.sample(x).s;
            s.max(s_p + 3.0 * lead.abs()).min(piece_end_s)
        });
        let (fade_to, rejoined) = match fade_s {
            Some(s) => (parameter_at(m, s, p_end), true),
            None => (p_end, false),
        };
        if !(fade_to > p) {
            return Err(Error::Infeasible {
                sigma: travel,
                s: here_s,
                reason: PUSHED_NOT_SMOOTH,
            });
        }
        // Where the piece stops holding the member (its travelled distance) and the stored
        // loop's shift from there on.
        let (to_travel, shift_after) = match fade_s {
            Some(s) => {
                let on_piece = piece.travel_at(s - s_from).map(|x| x.0);
                let on_stored = stored.travel_at(s).map(|x| x.0);
                match (on_piece, on_stored) {
                    (Some(a), Some(b)) => (travel + a, travel + a - b),
                    _ => {
                        return Err(Error::Infeasible {
                            sigma: travel,
                            s,
                            reason: PUSHED_NOT_SMOOTH,
                        })
                    }
                }
            }
            None => (travel + piece.travel(), 0.0),
        };
        // The nodes whose rows change: from the one before the push to the first at or after
        // the end of the new piece and of the pieces it cuts short.
        let old_end = self.pieces[j]
            .iter()
            .filter(|c| c.p_to > p)
            .map(|c| c.p_to)
            .fold(fade_to, f64::max);
        let first = self.grid.partition_point(|&x| x <= p);
        let last = self.grid.partition_point(|&x| x < old_end).min(n);
        let a = first.saturating_sub(1);
        // The member's travelled distance at the node after them, before and after the splice.
        let after_them = |pieces: &[MemberPiece], grid: &[f64]| -> Result<f64> {
            Ok(member_at(&self.members[j], pieces, grid[last + 1])?.sigma)
        };
        let before = if last < n {
            Some(after_them(&self.pieces[j], &self.grid)?)
        } else {
            None
        };
        let pieces = &mut self.pieces[j];
        pieces.retain(|c| c.p_from < p);
        if let Some(c) = pieces.last_mut() {
            if c.p_to > p {
                c.p_to = p;
                c.to_travel = travel;
                c.rejoined = true;
            }
        }
        let piece_breaks: Vec<f64> = piece.breaks().iter().map(|&b| travel + b).collect();
        pieces.push(MemberPiece {
            p_from: p,
            p_to: fade_to,
            fade_to,
            rejoined,
            s_from,
            s_end: piece_end_s - s_from,
            lead,
            from: travel,
            to_travel,
            geometry: piece,
            shift_after,
        });
        // The piece's own breaks: those before the fade's end (after it, the piece's are the
        // stored loop's, nodes already).
        let breaks = piece_breaks.into_iter().filter(|&b| b < to_travel);
        // The stored loop after the piece keeps its rows; its travelled distances move.
        let delta = match before {
            Some(b) => after_them(&self.pieces[j], &self.grid)? - b,
            None => 0.0,
        };
        for t in &mut self.travels[last + 1..] {
            t[j].0 += delta;
        }
        // A break of the piece's loop (where q'' jumps) gets the nearest node on the piece.
        for b in breaks {
            let q = self.parameter_of_travel(j, b, (p, fade_to))?;
            let k = (first..last).min_by(|&x, &y| {
                (self.grid[x] - q)
                    .abs()
                    .total_cmp(&(self.grid[y] - q).abs())
            });
            if let Some(k) = k {
                let spacing = 0.5 * (self.grid[k + 1] - self.grid[k - 1].max(p));
                if (self.grid[k] - q).abs() < 0.5 * spacing
                    && q > self.grid[k - 1].max(p)
                    && q < self.grid[k + 1]
                    && !self.stops[k]
                {
                    self.grid[k] = q;
                }
            }
        }
        // The nodes again, with one segment on each side for their bounds.
        let lo = a.saturating_sub(1);
        let hi = (last + 1).min(n);
        for i in a..=last {
            let window = (self.grid[i.min(n - 1)], self.grid[(i + 1).min(n)]);
            self.travels[i] = self.rows_at(self.grid[i].min(p_end), window)?.travels;
        }
        check_smooth(
            self.members,
            &self.travels[a..=hi],
            &self.grid[a..=hi],
            PUSHED_NOT_SMOOTH,
        )?;
        let mut strain: f64 = 0.0;
        let this = &*self;
        let sample = |q: f64, window: (f64, f64)| {
            let rows = this.rows_at(q, window)?;
            strain = strain.max(rows.strain);
            Ok(rows.stage)
        };
        let disc: Discretisation<SHARED_ROWS, SHARED_ROWS> = discretise(
            &self.grid[lo..=hi],
            &self.stops[lo..=hi],
            self.settings.oversample,
            true,
            sample,
        )?;
        check_strain("period", strain, self.settings.period)?;
        // The rows carry the margined limit already (`rows_at`); the core keeps the bound
        // at a unit limit beside them.
        let um = self.um.0;
        let stages = (a..=last)
            .map(|i| {
                let st = disc.nodes[i - lo];
                (st, self.grid[i], st.b_max / (um * um))
            })
            .collect();
        Ok(SplicedNodes {
            first: a,
            stages,
            rejoin: rejoined.then_some(fade_to),
            delta,
            nodes: last + 1 - first,
        })
    }

    /// The common parameter in `range` at which member `j` has travelled `sigma` (bisection:
    /// its travelled distance increases with the parameter).
    fn parameter_of_travel(
        &self,
        j: usize,
        sigma: f64,
        (mut lo, mut hi): (f64, f64),
    ) -> Result<f64> {
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if member_at(&self.members[j], &self.pieces[j], mid)?.sigma < sigma {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(hi)
    }

    /// The time-optimal shared law (strict's loop when asked), with the acceleration scales
    /// strict ended with; with a `schedule` of the common parameter (and an acceleration
    /// limit), the minimal warp of it instead (its times at the nodes and segment middles,
    /// without the smoothness term).
    pub(crate) fn solve(
        &self,
        schedule: Option<&dyn TimingLaw>,
    ) -> Result<(SharedRefined, Vec<f64>)> {
        let (limits, settings, grid, disc, leans) = (
            self.limits,
            self.settings,
            &self.grid,
            &self.disc,
            &self.leans,
        );
        let (_, am) = limits.margined();
        let n = grid.len() - 1;
        let mut stages = disc.nodes.clone();
        let mut scales = vec![1.0; n];
        let desired = schedule
            .map(|law| {
                let (mut t, mut middles) = (Vec::with_capacity(n + 1), Vec::with_capacity(n));
                warp::schedule_times(
                    law,
                    grid.iter().copied(),
                    0.0,
                    (&mut t, &mut middles),
                    "schedule",
                )
                .map(|()| (t, middles))
            })
            .transpose()?;
        let mut notes = vec![];
        let measured = until_within(
            settings.strict,
            limits.wheel_accel,
            settings.max_rounds,
            &mut scales,
            |scales| {
                for (st, &k) in stages.iter_mut().zip(scales) {
                    st.accel_scale = k;
                }
                let b = match am {
                    Some(_) => {
                        let ends = (Some(0.0), Some(0.0));
                        let solver = TimeOptimalSolver::Reachability;
                        let chain = Chain {
                            stages: &stages,
                            leans,
                            sigma: grid,
                            accel: am,
                            ends,
                        };
                        let fastest = time_optimal(chain, solver)?.0;
                        match &desired {
                            Some((t, middles)) => {
                                notes.clear();
                                let desired = warp::Desired {
                                    times: t,
                                    middles,
                                    smoothness: 0.0,
                                };
                                warp::minimal_warp_law(chain, desired, &fastest, &mut notes)?.0
                            }
                            None => fastest,
                        }
                    }
                    None if desired.is_some() => {
                        return Err(Error::Unsupported {
                            field: "limits.wheel_accel",
                            why: Why::RetimeWithoutAccel,
                        })
                    }
                    None => stages.iter().map(|s| s.b_max).collect(),
                };
                let law = RefinedTiming::from_squared_speeds(grid.clone(), &b);
                if !law.duration().is_finite() {
                    let i = (0..n)
                        .find(|&i| b[i] <= 0.0 && b[i + 1] <= 0.0)
                        .unwrap_or(0);
                    return Err(Error::Infeasible {
                    sigma: grid[i],
                    s: grid[i],
                    reason: "the shared law must stand still here: a member's loop does not advance with the common parameter (its projection waits at a corner while it turns off the path); the sign law slides through corners",
                });
                }
                // Largest wheel speed and acceleration of each segment on the dense resampling.
                let extremes: Vec<(f64, f64)> = (0..n)
                    .map(|i| segment_extremes(&law, i, disc.segment(i)))
                    .collect();
                Ok((law, extremes))
            },
        )?;
        let (max_u, max_a) = measured.peaks();
        let (law, rounds) = (measured.law, measured.rounds);
        let mut warnings = notes;
        if limits
            .wheel_accel
            .is_some_and(|a| max_a > a * (1.0 + ROUNDING_EXCESS))
        {
            let (speed_excess, accel_excess) = limits.excess(max_u, max_a);
            if settings.strict {
                return Err(Error::StrictNotMet {
                    rounds,
                    speed_excess,
                    accel_excess: accel_excess.unwrap_or(0.0),
                });
            }
            warnings.push(Warning::DenseExcess {
                speed_excess,
                accel_excess: accel_excess.unwrap_or(0.0),
            });
        }
        let out = member_laws(&self.travels, law.node_times(), &law.node_speeds())?;
        let refined = SharedRefined {
            duration: law.duration(),
            parameter: Arc::new(law),
            members: out,
            max_wheel_speed: max_u,
            max_wheel_accel: limits.wheel_accel.map(|_| max_a),
            warnings,
            rounds,
        };
        Ok((refined, scales))
    }
}

/// Each member's law from the common law's node times and speeds $\dot p$ and each member's
/// travelled distance and rate at the nodes: the same node times, its own distances and
/// speeds.
pub(crate) fn member_laws(
    travels: &[Vec<(f64, f64)>],
    times: &[f64],
    pdot: &[f64],
) -> Result<Vec<Arc<RefinedTiming>>> {
    let count = travels.first().map_or(0, |t| t.len());
    (0..count)
        .map(|j| {
            let sigma: Vec<f64> = travels.iter().map(|t| t[j].0).collect();
            let mut speeds: Vec<f64> = travels.iter().zip(pdot).map(|(t, v)| t[j].1 * v).collect();
            // A member's distances are exact at the nodes, and so are its speeds there; between
            // them its law has one acceleration per segment, whose increment of distance may
            // differ from the speeds' trapezoid at second order in the segment (its rate
            // d sigma_j / dp changes along it). Into a stop that difference can ask the
            // segment to end a hair below rest: the speed leaving the node before is lowered by
            // that hair (at most a thousandth of itself), so that the law ends at rest.
            for i in 0..sigma.len() - 1 {
                let mean = 2.0 * (sigma[i + 1] - sigma[i]) / (times[i + 1] - times[i]);
                let excess = speeds[i] - mean;
                if excess > 0.0 && excess <= 1e-3 * speeds[i] {
                    speeds[i] = mean;
                }
            }
            Ok(Arc::new(RefinedTiming::from_nodes(sigma, times, &speeds)?))
        })
        .collect()
}
