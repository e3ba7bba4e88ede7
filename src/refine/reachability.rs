//! The O(N) time-optimal pass: controllable sets backwards, then the greedy forward pass
//! (the reachability analysis of TOPP-RA, Pham and Pham 2018).
//!
//! Stage $i$ has the state $x_i = b_i = \dot\sigma_i^2$ and the control $u_i = \ddot\sigma$ on
//! segment $i$, with $x_{i+1} = x_i + 2\Delta_i u_i$. Its constraints are linear in $(u, x)$:
//! $0 \le x \le \bar b_i$ (wheel speeds) and $|a_k u + c_k x| \le A$ for each wheel and
//! commanded direction $k$ (wheel accelerations, $a = q^\prime$, $c = q^{\prime\prime}$). Substituting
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
//! nearly stops ($|q^\prime_k| < 2\Delta|q^{\prime\prime}_k|$, a wheel reversing in a heading transient): there a
//! faster node can force a slower next one, and the optimum may trade the two. The pass
//! stops at the first stage where such a bound decides the choice; the caller solves a window
//! there exactly and resumes the pass after it ([`forward`] from any node).

use super::chain::{Chain, Lean};
use super::problem::Stage;
use crate::error::{Error, Result};

/// Bounds on $y = x_{i+1}$ as functions of $x = x_i$: the next controllable set
/// $[\ell, h]$, and per row $|y - s_k x| \le A h_k$; and the bound on $x$ alone.
struct StageBounds<'a, const R: usize> {
    next: (f64, f64),
    lean: &'a Lean<R>,
    am: f64,
    count: usize,
    x_max: f64,
}

impl<const R: usize> StageBounds<'_, R> {
    fn slope(&self, k: usize) -> f64 {
        self.lean.slope[k]
    }

    fn half(&self, k: usize) -> f64 {
        self.am * self.lean.half[k]
    }

    /// The upper bounds on y at x: the next set's top and every row's (slope, value).
    fn uppers(&self, x: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        std::iter::once((0.0, self.next.1))
            .chain((0..self.count).map(move |k| (self.slope(k), self.slope(k) * x + self.half(k))))
    }
}

fn stage_bounds<'a, const R: usize>(
    stage: &Stage<R>,
    lean: &'a Lean<R>,
    accel: Option<f64>,
    next: (f64, f64),
) -> StageBounds<'a, R> {
    match accel {
        Some(am) => {
            let am = am * stage.accel_scale;
            StageBounds {
                next,
                lean,
                am,
                count: lean.count,
                x_max: stage.b_max.min(am * lean.cap),
            }
        }
        None => StageBounds {
            next,
            lean,
            am: 0.0,
            count: 0,
            x_max: stage.b_max,
        },
    }
}

/// The interval of x in [0, x_max] where every lower bound on y stays below every upper one.
fn feasible_x<const R: usize>(b: &StageBounds<'_, R>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (0.0f64, b.x_max);
    let mut empty = false;
    // Intersects [lo, hi] with {x : coef x <= rhs}. Few cuts tighten anything: the comparison
    // multiplies, and only a tightening cut divides (the plain min/max with a division per
    // cut made the whole solve 17-20 % slower). The rows' pairwise cuts are in x_max.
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
        let (sk, hk) = (b.slope(k), b.half(k));
        // Row k's lower bound under the next set's top, and its upper bound over its bottom.
        cut(sk, h + hk);
        cut(-sk, hk - l);
    }
    let tol = 1e-12 * (1.0 + hi.abs());
    if !empty && lo <= hi + tol {
        Some((lo, hi.max(lo)))
    } else {
        None
    }
}

/// The buffers of a pass, kept by a caller that solves many times (the re-timer) so that a
/// solve allocates nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    /// Squared speeds at the nodes.
    pub x: Vec<f64>,
    /// The controllable sets $[\ell_i, h_i]$: the states from which the end can be reached.
    pub sets: Vec<(f64, f64)>,
    /// A window's feasible start (see the windowed solve).
    pub feasible: Vec<f64>,
    /// Set by a caller that has computed `sets` for the chain of the next solve, which uses
    /// them instead of computing them again (and clears the flag).
    pub sets_ready: bool,
}

/// The controllable sets backwards from the end (`end` fixes $b_N$; otherwise it is free),
/// into `sets`. `Err(i)`: the set of node `i` is empty (`n + 1` when the end speed exceeds
/// the bound there). Rest is always admissible, so only a fixed end speed can empty a set.
pub(crate) fn backward<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    accel: Option<f64>,
    end: Option<f64>,
    sets: &mut Vec<(f64, f64)>,
) -> std::result::Result<(), usize> {
    let n = stages.len() - 1;
    sets.clear();
    sets.resize(n + 1, (0.0, 0.0));
    let last = &stages[n];
    sets[n] = match end {
        Some(b) if b <= last.b_max * (1.0 + 1e-12) => (b, b),
        Some(_) => return Err(n + 1),
        None => (0.0, last.b_max),
    };
    sets_before(stages, leans, accel, sets)
}

/// The controllable sets of every node but the last, whose set `sets[n]` is given (the
/// sets of a longer chain from there on, say): `Err(i)` as in [`backward`].
pub(crate) fn sets_before<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    accel: Option<f64>,
    sets: &mut [(f64, f64)],
) -> std::result::Result<(), usize> {
    for i in (0..stages.len() - 1).rev() {
        let b = stage_bounds(&stages[i], &leans[i], accel, sets[i + 1]);
        sets[i] = feasible_x(&b).ok_or(i)?;
    }
    Ok(())
}

/// Squared speeds at the nodes of the time-optimal law, into `ws.x` (the sets into
/// `ws.sets`); returns the first uncertified stage.
///
/// `start` and `end` fix $b_0$ and $b_N$ when given; otherwise the end is free. `stop` as in
/// [`forward`].
pub(crate) fn solve<const R: usize>(
    chain: Chain<'_, R>,
    stop: bool,
    ws: &mut Workspace,
) -> Result<Option<usize>> {
    let Chain {
        stages,
        leans,
        accel,
        ends: (start, end),
        ..
    } = chain;
    let n = stages.len() - 1;
    let ready = std::mem::take(&mut ws.sets_ready) && ws.sets.len() == n + 1;
    if ready {
        // The caller's sets for this chain.
    } else if let Err(i) = backward(stages, leans, accel, end, &mut ws.sets) {
        // The error gives the fastest end the start can reach: the pass with a free end.
        let mut free = Workspace::default();
        let free_end = Chain {
            ends: (start, None),
            ..chain
        };
        solve(free_end, false, &mut free)?;
        return Err(Error::BoundaryTooFast {
            field: "boundary.end_speed",
            value: end.unwrap_or(0.0).sqrt(),
            largest: free.x[n].max(0.0).sqrt(),
            note: if i > n {
                " (the wheel-speed limit at the end)"
            } else {
                " (the wheels cannot reach it from the start within the acceleration limit)"
            },
        });
    }
    let sets = &ws.sets;
    ws.x.clear();
    ws.x.resize(n + 1, 0.0);
    ws.x[0] = match start {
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
    Ok(forward(stages, leans, accel, sets, &mut ws.x, 0, stop))
}

/// The greedy forward pass from node `from` (whose state `x[from]` is set): each next state
/// the largest the stage allows. With `stop`, it stops at the first stage where a falling
/// bound decides the choice and returns it (the states up to it are set); without, it runs to
/// the end and returns that first stage (a feasible sequence, not certified optimal).
pub(crate) fn forward<const R: usize>(
    stages: &[Stage<R>],
    leans: &[Lean<R>],
    accel: Option<f64>,
    sets: &[(f64, f64)],
    x: &mut [f64],
    from: usize,
    stop: bool,
) -> Option<usize> {
    let mut first = None;
    let n = stages.len() - 1;
    for i in from..n {
        let b = stage_bounds(&stages[i], &leans[i], accel, sets[i + 1]);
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

/// The lowest next state the stage's acceleration rows allow from state `x`: the hardest
/// braking, whatever the controllable sets and the speed bound (a start too fast for them).
pub(crate) fn lowest_next<const R: usize>(
    stage: &Stage<R>,
    lean: &Lean<R>,
    accel: Option<f64>,
    x: f64,
) -> f64 {
    let b = stage_bounds(stage, lean, accel, (0.0, f64::INFINITY));
    (0..b.count)
        .map(|k| b.slope(k) * x - b.half(k))
        .fold(0.0, f64::max)
}

/// `y` clamped into what stage `i` allows after state `x`: between every row's lower and upper
/// bound and within the next controllable set. Makes a solution from another solver (to its
/// tolerances) exactly feasible for the pass's own constraints.
pub(crate) fn clamp_next<const R: usize>(
    stage: &Stage<R>,
    lean: &Lean<R>,
    accel: Option<f64>,
    next: (f64, f64),
    x: f64,
    y: f64,
) -> f64 {
    let b = stage_bounds(stage, lean, accel, next);
    let (mut lo, mut hi) = next;
    for k in 0..b.count {
        lo = lo.max(b.slope(k) * x - b.half(k));
        hi = hi.min(b.slope(k) * x + b.half(k));
    }
    // Where x is at the top of its set the row bounds meet, and rounding can put hi a unit
    // under lo, or under zero: the result stays in the next set.
    y.min(hi).max(lo.min(hi)).clamp(next.0, next.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The lean rows admit exactly the (x, y) that all the stage's rows admit: a point
        /// inside every row by a margin is inside the lean rows and under their cap, and a
        /// point outside some row by a margin is outside a lean row or over the cap. Rows of
        /// a smooth segment are alike (three points of each wheel), so half the cases perturb
        /// one row slightly. (Seen: 3.1 of 6 rows kept on average, 14 of 64 probes inside
        /// and 50 outside per case.)
        #[test]
        fn lean_rows_admit_what_all_rows_admit(
            rows in prop::collection::vec((-3.0f64..3.0, -30.0f64..30.0), 2..12),
            alike in any::<bool>(),
            delta in 1e-3f64..0.1,
            am in 0.1f64..100.0,
            probes in prop::collection::vec((0.0f64..1.0, -1.0f64..1.0), 64),
        ) {
            let mut st: Stage<12> = Stage {
                sigma: 0.0, s: 0.0, b_max: f64::INFINITY, a: [0.0; 12], c: [0.0; 12],
                rows: 0, accel_scale: 1.0,
            };
            for (k, &(a, c)) in rows.iter().enumerate() {
                let (a, c) = if alike && k > 0 { (rows[0].0 * (1.0 + 0.01 * a), rows[0].1 + 0.1 * c) } else { (a, c) };
                st.a[k] = a;
                st.c[k] = c;
                st.rows += 1;
            }
            let lean = Lean::new(&st, delta, true);
            prop_assert!(lean.count <= st.rows);
            // Scale of the region: x up to the cap (or a few units of A where there is none).
            let x_top = (am * lean.cap).min(10.0 * am);
            // Path accelerations up to twice what the most sensitive row allows.
            let lever = (0..st.rows).map(|k| st.a[k].abs()).fold(1e-3, f64::max);
            for &(fx, fy) in &probes {
                let x = fx * x_top;
                let u = fy * 2.0 * am / lever;
                let y = x + 2.0 * delta * u;
                // Slack of every row: A - |a u + c x|, relative to A.
                let slack = (0..st.rows)
                    .map(|k| (am - (st.a[k] * u + st.c[k] * x).abs()) / am)
                    .fold(f64::INFINITY, f64::min);
                let lean_ok = x <= am * lean.cap * (1.0 + 1e-12)
                    && (0..lean.count).all(|k| {
                        (y - lean.slope[k] * x).abs() <= am * lean.half[k] * (1.0 + 1e-9) + 1e-12
                    });
                if slack > 1e-6 {
                    prop_assert!(lean_ok, "inside all rows, outside the lean ones: {x} {y}");
                }
                if slack < -1e-6 {
                    prop_assert!(!lean_ok, "outside a row, inside the lean ones: {x} {y}");
                }
            }
        }
    }
}
