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
//!   every dense sample (second order where the bound slopes);
//! - the acceleration of segment $i$ acts over all of it, so its stage also holds the rows at
//!   the segment's middle and end ([`Stage::add_segment_point`]).
//!
//! Without the rows between nodes the constraints act at the nodes only (collocation). A node
//! flagged as a stop (a corner under an acceleration limit: only a stop turns the velocity
//! through it) gets the bound zero.

use super::problem::Stage;
use crate::error::Result;

/// Node stages and dense samples of a grid.
#[derive(Debug, Clone)]
pub(crate) struct Discretisation<const R: usize, const Q: usize> {
    /// One stage per node, with the bounds and rows above.
    pub nodes: Vec<Stage<R>>,
    /// Per segment its `m` samples from its start, then its end from inside: `m + 1` each.
    pub dense: Vec<Stage<Q>>,
    /// Samples per segment from its start.
    pub m: usize,
}

impl<const R: usize, const Q: usize> Discretisation<R, Q> {
    /// Segment `i`'s dense samples, its end last.
    pub fn segment(&self, i: usize) -> &[Stage<Q>] {
        &self.dense[i * (self.m + 1)..(i + 1) * (self.m + 1)]
    }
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
    mut sample: impl FnMut(f64, (f64, f64)) -> Result<Stage<Q>>,
) -> Result<Discretisation<R, Q>> {
    let n = grid.len() - 1;
    let mut dense = Vec::with_capacity(n * (m + 1));
    // Each segment's bounds for its two end nodes, taken while its samples are at hand.
    let mut corner_bounds = Vec::with_capacity(n);
    for i in 0..n {
        let window = (grid[i], grid[i + 1]);
        let first = dense.len();
        for j in 0..m {
            let x = grid[i] + (grid[i + 1] - grid[i]) * j as f64 / m as f64;
            dense.push(sample(x, window)?);
        }
        let mut end = sample(grid[i + 1], window)?;
        end.sigma = grid[i + 1];
        corner_bounds.push(segment_corner(&dense[first..], end.b_max));
        dense.push(end);
    }
    let mut out = Discretisation {
        nodes: Vec::with_capacity(n + 1),
        dense,
        m,
    };
    for i in 0..=n {
        let mut st: Stage<R> = if i < n {
            out.segment(i)[0].widen()
        } else {
            out.segment(n - 1)[m].widen()
        };
        if between_nodes {
            let right = corner_bounds.get(i).map_or(f64::INFINITY, |c| c.0);
            let left = i
                .checked_sub(1)
                .map_or(f64::INFINITY, |j| corner_bounds[j].1);
            st.b_max = left.min(right);
        }
        if stops[i] {
            st.b_max = 0.0;
        }
        if i < n && between_nodes {
            let delta = grid[i + 1] - grid[i];
            let seg = out.segment(i);
            st.add_segment_point(&seg[m / 2], 0.5, delta);
            st.add_segment_point(&seg[m], 1.0, delta);
        }
        out.nodes.push(st);
    }
    Ok(out)
}

/// The bounds $(B_L, B_R)$ a segment allows its two end nodes on the squared speed, given
/// the bounds $\bar b_j$ at its dense samples (`samples`, from its start, at fractions
/// $t_j = j/m$) and `end` at its end: any $b_L \le B_L$, $b_R \le B_R$ keep the linear
/// $b = (1-t) b_L + t b_R$ under every $\bar b_j$.
///
/// One end is held at the least sample bound $\ell$ and the other raised as far as the samples
/// allow, $B_L = \min_{j<m} (\bar b_j - t_j \ell)/(1 - t_j)$ (or the mirror image); of the two
/// the one with the larger sum is kept. Both are at least $\ell$ at each end, which bounding
/// both ends by $\ell$ would give, and where $\bar b$ slopes smoothly the raised end falls
/// short of its own bound by $O(\Delta^2)$ only, not $O(\Delta)$: the speed-limited stretches
/// converge at second order.
pub(crate) fn segment_corner<const Q: usize>(samples: &[Stage<Q>], end: f64) -> (f64, f64) {
    let m = samples.len() as f64;
    let least = samples.iter().map(|s| s.b_max).fold(end, f64::min);
    let t = |j: usize| j as f64 / m;
    let raised_left = samples
        .iter()
        .enumerate()
        .map(|(j, s)| (s.b_max - t(j) * least) / (1.0 - t(j)))
        .fold(f64::INFINITY, f64::min);
    let raised_right = samples
        .iter()
        .enumerate()
        .skip(1)
        .map(|(j, s)| (s.b_max - (1.0 - t(j)) * least) / t(j))
        .fold(end, f64::min);
    if raised_left >= raised_right {
        (raised_left, least)
    } else {
        (least, raised_right)
    }
}
