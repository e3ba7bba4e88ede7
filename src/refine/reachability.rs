//! The O(N) time-optimal pass: controllable sets backwards, then the greedy forward pass
//! (the reachability analysis of TOPP-RA, Pham and Pham 2018).
//!
//! Stage $i$ has the state $x_i = b_i = \dot\sigma_i^2$ and the control $u_i = \ddot\sigma$ on
//! segment $i$, with $x_{i+1} = x_i + 2\Delta_i u_i$. Its constraints are linear in $(u, x)$:
//! $0 \le x \le \bar b_i$ (wheel speeds) and $|a_k u + c_k x| \le A$ for each wheel and
//! commanded direction $k$ (wheel accelerations, $a = q'$, $c = q''$). Substituting
//! $y = x_{i+1}$, each constraint bounds $y$ between affine functions of $x$, so the set of
//! $x$ from which $y$ can land in the next controllable set is an interval, found exactly
//! from the pairwise comparisons of the lower and upper bounds.
//!
//! # When the greedy pass is optimal
//! Write each upper bound as $y \le \alpha_k x + \beta_k$. If every bound that decides the
//! forward pass's choice has $\alpha_k \ge 0$, the greedy sequence $x^g$ dominates every
//! feasible sequence $x^*$: by induction, $x^g_i \ge x^*_i$ gives
//! $x^g_{i+1} = \alpha_k x^g_i + \beta_k \ge \alpha_k x^*_i + \beta_k \ge x^*_{i+1}$ (or
//! $x^g_{i+1}$ is the top of the controllable set, which bounds $x^*_{i+1}$ too). The
//! duration $\sum 2\Delta_i/(\sqrt{x_i} + \sqrt{x_{i+1}})$ falls in every $x_i$, so $x^g$ is
//! optimal, exactly. A bound with $\alpha_k = 1 - 2\Delta c_k/a_k < 0$ appears where a wheel
//! nearly stops ($|q'_k| < 2\Delta|q''_k|$, a wheel reversing in a heading transient): there a
//! faster node can force a slower next one, and the optimum may trade the two. The pass
//! stops at the first stage where such a bound decides the choice; the caller solves a window
//! there exactly and resumes the pass after it ([`forward`] from any node).

use super::problem::Stage;
use crate::error::{Error, Result};

/// Bounds on $y = x_{i+1}$ as functions of $x = x_i$: the next controllable set
/// $[\ell, h]$, and per row $|y - \alpha_k x| \le \beta_k$; and the bound on $x$ alone.
struct StageBounds<const R: usize> {
    next: (f64, f64),
    slope: [f64; R],
    half: [f64; R],
    count: usize,
    x_max: f64,
}

impl<const R: usize> StageBounds<R> {
    /// The upper bounds on y at x: the next set's top and every row's (slope, value).
    fn uppers(&self, x: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        std::iter::once((0.0, self.next.1))
            .chain((0..self.count).map(move |k| (self.slope[k], self.slope[k] * x + self.half[k])))
    }
}

fn stage_bounds<const R: usize>(
    stage: &Stage<R>,
    delta: f64,
    accel: Option<f64>,
    next: (f64, f64),
) -> StageBounds<R> {
    let mut b = StageBounds {
        next,
        slope: [0.0; R],
        half: [0.0; R],
        count: 0,
        x_max: stage.b_max,
    };
    if let Some(am) = accel {
        let am = am * stage.accel_scale;
        for k in 0..stage.rows {
            let (a, c) = (stage.a[k], stage.c[k]);
            if a.abs() <= 1e-12 * (c.abs() * delta).max(1e-300) {
                // No lever on u: the row bounds x alone.
                if c != 0.0 {
                    b.x_max = b.x_max.min(am / c.abs());
                }
                continue;
            }
            b.slope[b.count] = 1.0 - 2.0 * delta * c / a;
            b.half[b.count] = 2.0 * delta * am / a.abs();
            b.count += 1;
        }
    }
    b
}

/// The interval of x in [0, x_max] where every lower bound on y stays below every upper one.
fn feasible_x<const R: usize>(b: &StageBounds<R>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (0.0f64, b.x_max);
    let mut empty = false;
    // Intersects [lo, hi] with {x : coef x <= rhs}. A stage has up to R^2 of these and few
    // tighten anything: the comparison multiplies, and only a tightening cut divides (the
    // plain min/max with a division per cut made the whole solve 17-20 % slower).
    let mut cut = |coef: f64, rhs: f64| {
        if coef > 0.0 {
            if rhs < hi * coef {
                hi = hi.min(rhs / coef);
            }
        } else if coef < 0.0 {
            if rhs < lo * coef {
                lo = lo.max(rhs / coef);
            }
        } else if rhs < 0.0 {
            empty = true;
        }
    };
    let (l, h) = b.next;
    cut(0.0, h - l);
    for k in 0..b.count {
        let (sk, hk) = (b.slope[k], b.half[k]);
        // Row k's lower bound under the next set's top, and its upper bound over its bottom.
        cut(sk, h + hk);
        cut(-sk, hk - l);
        for j in k + 1..b.count {
            // Row j's lower bound under row k's upper one, and k's under j's: the two cuts
            // have opposite coefficients and the same right side (halves are >= 0), so only
            // the one with the positive coefficient can bind (the other asks x >= a negative
            // number).
            cut((b.slope[j] - sk).abs(), b.half[j] + hk);
        }
    }
    let tol = 1e-12 * (1.0 + hi.abs());
    if !empty && lo <= hi + tol {
        Some((lo, hi.max(lo)))
    } else {
        None
    }
}

/// The forward pass's result.
pub(crate) struct Pass {
    /// Squared speeds at the nodes.
    pub b: Vec<f64>,
    /// The first stage where a decreasing bound decided the choice: the states after it are
    /// not set (they are zero).
    pub uncertified: Option<usize>,
    /// The controllable sets $[\ell_i, h_i]$: the states from which the end can be reached.
    pub sets: Vec<(f64, f64)>,
}

/// Squared speeds at the nodes of the time-optimal law.
///
/// `start` and `end` fix $b_0$ and $b_N$ when given; otherwise the end is free. `stop` as in
/// [`forward`].
pub(crate) fn solve<const R: usize>(
    stages: &[Stage<R>],
    sigma: &[f64],
    accel: Option<f64>,
    start: Option<f64>,
    end: Option<f64>,
    stop: bool,
) -> Result<Pass> {
    let n = stages.len() - 1;
    let mut sets = vec![(0.0, 0.0); n + 1];
    let last = &stages[n];
    // Rest is always admissible, so only a fixed end speed can empty a controllable set; the
    // error then gives the fastest end the start can reach (the pass with a free end).
    let end_too_fast = |b: f64, note: &'static str| -> Error {
        match solve(stages, sigma, accel, start, None, false) {
            Ok(free) => Error::BoundaryTooFast {
                field: "boundary.end_speed",
                value: b.sqrt(),
                largest: free.b[n].max(0.0).sqrt(),
                note,
            },
            Err(e) => e,
        }
    };
    sets[n] = match end {
        Some(b) if b <= last.b_max * (1.0 + 1e-12) => (b, b),
        Some(b) => return Err(end_too_fast(b, " (the wheel-speed limit at the end)")),
        None => (0.0, last.b_max),
    };
    for i in (0..n).rev() {
        let b = stage_bounds(&stages[i], sigma[i + 1] - sigma[i], accel, sets[i + 1]);
        match feasible_x(&b) {
            Some(set) => sets[i] = set,
            None => {
                let b = end.unwrap_or(0.0);
                return Err(end_too_fast(
                    b,
                    " (the wheels cannot reach it from the start within the acceleration limit)",
                ));
            }
        }
    }
    let mut x = vec![0.0; n + 1];
    x[0] = match start {
        Some(b) if b <= sets[0].1 * (1.0 + 1e-9) + 1e-15 => b.min(sets[0].1),
        Some(b) => {
            return Err(Error::BoundaryTooFast {
                field: "boundary.start_speed",
                value: b.sqrt(),
                largest: sets[0].1.max(0.0).sqrt(),
                note: if b > stages[0].b_max {
                    " (the wheel-speed limit at the start)"
                } else {
                    " (from a faster start the wheels cannot slow down in time further on)"
                },
            })
        }
        None => sets[0].1,
    };
    let uncertified = forward(stages, sigma, accel, &sets, &mut x, 0, stop);
    Ok(Pass {
        b: x,
        uncertified,
        sets,
    })
}

/// The greedy forward pass from node `from` (whose state `x[from]` is set): each next state
/// the largest the stage allows. With `stop`, it stops at the first stage where a falling
/// bound decides the choice and returns it (the states up to it are set); without, it runs to
/// the end and returns that first stage (a feasible sequence, not certified optimal).
pub(crate) fn forward<const R: usize>(
    stages: &[Stage<R>],
    sigma: &[f64],
    accel: Option<f64>,
    sets: &[(f64, f64)],
    x: &mut [f64],
    from: usize,
    stop: bool,
) -> Option<usize> {
    let mut first = None;
    let n = stages.len() - 1;
    for i in from..n {
        let b = stage_bounds(&stages[i], sigma[i + 1] - sigma[i], accel, sets[i + 1]);
        let (mut rising, mut falling) = (f64::INFINITY, f64::INFINITY);
        for (slope, y) in b.uppers(x[i]) {
            if slope >= 0.0 {
                rising = rising.min(y);
            } else {
                falling = falling.min(y);
            }
        }
        // Ties with a rising bound keep the dominance argument; rounding is not a decision.
        if first.is_none() && falling < rising - 1e-12 * rising.abs() {
            first = Some(i);
            if stop {
                return first;
            }
        }
        x[i + 1] = rising.min(falling).clamp(sets[i + 1].0, sets[i + 1].1);
    }
    first
}

/// `y` clamped into what stage `i` allows after state `x`: between every row's lower and upper
/// bound and within the next controllable set. Makes a solution from another solver (to its
/// tolerances) exactly feasible for the pass's own constraints.
pub(crate) fn clamp_next<const R: usize>(
    stage: &Stage<R>,
    delta: f64,
    accel: Option<f64>,
    next: (f64, f64),
    x: f64,
    y: f64,
) -> f64 {
    let b = stage_bounds(stage, delta, accel, next);
    let (mut lo, mut hi) = next;
    for k in 0..b.count {
        lo = lo.max(b.slope[k] * x - b.half[k]);
        hi = hi.min(b.slope[k] * x + b.half[k]);
    }
    // Where x is at the top of its set the row bounds meet, and rounding can put hi a unit
    // under lo, or under zero: the result stays in the next set.
    y.min(hi).max(lo.min(hi)).clamp(next.0, next.1)
}
