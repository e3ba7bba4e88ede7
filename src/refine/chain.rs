//! The discretised time-optimal problem as every solver of it takes it (the reachability
//! pass, its exact windows, the SOCP), as argmin separates a problem from its solvers: the
//! node stages $i = 0..N$ with their rows for the pass, the nodes' travelled distances
//! $\sigma_i$, the acceleration limit (which each stage scales) and the squared speeds fixed
//! at the ends. A window is the same problem on the nodes $p..=q$.

use super::problem::{Ends, Stage};

/// A chain of node stages and everything a time-optimal solve of it needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chain<'a, const R: usize> {
    /// The stages, one per node.
    pub stages: &'a [Stage<R>],
    /// Their rows for the reachability pass, aligned with `stages`.
    pub leans: &'a [Lean<R>],
    /// The nodes' travelled distances.
    pub sigma: &'a [f64],
    /// The acceleration limit, if any.
    pub accel: Option<f64>,
    /// Squared speeds fixed at the first and last node.
    pub ends: Ends,
}

impl<'a, const R: usize> Chain<'a, R> {
    /// The chain on nodes `p..=q`, with `ends` fixed there.
    pub fn window(&self, p: usize, q: usize, ends: Ends) -> Chain<'a, R> {
        Chain {
            stages: &self.stages[p..=q],
            leans: &self.leans[p..=q],
            sigma: &self.sigma[p..=q],
            accel: self.accel,
            ends,
        }
    }

    /// The same chain with other stages (a copy with changed bounds), aligned with these.
    pub fn with_stages<'b>(&self, stages: &'b [Stage<R>]) -> Chain<'b, R>
    where
        'a: 'b,
    {
        Chain { stages, ..*self }
    }
}

/// A stage's acceleration rows in the pass's terms, for a unit limit: with $y = x_{i+1}$,
/// row $k$ is $|y - s_k x| \le A h_k$ ($s_k = 1 - 2\Delta c_k/a_k$, $h_k = 2\Delta/|a_k|$), and
/// $x \le A\thinspace \kappa$ gathers the rows without a lever on $u$ ($x \le A/|c_k|$) and the pairwise
/// comparisons of the rows' lower and upper bounds ($|s_j - s_k|\thinspace x \le A(h_j + h_k)$).
///
/// All of this is linear in $A$ (the limit times the stage's scale), so it is computed once
/// per grid and serves every limit: the pass then costs O(rows) per stage, not O(rows^2),
/// and a re-time with new limits reuses it. Rows whose two bounds are dominated by the
/// others' on all of $0 \le x \le A\kappa$ (the node, middle and end rows of a smooth
/// segment mostly are) can be dropped: they bind nowhere, for any $A$. That costs
/// O(rows^2) per stage once, worth it where the passes run many times (the re-timer), not
/// for one solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lean<const R: usize> {
    pub(super) slope: [f64; R],
    pub(super) half: [f64; R],
    pub(super) count: usize,
    pub(super) cap: f64,
}

impl<const R: usize> Lean<R> {
    /// The rows of `stage`, whose segment has length `delta`; with `prune`, without those
    /// that bind nowhere.
    pub(crate) fn new(stage: &Stage<R>, delta: f64, prune: bool) -> Self {
        let mut l = Lean {
            slope: [0.0; R],
            half: [0.0; R],
            count: 0,
            cap: f64::INFINITY,
        };
        for k in 0..stage.rows {
            let (a, c) = (stage.a[k], stage.c[k]);
            if a.abs() <= 1e-12 * (c.abs() * delta).max(1e-300) {
                // No lever on u: the row bounds x alone.
                if c != 0.0 {
                    l.cap = l.cap.min(1.0 / c.abs());
                }
                continue;
            }
            l.slope[l.count] = 1.0 - 2.0 * delta * c / a;
            l.half[l.count] = 2.0 * delta / a.abs();
            l.count += 1;
        }
        for k in 0..l.count {
            for j in k + 1..l.count {
                // Row j's lower bound under row k's upper one, and k's under j's: the cut with
                // the positive coefficient is the one that can bind.
                let d = (l.slope[j] - l.slope[k]).abs();
                let rhs = l.half[j] + l.half[k];
                if rhs < l.cap * d {
                    l.cap = rhs / d;
                }
            }
        }
        if !prune {
            return l;
        }
        let mut keep = [false; R];
        for (k, kept) in keep.iter_mut().enumerate().take(l.count) {
            *kept = l.alone(k, 1.0) || l.alone(k, -1.0);
        }
        let mut m = 0;
        for (k, _) in keep
            .iter()
            .enumerate()
            .take(l.count)
            .filter(|(_, &kept)| kept)
        {
            l.slope[m] = l.slope[k];
            l.half[m] = l.half[k];
            m += 1;
        }
        l.count = m;
        l
    }

    /// No rows: a stage without a segment (the last node).
    pub(crate) fn empty() -> Self {
        Lean {
            slope: [0.0; R],
            half: [0.0; R],
            count: 0,
            cap: f64::INFINITY,
        }
    }

    /// The sides of the rows that bind somewhere on $0 \le x \le \min(\kappa, x_{max})$ (per
    /// unit $A$), as $(s, h, \pm 1)$: $\pm(y - s x) \le A h$. On that range the others are
    /// implied by them: where a node's own bound $x \le \bar b$ is below $A\kappa$ this drops
    /// more than [`Lean::new`]'s pruning can, which holds for every $A$.
    pub(crate) fn sides(&self, x_max: f64) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let hi = self.cap.min(x_max);
        (0..self.count).flat_map(move |k| {
            [1.0, -1.0]
                .into_iter()
                .filter(move |&side| self.alone_below(k, side, hi))
                .map(move |side| (self.slope[k], self.half[k], side))
        })
    }

    /// The rows of `stage`'s segment for an interior-point solver in $z = x / $ `scale` under
    /// the acceleration limit `am` (the limit times the stage's scale): the bound of node
    /// $z_k$ (its speed bound and the cap of the rows without a lever), and the sides that can
    /// bind below it as $(p, q, r)$, $p z_k + q z_{k+1} \le r$, scaled so that
    /// $\max(|p|, |q|) = 1$.
    pub(crate) fn scaled_sides(
        &self,
        stage: &Stage<R>,
        am: f64,
        scale: f64,
    ) -> (f64, impl Iterator<Item = (f64, f64, f64)> + '_) {
        let mut upper = stage.b_max / scale;
        if self.cap.is_finite() {
            upper = upper.min(am * self.cap / scale);
        }
        let x_max = if am > 0.0 {
            stage.b_max / am
        } else {
            f64::INFINITY
        };
        let sides = self.sides(x_max).map(move |(slope, half, side)| {
            // side (y - slope x) <= am half, in z = x / scale.
            let w = slope.abs().max(1.0);
            (-side * slope / w, side / w, am * half / (scale * w))
        });
        (upper, sides)
    }

    /// Whether row k's upper bound (`side` 1) or lower bound (`side` -1) is strictly the
    /// tightest somewhere on $0 \le x \le \kappa$: the bound is $s_k x + $ `side` $h_k$.
    /// Of identical rows the first is kept.
    fn alone(&self, k: usize, side: f64) -> bool {
        self.alone_below(k, side, self.cap)
    }

    /// As [`Lean::alone`] on $0 \le x \le$ `top`.
    fn alone_below(&self, k: usize, side: f64, top: f64) -> bool {
        let (mut lo, mut hi) = (0.0f64, top);
        let (sk, hk) = (side * self.slope[k], self.half[k]);
        for j in 0..self.count {
            if j == k {
                continue;
            }
            // Tighter than row j: side (s_k - s_j) x < h_j - h_k.
            let (coef, rhs) = (sk - side * self.slope[j], self.half[j] - hk);
            if coef > 0.0 {
                hi = hi.min(rhs / coef);
            } else if coef < 0.0 {
                lo = lo.max(rhs / coef);
            } else if rhs < 0.0 || (rhs == 0.0 && j < k) {
                return false;
            }
        }
        lo < hi || (lo == hi && top == 0.0)
    }
}

/// The rows of every stage of a chain (the last, which has no segment, none), pruned with
/// `prune`.
pub(crate) fn leans<const R: usize>(
    stages: &[Stage<R>],
    sigma: &[f64],
    prune: bool,
) -> Vec<Lean<R>> {
    let mut out = Vec::with_capacity(stages.len());
    leans_into(stages, sigma, prune, &mut out);
    out
}

/// [`leans`] into `out` (cleared first), reusing its buffer.
pub(crate) fn leans_into<const R: usize>(
    stages: &[Stage<R>],
    sigma: &[f64],
    prune: bool,
    out: &mut Vec<Lean<R>>,
) {
    let n = stages.len() - 1;
    out.clear();
    out.reserve(n + 1);
    out.extend((0..=n).map(|i| match i < n {
        true => Lean::new(&stages[i], sigma[i + 1] - sigma[i], prune),
        false => Lean::empty(),
    }));
}
