//! The one discretisation of every refiner: grid nodes, dense samples, node bounds, stops
//! and the rows between nodes, for any sampler of the wheel path (one robot's closed loop,
//! or every member of a shared warp at a common parameter).
//!
//! Given the grid $x_0 < \dots < x_N$ (corners and breaks already nodes), each segment is
//! sampled at $m$ points from its start, $x_i + (x_{i+1} - x_i) j/m$, and at its end
//! approached from inside (the left limit at a corner, where the wheel path jumps). Node
//! $i$'s stage is the first sample of segment $i$ (the last segment's end for node $N$).
//! Between the nodes:
//! - the speed bound of a node is the lower of the two its segments allow it, each segment's
//!   pair from [`segment_corner`], so that $b$, linear between nodes, stays under the bound at
//!   every dense sample and between them ([`bounds_between`]; second order where the bound
//!   slopes);
//! - the acceleration of segment $i$ acts over all of it, so its stage also holds the rows at
//!   the segment's middle and end ([`Stage::add_segment_point`]).
//!
//! Without the rows between nodes the constraints act at the nodes only (collocation). A node
//! flagged as a stop (a corner under an acceleration limit: only a stop turns the velocity
//! through it) gets the bound zero.

use super::problem::{Point, Stage};
use crate::error::{Error, Result};
use crate::geometry::ClosedLoopGeometry;

/// Node stages and dense samples of a grid.
#[derive(Debug, Clone, Default)]
pub(crate) struct Discretisation<const R: usize, const Q: usize> {
    /// One stage per node, with the bounds and rows above.
    pub nodes: Vec<Stage<R>>,
    /// Per segment its `m` samples from its start, then its end from inside: `m + 1` each.
    pub dense: Vec<Stage<Q>>,
    /// Samples per segment from its start.
    pub m: usize,
    /// Work of [`discretise_into`]: each segment's bounds for its end nodes, and one
    /// segment's bound points ([`bounds_between`]).
    corner_bounds: Vec<(f64, f64)>,
    points: Vec<(f64, f64)>,
}

impl<const R: usize, const Q: usize> Discretisation<R, Q> {
    /// Segment `i`'s dense samples, its end last.
    pub fn segment(&self, i: usize) -> &[Stage<Q>] {
        segment_of(&self.dense, self.m, i)
    }
}

/// Segment `i`'s samples in `dense`, `m + 1` per segment.
fn segment_of<T>(dense: &[T], m: usize, i: usize) -> &[T] {
    &dense[i * (m + 1)..(i + 1) * (m + 1)]
}

/// Discretises `grid` with `m` samples per segment: `sample(x, (start, end))` gives the rows
/// at `x` of the segment from `start` to `end` (the sampler takes the end from inside, and
/// the result's `sigma` is set to `x`); `stops` flags the nodes that must be at rest;
/// `between_nodes` as in the module docs.
pub(crate) fn discretise<const R: usize, const Q: usize>(
    grid: &[f64],
    stops: &[bool],
    m: usize,
    between_nodes: bool,
    sample: impl FnMut(f64, (f64, f64)) -> Result<Stage<Q>>,
) -> Result<Discretisation<R, Q>> {
    let mut out = Discretisation::default();
    discretise_into(&mut out, grid, stops, m, between_nodes, sample)?;
    Ok(out)
}

/// [`discretise`] into `out`, whose buffers it reuses: a grid no larger than the last
/// allocates nothing.
pub(crate) fn discretise_into<const R: usize, const Q: usize>(
    out: &mut Discretisation<R, Q>,
    grid: &[f64],
    stops: &[bool],
    m: usize,
    between_nodes: bool,
    mut sample: impl FnMut(f64, (f64, f64)) -> Result<Stage<Q>>,
) -> Result<()> {
    let n = grid.len() - 1;
    let Discretisation {
        nodes,
        dense,
        m: out_m,
        corner_bounds,
        points,
    } = out;
    *out_m = m;
    // Sized once: grown by doubling, the dense samples would be copied and allocated twice
    // over.
    dense.clear();
    dense.reserve(n * (m + 1));
    nodes.clear();
    nodes.reserve(n + 1);
    // Each segment's bounds for its two end nodes, and its start node's stage, taken while
    // its samples are at hand (at N = 10000 the dense samples fill megabytes: a second
    // sweep over them would read each segment's from memory again).
    corner_bounds.clear();
    corner_bounds.reserve(n);
    let node = |seg: &[Stage<Q>], left: f64, right: f64, i: usize| {
        let mut st: Stage<R> = seg[0].widen();
        if between_nodes {
            st.b_max = left.min(right);
        }
        if stops[i] {
            st.b_max = 0.0;
        }
        if between_nodes {
            let delta = grid[i + 1] - grid[i];
            st.add_segment_point(&seg[m / 2], 0.5, delta);
            st.add_segment_point(&seg[m], 1.0, delta);
        }
        st
    };
    for i in 0..n {
        let window = (grid[i], grid[i + 1]);
        let first = dense.len();
        for j in 0..m {
            let x = grid[i] + (grid[i + 1] - grid[i]) * j as f64 / m as f64;
            dense.push(sample(x, window)?);
        }
        let mut end = sample(grid[i + 1], window)?;
        end.sigma = grid[i + 1];
        dense.push(end);
        bounds_between(&dense[first..], points);
        let corner = segment_corner(points);
        corner_bounds.push(corner);
        let left = i
            .checked_sub(1)
            .map_or(f64::INFINITY, |j| corner_bounds[j].1);
        nodes.push(node(&dense[first..], left, corner.0, i));
    }
    // The last node: the last segment's end, bounded by that segment alone.
    let mut last: Stage<R> = dense[dense.len() - 1].widen();
    if between_nodes {
        last.b_max = corner_bounds[n - 1].1;
    }
    if stops[n] {
        last.b_max = 0.0;
    }
    nodes.push(last);
    Ok(())
}

/// The speed bounds along one segment as (fraction of the segment, bound on $b$): each
/// sample's and, between two samples, those of the wheel path interpolated between them at
/// a quarter, half and three quarters of the way and at any peak of $|q^\prime|$ there.
/// Where the wheel path changes fast (a heading transient close to the axle, where it grows
/// several times over within a segment) the bound $\bar b \propto 1/\max_k|q^\prime_k|^2$
/// curves between the samples, and a linear $b$ under the samples alone passes above it
/// between them, by more than the margin. Each row $a_k = q^\prime_k$ is taken as the
/// cubic Hermite interpolant of its values and slopes $c_k = q^{\prime\prime}_k$ at the two
/// samples (fourth-order accurate), and the bound scaled from the nearer sample's as
/// $1/\max_k |a_k|^2$ (the bounds carry the squared limit where the sampler puts it in).
/// Samples whose rows differ (the chattering directions start) add no point between them.
/// `samples` are the segment's, its end last; the points go to `out` (cleared first).
fn bounds_between<const Q: usize>(samples: &[Stage<Q>], out: &mut Vec<(f64, f64)>) {
    // Samples at j / m of the segment, its end at 1.
    let m = (samples.len() - 1) as f64;
    let own = |st: &Stage<Q>| st.a[..st.rows].iter().fold(0.0f64, |m, a| m.max(a.abs()));
    out.clear();
    for (j, a) in samples.iter().enumerate() {
        out.push((j as f64 / m, a.b_max));
        let Some(b) = samples.get(j + 1) else { break };
        let (ra, rb) = (own(a), own(b));
        if a.rows != b.rows || !(ra > 0.0 && rb > 0.0) {
            continue;
        }
        let delta = b.sigma - a.sigma;
        // A row's Hermite interpolant leaves its chord by at most a quarter of its slopes'
        // largest departure from the chord. A row that stays under both samples' largest
        // rows cannot bound a linear b there (b stays under the larger sample bound); where
        // the others' slopes depart from their chords by at most FLAT of those rows, the
        // samples bound them too: no points.
        let floor = ra.min(rb);
        let mut rows = [Hermite([0.0; 4]); Q];
        let (mut count, mut bent) = (0, false);
        for k in 0..a.rows {
            let (m0, m1, chord) = (delta * a.c[k], delta * b.c[k], b.a[k] - a.a[k]);
            let departure = (m0 - chord).abs().max((m1 - chord).abs());
            if a.a[k].abs().max(b.a[k].abs()) + 0.25 * departure > floor {
                bent |= departure > FLAT * floor;
                rows[count] = Hermite::new(a.a[k], m0, b.a[k], m1);
                count += 1;
            }
        }
        if !bent {
            continue;
        }
        let rows = &rows[..count];
        let mut at = |t: f64| {
            let peak = rows.iter().map(|h| h.at(t).abs()).fold(0.0, f64::max);
            let (scale, bound) = if t <= 0.5 {
                (ra, a.b_max)
            } else {
                (rb, b.b_max)
            };
            if peak > 0.0 {
                out.push(((j as f64 + t) / m, bound * (scale / peak).powi(2)));
            }
        };
        for t in [0.25, 0.5, 0.75] {
            at(t);
        }
        for t in rows.iter().flat_map(Hermite::extrema) {
            at(t);
        }
    }
}

/// How far a row's slopes at two dense samples may depart from its chord between them,
/// relative to the largest row, for [`bounds_between`] to add no point between them: the
/// bound then leaves the samples' by at most $5\cdot10^{-4}$ of itself there, a tenth of the
/// default margin.
const FLAT: f64 = 1e-3;

/// The cubic Hermite interpolant on $[0, 1]$ with values `p0`, `p1` and slopes `m0`, `m1`
/// (per unit $t$) at its ends, in power form.
#[derive(Debug, Clone, Copy)]
struct Hermite([f64; 4]);

impl Hermite {
    fn new(p0: f64, m0: f64, p1: f64, m1: f64) -> Self {
        Hermite([
            p0,
            m0,
            -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
            2.0 * p0 + m0 - 2.0 * p1 + m1,
        ])
    }

    fn at(&self, t: f64) -> f64 {
        let c = &self.0;
        c[0] + t * (c[1] + t * (c[2] + t * c[3]))
    }

    /// Where $H^\prime = m_0 + 2 c_2 t + 3 c_3 t^2$ vanishes inside $(0, 1)$.
    fn extrema(&self) -> impl Iterator<Item = f64> {
        let (qa, qb, qc) = (3.0 * self.0[3], 2.0 * self.0[2], self.0[1]);
        let roots = if qa.abs() <= 1e-14 * (qb.abs() + qc.abs()) {
            [(qb != 0.0).then(|| -qc / qb), None]
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            // The pair of roots without cancellation.
            let q = -0.5 * (qb + qb.signum() * disc.max(0.0).sqrt());
            if disc < 0.0 || q == 0.0 {
                [None, None]
            } else {
                [Some(q / qa), Some(qc / q)]
            }
        };
        roots.into_iter().flatten().filter(|t| *t > 0.0 && *t < 1.0)
    }
}

/// The bounds $(B_L, B_R)$ a segment allows its two end nodes on the squared speed, given
/// the bounds $\bar b_j$ at fractions $t_j$ of it (`points`, from its start $t = 0$ to its
/// end $t = 1$, [`bounds_between`]): any $b_L \le B_L$, $b_R \le B_R$ keep the linear
/// $b = (1-t) b_L + t b_R$ under every $\bar b_j$.
///
/// One end is held at the least bound $\ell$ and the other raised as far as the points
/// allow, $B_L = \min_{t_j<1} (\bar b_j - t_j \ell)/(1 - t_j)$ (or the mirror image); of the
/// two the one with the larger sum is kept. Both are at least $\ell$ at each end, which
/// bounding both ends by $\ell$ would give, and where $\bar b$ slopes smoothly the raised end
/// falls short of its own bound by $O(\Delta^2)$ only, not $O(\Delta)$: the speed-limited
/// stretches converge at second order.
pub(crate) fn segment_corner(points: &[(f64, f64)]) -> (f64, f64) {
    let least = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let raised_left = points
        .iter()
        .filter(|p| p.0 < 1.0)
        .map(|&(t, b)| (b - t * least) / (1.0 - t))
        .fold(f64::INFINITY, f64::min);
    let raised_right = points
        .iter()
        .filter(|p| p.0 > 0.0)
        .map(|&(t, b)| (b - (1.0 - t) * least) / t)
        .fold(f64::INFINITY, f64::min);
    if raised_left >= raised_right {
        (raised_left, least)
    } else {
        (least, raised_right)
    }
}

/// Refuses a control `period` (the setting `field`) whose sampled loop is strained beyond
/// what [`ClosedLoopGeometry::tick_inflation`] bounds (`strain` over 1 somewhere), naming
/// the longest period that works.
pub(crate) fn check_strain(field: &'static str, strain: f64, period: f64) -> Result<()> {
    if strain > 1.0 {
        return Err(Error::PeriodTooLong {
            field,
            period,
            longest: period / strain,
        });
    }
    Ok(())
}

/// How the closed loop is sampled into rows: for the sampled controller that will run it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SampleRule {
    /// From here on both chattering directions of the sign law (a sampled controller may
    /// start chattering a little before the geometry's switch).
    pub chatter_from: Option<f64>,
    /// How far a wheel at the (margined) limit turns in one control period, $U_m\thinspace
    /// dt$ (rad): the rows cover the sampled loop ([`ClosedLoopGeometry::tick_inflation`]).
    pub wheel_step: f64,
}

/// The rows at `x` of the segment `window` of the closed loop: its end taken from inside (the
/// left limit at a corner), by `rule`; and the sampled loop's strain there
/// ([`ClosedLoopGeometry::tick_inflation`]). `cursor` warm-starts the geometry lookup.
pub(crate) fn sample_point(
    geometry: &ClosedLoopGeometry,
    rule: SampleRule,
    x: f64,
    (a, b): (f64, f64),
    cursor: &mut usize,
) -> (Point, f64) {
    // A segment's end is sampled a hair inside it (its own side of a corner).
    let inside = x.min(b - 1e-9 * (b - a));
    let mut smp = geometry.sample_near(inside, cursor);
    if rule.chatter_from.is_some_and(|c| inside >= c) && !smp.sliding {
        smp.direction += geometry.steering().eta * smp.offset.signum();
        smp.sliding = true;
    }
    // One wheel path for both: the rows and the sampled loop's factor on them.
    let (wp, tick) = geometry.wheel_rows(&smp, rule.wheel_step);
    let mut point = Point::at(&smp, &wp, tick.factor);
    // The path arc length at `x` itself (a schedule is read there: where the law ends at
    // rest, a hair's distance is a visible time), to second order in the hair.
    point.s += smp.s_rate * (x - inside);
    (point, tick.strain)
}
