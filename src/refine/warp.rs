//! The minimal warp by a primal-dual interior-point method on the chain of nodes, at O(N)
//! per iteration.
//!
//! # What is minimised
//! With desired node times $t_k$ ($t_0 = 0$) and segment middles $t_{i+1/2}$ (the schedule at
//! the mean of the segment's end positions), the law's node times $\tau_k$, segment durations
//! $h_i = \tau_{i+1} - \tau_i$ and times $\tau_{i+1/2}$ at the segments' middles,
//! $$F = \sum_{k=1}^{N} (\tau_k - t_k)^2 + \sum_{i=0}^{N-1} (d_i - c_i)^2 +
//! \lambda \sum_{i=0}^{N-1} \big(h_i - (t_{i+1} - t_i)\big)^2,$$
//! the squared deviation from the schedule at every node, the pace term and the smoothness
//! term on the warp rate ($\lambda$ = `RefineSettings::smoothness`). The pace term compares
//! the law's pace deviation on each segment, $d_i = \tau_{i+1/2} - (\tau_i + \tau_{i+1})/2$
//! ([`pace`]), with the schedule's, $c_i = t_{i+1/2} - (t_i + t_{i+1})/2$: $d_i - c_i$ is the
//! deviation at the middle less the mean of the deviations at the segment's ends, what the
//! node times cannot see. Without it, under an acceleration limit, a law may keep every node
//! time and leave the schedule in between: the node times fix only the sums
//! $\sqrt{x_i} + \sqrt{x_{i+1}}$ of neighbouring node speeds, and a schedule from rest at a
//! constant speed $v$ is kept at the nodes by a law that alternates between rest and $2v$
//! node by node, which the limits allow at low speeds (and whose nearly flat neighbourhood
//! slows the method below down). With speed limits
//! only the law holds one speed per segment, $d_i = 0$, and the pace term is the constant
//! $\sum c_i^2$, left out.
//!
//! **Speed limits only.** The law holds one speed per segment, at most the segment's bound,
//! so $h_i \ge m_i = \Delta_i/\bar v_i$: a convex QP in $\tau_1, \dots, \tau_N$ whose Hessian
//! $2I + 2\lambda D^TD$ ($D$ the differences) is tridiagonal, as is $G$, the rows
//! $\tau_i - \tau_{i+1} \le -m_i$. Without the smoothness term ($\lambda = 0$) it is an
//! isotonic regression: with $M_k = \sum_{i<k} m_i$, $u_k = \tau_k - M_k$ is nondecreasing
//! from $u_0 = 0$ and closest to $t_k - M_k$ in the sum of squares, whose exact optimum pool
//! adjacent violators gives in one pass, $O(N)$ ([`isotonic_times`]; the bound $u \ge 0$ is
//! the unbounded regression clipped at 0). With smoothness the method below finds the QP's
//! optimum.
//!
//! **With an acceleration limit.** The variables are the squared node speeds $x$, with the
//! constraints of the time-optimal problem (the speed bounds and the acceleration rows,
//! linear in $x$, see `banded`) and $h_i = 2\Delta_i/(\sqrt{x_i} + \sqrt{x_{i+1}})$, a
//! convex function of two neighbours. $F$ is not convex in $x$ (the deviation is a convex
//! function of $h$ composed with convex $h(x)$, convex only where the law is behind the
//! schedule), so the method finds a point that satisfies the first-order (KKT) conditions,
//! to a measured residual: a stationary point, in practice the local minimum next to its
//! start, which the tests compare with independent solves from several starts. Its gradient is
//! $\partial F/\partial x_j = \sum_i \big(W_i\, \partial h_i/\partial x_j + 2(d_i - c_i)\,
//! \partial d_i/\partial x_j\big)$ with
//! $W_i = 2\sum_{k > i} (\tau_k - t_k) + 2\lambda (h_i - (t_{i+1} - t_i))$, and its Newton
//! matrix, convexified, is
//! $$2 J^T S J + 2\lambda J^TJ + \sum_i \big(\max(W_i, 0)\, \nabla^2 h_i +
//! 2\nabla d_i \nabla d_i^T\big) + G^T \operatorname{diag}(\lambda/s)\, G$$
//! (the exact Hessian, with $W_i \nabla^2 h_i + 2(d_i - c_i)\nabla^2 d_i$ in full, where that
//! is positive definite), with $J = \partial h/\partial x$ (bidiagonal) and
//! $S_{ij} = N - \max(i, j)$ (the
//! Gauss-Newton part of the node times, dense). $S^{-1}$ is tridiagonal
//! ($\operatorname{tridiag}(-1, [1, 2, \dots, 2], -1)$), so with $y = 2SJ\Delta x$ the Newton
//! step solves the quasi-definite saddle-point system
//! $$\begin{bmatrix} B & J^T \\ J & -\tfrac12 S^{-1}\end{bmatrix}
//! \begin{bmatrix}\Delta x \\ y\end{bmatrix} = \begin{bmatrix} r \\ 0\end{bmatrix},$$
//! banded with half-bandwidth 2 when $x_i$ and $y_i$ alternate: $O(N)$ per iteration, where a
//! QP on Clarabel per Gauss-Newton round pays for a general sparse factorisation.
//!
//! # Method
//! Primal feasible, Mehrotra's predictor-corrector as in `banded`, with a backtracking line
//! search on the barrier merit $F - \sigma\mu\sum\log s$ (the convexified matrix is positive
//! definite, so the barrier step descends on it). It stops when the complementarity
//! $\lambda^Ts$ and the dual residual $\Vert\nabla F + G^T\lambda\Vert_\infty$ are below their
//! tolerances, relative to the scale of the objective and of its first gradient: for the QP
//! a certified optimum ($F - F^* \le \lambda^T s + r^T(x - x^*)$), for the warp under an
//! acceleration limit a certified stationary point. It needs a strictly feasible start; the
//! caller falls back to the QPs on Clarabel where there is none (a fixed nonzero end speed) or
//! the iterations run out, then linearised first at the method's last iterate (admissible, as
//! every iterate is), and keeps that iterate where it is the closer to the schedule: the QPs'
//! sequence stops where a round no longer improves, which certifies nothing.

// The rows, slacks and duals are parallel arrays indexed by row.
#![allow(clippy::needless_range_loop)]

use super::band::Band;
use super::chain::{leans, Chain};
use super::convex;
use super::problem::{fixed_speeds, speed_scale, Ends, Stage};
use super::results::{SolveStatus, SolverInfo};
use super::settings::TimeOptimalSolver;
use super::windowed;
use crate::error::{Error, Result, Why};
use crate::timing::TimingLaw;
use crate::warning::Warning;

/// Complementarity $\lambda^T s$ at which the method stops, relative to the objective (or to
/// its floor, where the schedule can be kept and the objective falls to zero).
const GAP: f64 = 1e-10;

/// Dual residual at which the method stops, relative to the gradient's largest entry there.
/// Once the active slacks are at rounding level the Newton matrix's weights $\lambda/s$ are
/// huge and the residual stalls well above rounding (as in `banded`), while the objective has
/// long settled. Where the gradient itself vanishes (a schedule the limits
/// allow, the objective's floor) the floor decides instead.
const RESIDUAL: f64 = 1e-7;

/// Iterations after which the method gives up (the caller then uses the QPs). Where the law
/// catches up with a schedule after a start at rest or a hold, the residual falls only
/// linearly (the acceleration rows of the catch-up enter the active set a few at a time) and
/// the method needs hundreds of iterations; each costs O(N), far less than one QP on
/// Clarabel, and the QPs from its last iterate settle no closer.
const MAX_ITERATIONS: usize = 1000;

/// Linear constraints $a\,x_j + b\,x_{j+1} \le h$ on consecutive variables (`b` is 0 for a
/// row on one variable).
#[derive(Debug, Clone, Default)]
pub(crate) struct Rows {
    var: Vec<usize>,
    a: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
}

impl Rows {
    fn push(&mut self, var: usize, (a, b): (f64, f64), h: f64) {
        self.var.push(var);
        self.a.push(a);
        self.b.push(b);
        self.h.push(h);
    }

    fn len(&self) -> usize {
        self.h.len()
    }

    /// Row `r` of $Gx$.
    fn times(&self, r: usize, x: &[f64]) -> f64 {
        let j = self.var[r];
        self.a[r] * x[j]
            + if self.b[r] != 0.0 {
                self.b[r] * x[j + 1]
            } else {
                0.0
            }
    }

    /// Slacks $h - Gx$; false where one is not positive.
    fn slacks(&self, x: &[f64], s: &mut [f64]) -> bool {
        let mut ok = true;
        for r in 0..self.len() {
            s[r] = self.h[r] - self.times(r, x);
            ok &= s[r] > 0.0;
        }
        ok
    }

    /// These rows with, of the rows on one variable, only the tightest bound above and below
    /// each of the `n` variables: the same set, without the duplicates (a fixed node turns
    /// every row of its segment into a bound on its neighbour, several equal where the rows
    /// meet at its speed) whose duals the method cannot split, which stall its residual.
    fn tightest_bounds(self, n: usize) -> Rows {
        let (mut above, mut below) = (vec![None::<(f64, usize)>; n], vec![None::<(f64, usize)>; n]);
        let mut out = Rows::default();
        for r in 0..self.len() {
            let (j, a) = (self.var[r], self.a[r]);
            if self.b[r] != 0.0 || a == 0.0 {
                out.push(j, (a, self.b[r]), self.h[r]);
                continue;
            }
            let bound = self.h[r] / a;
            if a > 0.0 {
                if above[j].is_none_or(|(v, _)| bound < v) {
                    above[j] = Some((bound, r));
                }
            } else if below[j].is_none_or(|(v, _)| bound > v) {
                below[j] = Some((bound, r));
            }
        }
        for (_, r) in above.into_iter().chain(below).flatten() {
            out.push(self.var[r], (self.a[r], 0.0), self.h[r]);
        }
        out
    }

    /// Whether every row holds `x` to rounding (relative to its terms).
    fn hold_within_rounding(&self, x: &[f64]) -> bool {
        (0..self.len()).all(|r| {
            let j = self.var[r];
            let (ax, by) = (
                self.a[r] * x[j],
                if self.b[r] != 0.0 {
                    self.b[r] * x[j + 1]
                } else {
                    0.0
                },
            );
            ax + by - self.h[r] <= 1e-9 * (self.h[r].abs() + ax.abs() + by.abs())
        })
    }

    /// `out += G^T v`.
    fn add_gt(&self, v: &[f64], out: &mut [f64]) {
        for r in 0..self.len() {
            let j = self.var[r];
            out[j] += self.a[r] * v[r];
            if self.b[r] != 0.0 {
                out[j + 1] += self.b[r] * v[r];
            }
        }
    }

    /// `out += |G|^T v` for nonnegative `v` (each variable's sum of the rows' pulls on it).
    fn add_gt_abs(&self, v: &[f64], out: &mut [f64]) {
        for r in 0..self.len() {
            let j = self.var[r];
            out[j] += self.a[r].abs() * v[r];
            if self.b[r] != 0.0 {
                out[j + 1] += self.b[r].abs() * v[r];
            }
        }
    }

    /// `out = -G d` (the slacks' change for a step `d`).
    fn slack_change(&self, d: &[f64], out: &mut [f64]) {
        for r in 0..self.len() {
            out[r] = -self.times(r, d);
        }
    }

    /// $G^T\operatorname{diag}(w)G$, tridiagonal in the variables: `diag`, and `off[j]` for
    /// $(j, j + 1)$.
    fn weighted(&self, w: &[f64], diag: &mut [f64], off: &mut [f64]) {
        diag.iter_mut().for_each(|v| *v = 0.0);
        off.iter_mut().for_each(|v| *v = 0.0);
        for r in 0..self.len() {
            let (j, a, b) = (self.var[r], self.a[r], self.b[r]);
            diag[j] += w[r] * a * a;
            if b != 0.0 {
                diag[j + 1] += w[r] * b * b;
                off[j] += w[r] * a * b;
            }
        }
    }
}

/// A smooth objective on the chain and its Newton systems.
pub(crate) trait Smooth {
    /// Number of variables.
    fn len(&self) -> usize;
    fn value(&self, x: &[f64]) -> f64;
    fn gradient(&self, x: &[f64], g: &mut [f64]);
    /// Factors the Newton matrix at `x`: the objective's convexified Hessian plus the
    /// tridiagonal `diag`, `off` of the constraints. False where it fails.
    fn factor(&mut self, x: &[f64], diag: &[f64], off: &[f64]) -> bool;
    /// Solves the factored Newton system for the right-hand side `r`, in place.
    fn solve(&mut self, r: &mut [f64]);
}

/// How the method ended.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outcome {
    pub iterations: usize,
    /// Whether both tolerances were met.
    pub converged: bool,
    /// The last dual residual measured, relative to its scale (the gradient's and the rows'
    /// pull's largest entry).
    pub residual: f64,
}

/// The primal-dual interior-point method of the module docs on `problem` under `rows`, from
/// the strictly feasible `x` (updated in place), for at most `max_iterations`; `floor` is the
/// smallest objective the complementarity tolerance is relative to. `None` where `x` is not
/// strictly feasible or a Newton matrix cannot be factored.
pub(crate) fn interior_point<P: Smooth>(
    problem: &mut P,
    rows: &Rows,
    x: &mut [f64],
    (floor, max_iterations): (f64, usize),
) -> Option<Outcome> {
    let (n, m) = (problem.len(), rows.len());
    let mut s = vec![0.0; m];
    if !rows.slacks(x, &mut s) {
        return None;
    }
    let mut g = vec![0.0; n];
    problem.gradient(x, &mut g);
    let g_scale = g
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let floor = floor.max(f64::MIN_POSITIVE);
    // The objective at x, kept with it.
    let mut value = problem.value(x);

    // Duals on the central path of mu = |grad| mean(s).
    let mean_s = s.iter().sum::<f64>() / m.max(1) as f64;
    let mu0 = (g_scale * mean_s).max(GAP * value.max(floor));
    let mut lam: Vec<f64> = s.iter().map(|&sv| mu0 / sv).collect();
    let (mut diag, mut off) = (vec![0.0; n], vec![0.0; n]);
    let (mut dx, mut dxa, mut rd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut ds, mut dl, mut dsa, mut dla) =
        (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let (mut w, mut tmp, mut trial_s) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let (mut trial, mut gt) = (vec![0.0; n], vec![0.0; n]);
    let mut last_residual = f64::INFINITY;
    for iteration in 0..max_iterations {
        problem.gradient(x, &mut g);
        rd.copy_from_slice(&g);
        rows.add_gt(&lam, &mut rd);
        let gap: f64 = lam.iter().zip(&s).map(|(l, s)| l * s).sum();
        let residual = rd.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // Relative to the larger of the terms it sums (the gradient and the rows' pull), as
        // Clarabel measures its own: where active rows carry large duals the sum's rounding
        // is theirs.
        gt.iter_mut().for_each(|v| *v = 0.0);
        rows.add_gt_abs(&lam, &mut gt);
        let pull = gt.iter().fold(0.0f64, |a, v| a.max(*v));
        let res_scale = g
            .iter()
            .fold(pull, |a, v| a.max(v.abs()))
            .max(f64::MIN_POSITIVE);
        let res_tol = RESIDUAL * res_scale;
        last_residual = residual / res_scale;
        // Stationary, or at the objective's floor (it is nonnegative: the global minimum).
        let at_floor = value <= GAP * floor;
        if gap <= GAP * value.max(floor) && (residual <= res_tol || at_floor) {
            return Some(Outcome {
                iterations: iteration,
                converged: true,
                residual: last_residual,
            });
        }
        for r in 0..m {
            tmp[r] = lam[r] / s[r];
        }
        rows.weighted(&tmp, &mut diag, &mut off);
        if !problem.factor(x, &diag, &off) {
            return None;
        }
        // Predictor: w = 0.
        for (d, gv) in dxa.iter_mut().zip(&g) {
            *d = -gv;
        }
        problem.solve(&mut dxa);
        rows.slack_change(&dxa, &mut dsa);
        for r in 0..m {
            dla[r] = -lam[r] - lam[r] / s[r] * dsa[r];
        }
        let alpha_a = max_step(&s, &dsa).min(max_step(&lam, &dla)).min(1.0);
        let mu = gap / m.max(1) as f64;
        let mu_a: f64 = (0..m)
            .map(|r| (s[r] + alpha_a * dsa[r]) * (lam[r] + alpha_a * dla[r]))
            .sum::<f64>()
            / m.max(1) as f64;
        // Mehrotra's centring, but no faster fall of the complementarity than of the dual
        // residual (both relative to their tolerances' scales): where the duals of active
        // constraints went to zero with their slacks, the residual could not fall any more.
        let lagging = (residual / g_scale) / (gap / value.max(floor));
        let sigma = (mu_a / mu)
            .clamp(0.0, 1.0)
            .powi(3)
            .max((0.1 * lagging).min(0.5));
        // No lower than a tenth of the complementarity's tolerance: below it the active
        // slacks' weights lambda / s grow past what the band factor resolves, and the dual
        // residual stalls while the complementarity falls for nothing.
        let target = (sigma * mu).max(0.1 * GAP * value.max(floor) / m.max(1) as f64);
        // Corrector, and the pure barrier step where it does not descend on the merit (the
        // barrier function at the target).
        let merit_slope = |dx: &[f64], ds: &mut [f64], s: &[f64]| -> f64 {
            rows.slack_change(dx, ds);
            let mut slope: f64 = g.iter().zip(dx.iter()).map(|(a, b)| a * b).sum();
            for r in 0..m {
                slope -= target * ds[r] / s[r];
            }
            slope
        };
        let mut step = |with_correction: bool, dx: &mut [f64]| {
            for r in 0..m {
                w[r] = target
                    - if with_correction {
                        dsa[r] * dla[r]
                    } else {
                        0.0
                    };
                tmp[r] = w[r] / s[r];
            }
            gt.iter_mut().for_each(|v| *v = 0.0);
            rows.add_gt(&tmp, &mut gt);
            for ((d, gv), v) in dx.iter_mut().zip(&g).zip(&gt) {
                *d = -gv - v;
            }
            problem.solve(dx);
        };
        // With the complementarity within its tolerance, the Newton decrement of the barrier
        // merit (its slope along the pure barrier step, the decrease its quadratic model
        // predicts, Boyd & Vandenberghe 9.5.1) within the same tolerance certifies the
        // stationary point too: where the objective is flat along a smooth mode of the
        // residual (a time shift of a long kept tail), that mode's residual falls only
        // linearly and would cost tens of iterations for no visible change of the law.
        if gap <= GAP * value.max(floor) {
            step(false, &mut dx);
            let decrement = -merit_slope(&dx, &mut ds, &s);
            if decrement <= GAP * value.max(floor) {
                return Some(Outcome {
                    iterations: iteration,
                    converged: true,
                    residual: last_residual,
                });
            }
        }
        step(true, &mut dx);
        let mut slope = merit_slope(&dx, &mut ds, &s);
        if !(slope < 0.0) {
            step(false, &mut dx);
            slope = merit_slope(&dx, &mut ds, &s);
        }
        for r in 0..m {
            dl[r] = w[r] / s[r] - lam[r] - lam[r] / s[r] * ds[r];
        }
        let mut alpha = (0.99 * max_step(&s, &ds).min(max_step(&lam, &dl))).min(1.0);
        let mut accepted = None;
        for _ in 0..40 {
            for j in 0..n {
                trial[j] = x[j] + alpha * dx[j];
            }
            // The slacks are iterates of their own: an active one far below the rounding of
            // h - Gx keeps its value (the primal residual stays at rounding level).
            for r in 0..m {
                trial_s[r] = s[r] + alpha * ds[r];
            }
            if trial_s.iter().all(|&v| v > 0.0) {
                // The merit's change: the objective's, less the target times the change of
                // the slacks' log sum.
                let next = problem.value(&trial);
                let change = next - value - target * log_ratio_sum(&s, &ds, alpha);
                // The merit's rounding (a sum of N terms) is no measured increase, nor is one
                // within the complementarity: near the optimum the objective of a feasible point
                // may rise by up to the gap as the complementarity falls.
                let rounding = 1e-15 * n as f64 * value.abs();
                if change <= 1e-4 * alpha * slope.min(0.0) + rounding + 0.1 * gap {
                    accepted = Some(next);
                    break;
                }
            }
            alpha *= 0.5;
        }
        let Some(next) = accepted else {
            // No progress along the Newton direction: the merit is flat to rounding.
            return Some(Outcome {
                iterations: iteration + 1,
                converged: false,
                residual: last_residual,
            });
        };
        value = next;
        x.copy_from_slice(&trial);
        s.copy_from_slice(&trial_s);
        for r in 0..m {
            lam[r] = (lam[r] + alpha * dl[r]).max(1e-300);
        }
    }
    Some(Outcome {
        iterations: max_iterations,
        converged: false,
        residual: last_residual,
    })
}

/// $\sum_r \ln(1 + \alpha\, ds_r / s_r)$, the change of the slacks' log sum for a step: by
/// products of eight factors (a logarithm costs many products), each factor
/// positive within the fraction to the boundary; a product outside the normal range takes
/// its factors one by one.
fn log_ratio_sum(s: &[f64], ds: &[f64], alpha: f64) -> f64 {
    let mut sum = 0.0;
    for (sc, dc) in s.chunks(8).zip(ds.chunks(8)) {
        let product: f64 = sc
            .iter()
            .zip(dc)
            .map(|(s, d)| 1.0 + alpha * d / s)
            .product();
        sum += if product.is_normal() && product > 0.0 {
            product.ln()
        } else {
            sc.iter()
                .zip(dc)
                .map(|(s, d)| (1.0 + alpha * d / s).ln())
                .sum()
        };
    }
    sum
}

/// The largest step in $[0, \infty)$ that keeps `v + alpha dv` nonnegative.
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    v.iter()
        .zip(dv)
        .filter(|(_, &d)| d < 0.0)
        .map(|(&v, &d)| -v / d)
        .fold(f64::INFINITY, f64::min)
}

/// The minimal-warp objective of node times `tau` against `desired`, with the smoothness
/// term on the segment durations.
pub(crate) fn warp_objective(tau: &[f64], desired: &[f64], smoothness: f64) -> f64 {
    let mut f = 0.0;
    for k in 1..tau.len() {
        let e = tau[k] - desired[k];
        let rate = (tau[k] - tau[k - 1]) - (desired[k] - desired[k - 1]);
        f += e * e + smoothness * rate * rate;
    }
    f
}

/// A schedule on the chain: its times at the nodes and at the middle of each segment, and the
/// weight of the smoothness term.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Desired<'a> {
    /// $t_k$ at the nodes, from $t_0 = 0$.
    pub times: &'a [f64],
    /// $t_{i+1/2}$, the schedule at the mean of segment `i`'s end positions.
    pub middles: &'a [f64],
    /// $\lambda$, the smoothness term's weight.
    pub smoothness: f64,
}

impl Desired<'_> {
    /// The schedule's own pace deviation on segment `i`: its time to the middle less half its
    /// time over the segment, $t_{i+1/2} - (t_i + t_{i+1})/2$ (zero at a constant speed).
    pub(crate) fn schedule_pace(&self, i: usize) -> f64 {
        self.middles[i] - 0.5 * (self.times[i] + self.times[i + 1])
    }
}

/// The minimal-warp objective of the law with squared node speeds `b` on `sigma` against
/// `desired`: the node times' term of [`warp_objective`] and the pace term, the law's pace
/// deviation ([`pace`]) less the schedule's on every segment, squared.
pub(crate) fn law_objective(b: &[f64], sigma: &[f64], desired: Desired<'_>) -> f64 {
    let Desired {
        times: t,
        smoothness,
        ..
    } = desired;
    let (mut f, mut tau) = (0.0, 0.0);
    for i in 0..b.len() - 1 {
        let delta = sigma[i + 1] - sigma[i];
        let h = segment_time(b[i], b[i + 1], delta);
        tau += h;
        let rate = h - (t[i + 1] - t[i]);
        let pace_deviation = middle_time(b[i], b[i + 1], delta) - 0.5 * h;
        f += (tau - t[i + 1]).powi(2)
            + smoothness * rate * rate
            + (pace_deviation - desired.schedule_pace(i)).powi(2);
    }
    f
}

/// Duration of a segment of length `delta` at constant path acceleration between squared
/// speeds `x` and `y`.
fn segment_time(x: f64, y: f64, delta: f64) -> f64 {
    2.0 * delta / (x.max(0.0).sqrt() + y.max(0.0).sqrt())
}

/// Time to the middle of that segment: the squared speed is linear in the distance under a
/// constant acceleration, so it is $(x + y)/2$ there.
fn middle_time(x: f64, y: f64, delta: f64) -> f64 {
    delta / (x.max(0.0).sqrt() + (0.5 * (x + y)).max(0.0).sqrt())
}

/// Fraction of a law's own squared pace deviations within which its pace term counts as the
/// schedule's pace kept (see `minimal_warp_speeds`): the paces within half of the law's own
/// in the root mean square. An admissible law sampled at its nodes and interpolated keeps
/// well within it (most of the difference is on the first segment from rest, which an
/// interpolation of the samples does not follow); a law that alternates to keep node times
/// has a pace term of the order of its own, its schedule's pace being near zero.
const PACE_KEPT: f64 = 0.25;

/// Whether the law with squared node speeds `b` keeps the pace of `desired`: its pace term
/// $\sum_i (d_i - c_i)^2$ within [`PACE_KEPT`] of $\sum_i d_i^2$ (or zero).
fn keeps_pace(b: &[f64], sigma: &[f64], desired: Desired<'_>) -> bool {
    let (mut term, mut own) = (0.0, 0.0);
    for i in 0..b.len() - 1 {
        let delta = sigma[i + 1] - sigma[i];
        let d = middle_time(b[i], b[i + 1], delta) - 0.5 * segment_time(b[i], b[i + 1], delta);
        term += (d - desired.schedule_pace(i)).powi(2);
        own += d * d;
    }
    term <= PACE_KEPT * own
}

/// The desired law's times at `positions` (path arc lengths, or travelled distances for a
/// shared warp's parameter) and at the mean of each two consecutive ones, less `start`, into
/// `times` and `middles`: never earlier than the node before, should the positions step back
/// by rounding, and each middle within its segment's times. `field` names the law in the error
/// where a time is not finite.
pub(crate) fn schedule_times(
    law: &dyn TimingLaw,
    positions: impl Iterator<Item = f64>,
    start: f64,
    (times, middles): (&mut Vec<f64>, &mut Vec<f64>),
    field: &'static str,
) -> Result<()> {
    times.clear();
    middles.clear();
    let mut last: Option<f64> = None;
    for at in positions {
        let t = law.time_at(at) - start;
        if let Some(prev) = last {
            middles.push(law.time_at(0.5 * (prev + at)) - start);
        }
        times.push(times.last().map_or(t, |&before: &f64| t.max(before)));
        last = Some(at);
    }
    for (i, m) in middles.iter_mut().enumerate() {
        *m = m.clamp(times[i], times[i + 1]);
    }
    if times.iter().chain(middles.iter()).any(|t| !t.is_finite()) {
        return Err(Error::NotFinite {
            field,
            value: f64::NAN,
        });
    }
    Ok(())
}

/// The speed-only minimal warp in the node times $\tau_1..\tau_N$ ($\tau_0 = 0$).
struct TimesProblem<'a> {
    desired: &'a [f64],
    smoothness: f64,
    band: Band,
}

impl TimesProblem<'_> {
    fn full(&self, x: &[f64]) -> Vec<f64> {
        std::iter::once(0.0).chain(x.iter().copied()).collect()
    }
}

impl Smooth for TimesProblem<'_> {
    fn len(&self) -> usize {
        self.desired.len() - 1
    }

    fn value(&self, x: &[f64]) -> f64 {
        warp_objective(&self.full(x), self.desired, self.smoothness)
    }

    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        let t = self.desired;
        let n = x.len();
        let tau = |k: usize| if k == 0 { 0.0 } else { x[k - 1] };
        for (j, gj) in g.iter_mut().enumerate() {
            let k = j + 1;
            *gj = 2.0 * (tau(k) - t[k]);
            let before = (tau(k) - tau(k - 1)) - (t[k] - t[k - 1]);
            *gj += 2.0 * self.smoothness * before;
            if k < n {
                let after = (tau(k + 1) - tau(k)) - (t[k + 1] - t[k]);
                *gj -= 2.0 * self.smoothness * after;
            }
        }
    }

    fn factor(&mut self, _x: &[f64], diag: &[f64], off: &[f64]) -> bool {
        let n = self.len();
        let lam = self.smoothness;
        self.band.clear();
        for j in 0..n {
            // 2 (1 + lambda deg) on the diagonal, -2 lambda between neighbours.
            let deg = 1.0 + if j + 1 < n { 1.0 } else { 0.0 };
            self.band.add(j, j, 2.0 + 2.0 * lam * deg + diag[j]);
            if j + 1 < n {
                self.band.add(j + 1, j, -2.0 * lam + off[j]);
            }
        }
        self.band.factor() == Some(n)
    }

    fn solve(&mut self, r: &mut [f64]) {
        self.band.solve(r);
    }
}

/// The speed-only minimal warp without smoothness, exactly: node times $\tau_0 = 0, \dots,
/// \tau_N$ minimising $\sum_k (\tau_k - t_k)^2$ (`desired` the $t_k$) with segment `i` lasting
/// at least `min_dt[i]`, by pool adjacent violators on $u_k = \tau_k - M_k$ (module docs).
/// Each block of pooled nodes keeps the sum of its targets and its count, so that a block's
/// level is one division, not a running mean.
pub(crate) fn isotonic_times(desired: &[f64], min_dt: &[f64]) -> Vec<f64> {
    let n = min_dt.len();
    // Blocks of consecutive nodes 1..=n: (sum of u targets, count), levels nondecreasing.
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(n);
    let mut least = 0.0;
    for k in 1..=n {
        least += min_dt[k - 1];
        let mut block = (desired[k] - least, 1usize);
        // Pool while the block before sits above this one: a.sum/a.n > b.sum/b.n.
        while let Some(&(sum, count)) = blocks.last() {
            if sum * block.1 as f64 <= block.0 * count as f64 {
                break;
            }
            blocks.pop();
            block = (block.0 + sum, block.1 + count);
        }
        blocks.push(block);
    }
    let mut tau = Vec::with_capacity(n + 1);
    tau.push(0.0);
    let mut least = 0.0;
    let mut k = 0;
    for (sum, count) in blocks {
        let level = (sum / count as f64).max(0.0);
        for _ in 0..count {
            least += min_dt[k];
            k += 1;
            // Never shorter than the least duration, whatever the rounding of the level.
            let prev = tau[k - 1];
            tau.push((level + least).max(prev + min_dt[k - 1]));
        }
    }
    tau
}

/// Node times of the speed-only minimal warp (`desired` node times, `min_dt[i]` the least
/// duration of segment `i`), or `None` where the method does not converge: exact by
/// [`isotonic_times`] without smoothness, by the interior point with it.
pub(crate) fn minimal_warp_times(
    desired: &[f64],
    min_dt: &[f64],
    smoothness: f64,
) -> Option<(Vec<f64>, SolverInfo)> {
    if smoothness == 0.0 {
        let clock = std::time::Instant::now();
        let tau = isotonic_times(desired, min_dt);
        return Some((
            tau,
            SolverInfo {
                status: SolveStatus::Solved,
                iterations: 0,
                seconds: clock.elapsed().as_secs_f64(),
            },
        ));
    }
    interior_point_times(desired, min_dt, smoothness)
}

/// [`minimal_warp_times`] by the interior point (any smoothness).
fn interior_point_times(
    desired: &[f64],
    min_dt: &[f64],
    smoothness: f64,
) -> Option<(Vec<f64>, SolverInfo)> {
    let clock = std::time::Instant::now();
    let n = min_dt.len();
    let mut rows = Rows::default();
    for (i, &m) in min_dt.iter().enumerate() {
        // tau_i - tau_{i+1} <= -m_i, the variable of tau_k being k - 1.
        match i {
            0 => rows.push(0, (-1.0, 0.0), -m),
            _ => rows.push(i - 1, (1.0, -1.0), -m),
        }
    }
    // A strictly feasible start: each segment at the slower of its desired duration and
    // 1 % over its least.
    let mut x = Vec::with_capacity(n);
    let mut tau = 0.0;
    let duration = desired[n].abs().max(min_dt.iter().sum::<f64>());
    for (i, &m) in min_dt.iter().enumerate() {
        let d = desired[i + 1] - desired[i];
        tau += d.max(1.01 * m).max(m + 1e-9 * duration / n as f64);
        x.push(tau);
    }
    let mut problem = TimesProblem {
        desired,
        smoothness,
        band: Band::zeros(n, 1),
    };
    let floor = 1e-8 * (n as f64 + 1.0) * duration * duration;
    let outcome = interior_point(&mut problem, &rows, &mut x, (floor, MAX_ITERATIONS))?;
    if !outcome.converged {
        return None;
    }
    let mut tau = problem.full(&x);
    // Interior points meet the constraints strictly; rounding in the last step may not.
    for i in 0..n {
        tau[i + 1] = tau[i + 1].max(tau[i] + min_dt[i]);
    }
    Some((
        tau,
        SolverInfo {
            status: SolveStatus::Solved,
            iterations: outcome.iterations as u32,
            seconds: clock.elapsed().as_secs_f64(),
        },
    ))
}

/// The minimal warp under an acceleration limit in the scaled squared speeds of the free
/// nodes.
struct SpeedsProblem<'a> {
    /// Node values (squared speeds) with the fixed ones in place; the free ones are written
    /// from the variables.
    nodes: Vec<f64>,
    /// The node of each variable, and the variable of each node.
    free: Vec<usize>,
    var: Vec<Option<usize>>,
    sigma: &'a [f64],
    desired: Desired<'a>,
    scale: f64,
    band: Band,
    /// Position of each variable and of each segment's auxiliary in the band system.
    at_var: Vec<usize>,
    at_seg: Vec<usize>,
    rhs: Vec<f64>,
}

/// A function of a segment's squared end speeds $x, y$ and its first and second derivatives,
/// $(f, f_x, f_y, f_{xx}, f_{xy}, f_{yy})$.
type Derivatives = (f64, f64, f64, f64, f64, f64);

/// A segment's duration and its derivatives in the squared speeds at its ends:
/// $(h, h_x, h_y, h_{xx}, h_{xy}, h_{yy})$.
fn segment(x: f64, y: f64, delta: f64) -> Derivatives {
    let (p, q) = (x.max(0.0).sqrt(), y.max(0.0).sqrt());
    let s = p + q;
    let h = 2.0 * delta / s;
    let s2 = s * s;
    let s3 = s2 * s;
    let hx = if p > 0.0 { -delta / (p * s2) } else { 0.0 };
    let hy = if q > 0.0 { -delta / (q * s2) } else { 0.0 };
    let hxx = if p > 0.0 {
        delta / (s3 * p * p) + delta / (2.0 * s2 * p * p * p)
    } else {
        0.0
    };
    let hyy = if q > 0.0 {
        delta / (s3 * q * q) + delta / (2.0 * s2 * q * q * q)
    } else {
        0.0
    };
    let hxy = if p > 0.0 && q > 0.0 {
        delta / (s3 * p * q)
    } else {
        0.0
    };
    (h, hx, hy, hxx, hxy, hyy)
}

/// A segment's pace deviation and its derivatives in the squared speeds at its ends,
/// $(d, d_x, d_y, d_{xx}, d_{xy}, d_{yy})$: the law's time over the segment's first half,
/// $\Delta/(\sqrt{x} + \sqrt{(x + y)/2})$ (the squared speed is linear in the distance under
/// a constant acceleration, so it is $(x + y)/2$ at the middle), less half the segment's
/// duration, $\Delta/(\sqrt x + \sqrt y)$. It is zero at a constant speed, of the order of
/// $\Delta\,(\sqrt y - \sqrt x)^2/(\sqrt x + \sqrt y)^3$ otherwise. The derivatives in a
/// variable at zero are zero, as in [`segment`] (a node at rest is fixed, never a variable).
pub(crate) fn pace(x: f64, y: f64, delta: f64) -> Derivatives {
    pace_of(x, y, delta, segment(x, y, delta))
}

/// [`pace`] given the segment's [`segment`] (which it subtracts half of).
fn pace_of(x: f64, y: f64, delta: f64, (h, hx, hy, hxx, hxy, hyy): Derivatives) -> Derivatives {
    let (u, w) = (x.max(0.0).sqrt(), (0.5 * (x + y)).max(0.0).sqrt());
    let s = u + w;
    let q = delta / s;
    // The half sum's derivatives: s = u + w with u' = 1/(2u), w' = 1/(4w) in either end.
    let inv = |v: f64, c: f64| if v > 0.0 { c / v } else { 0.0 };
    let (wx, wxx) = (inv(w, 0.25), inv(w * w * w, -1.0 / 16.0));
    let (sx, sy) = (inv(u, 0.5) + wx, wx);
    let (sxx, sxy, syy) = (inv(u * u * u, -0.25) + wxx, wxx, wxx);
    let s2 = s * s;
    let s3 = s2 * s;
    let second = |a: f64, b: f64, ab: f64| delta * (2.0 * a * b / s3 - ab / s2);
    (
        q - 0.5 * h,
        -delta * sx / s2 - 0.5 * hx,
        -delta * sy / s2 - 0.5 * hy,
        second(sx, sx, sxx) - 0.5 * hxx,
        second(sx, sy, sxy) - 0.5 * hxy,
        second(sy, sy, syy) - 0.5 * hyy,
    )
}

impl<'a> SpeedsProblem<'a> {
    /// The problem on `sigma` with the `fixed` node speeds (the others are its variables,
    /// scaled by `scale`), towards the `desired` node times: the saddle-point system's layout,
    /// $x_i$ then $y_i$ node by node (half-bandwidth 2).
    fn new(fixed: &[Option<f64>], sigma: &'a [f64], desired: Desired<'a>, scale: f64) -> Self {
        let n = fixed.len() - 1;
        let free: Vec<usize> = (0..=n).filter(|&i| fixed[i].is_none()).collect();
        let mut var = vec![None; n + 1];
        for (j, &i) in free.iter().enumerate() {
            var[i] = Some(j);
        }
        let (mut at_var, mut at_seg) = (Vec::with_capacity(free.len()), Vec::with_capacity(n));
        let mut p = 0;
        for i in 0..=n {
            if var[i].is_some() {
                at_var.push(p);
                p += 1;
            }
            if i < n {
                at_seg.push(p);
                p += 1;
            }
        }
        SpeedsProblem {
            nodes: fixed.iter().map(|f| f.unwrap_or(0.0)).collect(),
            free,
            var,
            sigma,
            desired,
            scale,
            band: Band::zeros(p, 2),
            at_var,
            at_seg,
            rhs: vec![0.0; p],
        }
    }
}

impl SpeedsProblem<'_> {
    /// The squared node speeds of the variables `x`.
    fn nodes_of(&self, x: &[f64]) -> Vec<f64> {
        let mut nodes = self.nodes.clone();
        for (j, &node) in self.free.iter().enumerate() {
            nodes[node] = x[j] * self.scale;
        }
        nodes
    }

    /// Node times of the squared node speeds `nodes`.
    fn times(&self, nodes: &[f64]) -> Vec<f64> {
        node_times(nodes, self.sigma)
    }

    /// The weights $W_i = \partial F / \partial h_i$ at the node times `tau`.
    fn weights(&self, tau: &[f64]) -> Vec<f64> {
        let n = tau.len() - 1;
        let t = self.desired.times;
        let mut w = vec![0.0; n];
        let mut suffix = 0.0;
        for i in (0..n).rev() {
            suffix += tau[i + 1] - t[i + 1];
            let rate = (tau[i + 1] - tau[i]) - (t[i + 1] - t[i]);
            w[i] = 2.0 * suffix + 2.0 * self.desired.smoothness * rate;
        }
        w
    }
}

impl Smooth for SpeedsProblem<'_> {
    fn len(&self) -> usize {
        self.free.len()
    }

    fn value(&self, x: &[f64]) -> f64 {
        law_objective(&self.nodes_of(x), self.sigma, self.desired)
    }

    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        let nodes = self.nodes_of(x);
        let w = self.weights(&self.times(&nodes));
        g.iter_mut().for_each(|v| *v = 0.0);
        for (i, &wi) in w.iter().enumerate() {
            let d = self.sigma[i + 1] - self.sigma[i];
            let seg = segment(nodes[i], nodes[i + 1], d);
            let (_, hx, hy, ..) = seg;
            let (p, px, py, ..) = pace_of(nodes[i], nodes[i + 1], d, seg);
            let p = p - self.desired.schedule_pace(i);
            if let Some(j) = self.var[i] {
                g[j] += (wi * hx + 2.0 * p * px) * self.scale;
            }
            if let Some(j) = self.var[i + 1] {
                g[j] += (wi * hy + 2.0 * p * py) * self.scale;
            }
        }
    }

    fn factor(&mut self, x: &[f64], diag: &[f64], off: &[f64]) -> bool {
        // The exact Hessian where it is positive definite (the curvature of the segments
        // ahead of the schedule, W < 0, taken in full), else its convexification.
        let nodes = self.nodes_of(x);
        let w = self.weights(&self.times(&nodes));
        self.assemble(&nodes, &w, true, diag, off) || self.assemble(&nodes, &w, false, diag, off)
    }

    fn solve(&mut self, r: &mut [f64]) {
        self.rhs.iter_mut().for_each(|v| *v = 0.0);
        for (j, &p) in self.at_var.iter().enumerate() {
            self.rhs[p] = r[j];
        }
        self.band.solve(&mut self.rhs);
        for (j, &p) in self.at_var.iter().enumerate() {
            r[j] = self.rhs[p];
        }
    }
}

impl SpeedsProblem<'_> {
    /// Writes and factors the saddle-point system at `nodes` with the weights `w` (in full
    /// with `exact`, else their positive parts); whether its primal part is positive
    /// definite.
    fn assemble(
        &mut self,
        nodes: &[f64],
        w: &[f64],
        exact: bool,
        diag: &[f64],
        off: &[f64],
    ) -> bool {
        let n = nodes.len() - 1;
        let (scale, lam) = (self.scale, self.desired.smoothness);
        self.band.clear();
        for (j, &node) in self.free.iter().enumerate() {
            let p = self.at_var[j];
            self.band.add(p, p, diag[j]);
            if j + 1 < self.free.len() && self.free[j + 1] == node + 1 {
                self.band.add(self.at_var[j + 1], p, off[j]);
            }
        }
        for i in 0..n {
            let d = self.sigma[i + 1] - self.sigma[i];
            let seg = segment(nodes[i], nodes[i + 1], d);
            let (_, hx, hy, hxx, hxy, hyy) = seg;
            let (hx, hy) = (hx * scale, hy * scale);
            let c = if exact { w[i] } else { w[i].max(0.0) } * scale * scale;
            // The pace term d^2: its Gauss-Newton part 2 grad d grad d^T, and 2 d hess d in
            // the exact matrix.
            let (p, px, py, pxx, pxy, pyy) = pace_of(nodes[i], nodes[i + 1], d, seg);
            let p = p - self.desired.schedule_pace(i);
            let (px, py) = (px * scale, py * scale);
            let cp = if exact { 2.0 * p } else { 0.0 } * scale * scale;
            let (vx, vy) = (self.var[i], self.var[i + 1]);
            if let Some(a) = vx {
                let pa = self.at_var[a];
                self.band.add(
                    pa,
                    pa,
                    2.0 * lam * hx * hx + c * hxx + 2.0 * px * px + cp * pxx,
                );
                self.band.add(self.at_seg[i], pa, hx);
            }
            if let Some(b) = vy {
                let pb = self.at_var[b];
                self.band.add(
                    pb,
                    pb,
                    2.0 * lam * hy * hy + c * hyy + 2.0 * py * py + cp * pyy,
                );
                self.band.add(self.at_seg[i], pb, hy);
            }
            if let (Some(a), Some(b)) = (vx, vy) {
                self.band.add(
                    self.at_var[b],
                    self.at_var[a],
                    2.0 * lam * hx * hy + c * hxy + 2.0 * px * py + cp * pxy,
                );
            }
            // -S^{-1} / 2: tridiag(-1, [1, 2, .., 2], -1) / 2 with the sign.
            let p = self.at_seg[i];
            self.band.add(p, p, if i == 0 { -0.5 } else { -1.0 });
            if i > 0 {
                self.band.add(p, self.at_seg[i - 1], 0.5);
            }
        }
        self.band.factor() == Some(self.free.len())
    }
}

/// The squared node speeds of the law that keeps the `desired` node times exactly (constant
/// path acceleration between nodes, from the fixed start speed: $\sqrt{x_{i+1}} =
/// 2\Delta_i/h_i - \sqrt{x_i}$), where there is one: the schedule starts now, every segment
/// takes time, no speed falls below zero and the fixed speeds are met, to rounding.
fn schedule_law(fixed: &[Option<f64>], sigma: &[f64], desired: &[f64]) -> Option<Vec<f64>> {
    let n = sigma.len() - 1;
    let duration = desired[n] - desired[0];
    if desired[0].abs() > 1e-12 * duration.abs() {
        return None;
    }
    let mut v = fixed[0]?.max(0.0).sqrt();
    let mut roots = Vec::with_capacity(n + 1);
    roots.push(v);
    for i in 0..n {
        let h = desired[i + 1] - desired[i];
        if !(h > 0.0) {
            return None;
        }
        v = 2.0 * (sigma[i + 1] - sigma[i]) / h - v;
        roots.push(v);
    }
    let tol = 1e-9 * roots.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let mut b = Vec::with_capacity(n + 1);
    for (i, &r) in roots.iter().enumerate() {
        if r < -tol {
            return None;
        }
        match fixed[i] {
            Some(f) if (r.max(0.0) - f.max(0.0).sqrt()).abs() > tol => return None,
            Some(f) => b.push(f),
            None => b.push(r.max(0.0) * r.max(0.0)),
        }
    }
    Some(b)
}

/// The squared speeds `theta * fastest` with the factor `theta` in (0, 1] whose law is closest
/// to the `desired` node times (a golden-section search on the objective in $\ln\theta$; the
/// law's duration scales as $\theta^{-1/2}$). With the ends at rest every such law is
/// admissible (the rows are homogeneous in the squared speeds): a floor under what the
/// Gauss-Newton QPs return.
pub(crate) fn best_slowing(
    fastest: &[f64],
    sigma: &[f64],
    desired: Desired<'_>,
) -> (Vec<f64>, f64) {
    let law = |theta: f64| -> Vec<f64> { fastest.iter().map(|b| theta * b).collect() };
    let f = |theta: f64| law_objective(&law(theta), sigma, desired);
    // The duration scales as 1 / sqrt(theta): search in u = ln theta over theta in
    // [1e-12, 1].
    let (mut lo, mut hi) = (-12.0f64 * std::f64::consts::LN_10, 0.0f64);
    let golden = 0.5 * (5.0f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - golden * (hi - lo), lo + golden * (hi - lo));
    let (mut fa, mut fb) = (f(a.exp()), f(b.exp()));
    for _ in 0..60 {
        if fa <= fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - golden * (hi - lo);
            fa = f(a.exp());
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + golden * (hi - lo);
            fb = f(b.exp());
        }
    }
    let best = if f(1.0) <= fa.min(fb) {
        1.0
    } else {
        (0.5 * (lo + hi)).exp()
    };
    (law(best), best)
}

/// Squared node speeds of the minimal warp on `chain` (an acceleration limit among its
/// settings) towards the `desired` schedule, from its admissible `fastest` law (the
/// time-optimal one): the interior point started from the law that catches up with the
/// schedule ([`catch_up_law`], where the fastest law is behind it) or the desired speeds
/// clipped to `fastest`, or, where a fixed nonzero end speed leaves that start outside a row,
/// from the fastest law under limits lowered by 1e-3 (strictly inside every row); the
/// Gauss-Newton QPs on Clarabel where it has no start or does not converge (from the desired
/// speeds and from its last iterate then, which is the law where it is closer to the
/// schedule than theirs: `almost_solved` with [`Warning::WarpNotConverged`]), never farther
/// from the schedule than the best uniformly slowed `fastest` (admissible with the ends at
/// rest, and then given `almost_solved` with [`Warning::WarpSlowedFastest`]). The offline refiner and the online
/// re-timer both solve their warps here.
pub(crate) fn minimal_warp_law<const R: usize>(
    chain: Chain<'_, R>,
    desired: Desired<'_>,
    fastest: &[f64],
    notes: &mut Vec<Warning>,
) -> Result<(Vec<f64>, SolverInfo)> {
    minimal_warp_law_within(chain, desired, fastest, notes, MAX_ITERATIONS)
}

/// [`minimal_warp_law`] with the interior point stopped after `max_iterations`.
fn minimal_warp_law_within<const R: usize>(
    chain: Chain<'_, R>,
    desired: Desired<'_>,
    fastest: &[f64],
    notes: &mut Vec<Warning>,
    max_iterations: usize,
) -> Result<(Vec<f64>, SolverInfo)> {
    let Chain {
        stages,
        sigma,
        ends,
        ..
    } = chain;
    let Some(accel) = chain.accel else {
        return Err(Error::Unsupported {
            field: "limits.wheel_accel",
            why: Why::RetimeWithoutAccel,
        });
    };
    let n = sigma.len() - 1;
    let initial = desired_speeds(sigma, desired.times, fastest);
    let moving = |b: Option<f64>| b.is_some_and(|v| v > 0.0);
    let inner = if moving(ends.0) || moving(ends.1) {
        const LOWERED: f64 = 1e-3;
        let lowered: Vec<Stage<R>> = stages
            .iter()
            .enumerate()
            .map(|(i, st)| Stage {
                b_max: if (i == 0 && moving(ends.0)) || (i == n && moving(ends.1)) {
                    st.b_max
                } else {
                    st.b_max * (1.0 - LOWERED)
                },
                ..*st
            })
            .collect();
        let lowered_chain = Chain {
            stages: &lowered,
            accel: Some(accel * (1.0 - LOWERED)),
            ..chain
        };
        windowed::time_optimal(lowered_chain, TimeOptimalSolver::Reachability)
            .ok()
            .map(|found| found.0)
    } else {
        None
    };
    let catch_up = catch_up_law(chain, desired.times, fastest, &initial);
    let interior = minimal_warp_speeds(
        (stages, sigma, accel, ends),
        desired,
        (
            catch_up.as_deref().unwrap_or(&initial),
            fastest,
            inner.as_deref(),
        ),
        max_iterations,
    );
    let unsettled = match interior {
        Some(found) if found.info.status == SolveStatus::Solved => {
            return Ok((found.b, found.info));
        }
        other => other,
    };
    let problem = convex::WarpProblem {
        stages,
        sigma,
        accel,
        ends,
        desired,
    };
    // The QPs linearise first at the desired speeds and, where the interior point stopped
    // short, also at its last iterate (admissible, and closer the farther it got; from an
    // early iterate the sequence may settle far from the answer): the closer of the two.
    let objective = |b: &[f64]| law_objective(b, sigma, desired);
    let mut qp_notes = Vec::new();
    let (mut b, mut info) =
        convex::minimal_warp_accel(problem, (&initial, fastest), &mut qp_notes)?;
    if let Some(found) = &unsettled {
        let mut notes_there = Vec::new();
        if let Ok((there, info_there)) =
            convex::minimal_warp_accel(problem, (&found.b, fastest), &mut notes_there)
        {
            let iterations = info.iterations + info_there.iterations;
            if objective(&there) < objective(&b) {
                (b, info, qp_notes) = (there, info_there, notes_there);
            }
            info.iterations = iterations;
        }
    }
    // Nothing the QPs settle on is certified: where the interior point's iterate is closer to
    // the schedule, it is the law, with the residual it reached.
    if let Some(found) = unsettled.filter(|found| objective(&found.b) < objective(&b)) {
        notes.push(Warning::WarpNotConverged {
            iterations: found.info.iterations,
            residual: found.residual,
        });
        let info = SolverInfo {
            iterations: found.info.iterations + info.iterations,
            seconds: found.info.seconds + info.seconds,
            ..found.info
        };
        return Ok((found.b, info));
    }
    notes.extend(qp_notes);
    // Where the QPs stall far from the answer (a schedule much slower than the limits
    // allow), the best uniformly slowed fastest law is the answer given.
    let at_rest = |b: Option<f64>| b.is_none_or(|v| v == 0.0);
    let (slowed, factor) = best_slowing(fastest, sigma, desired);
    if at_rest(ends.0) && at_rest(ends.1) && objective(&slowed) < objective(&b) {
        info.status = SolveStatus::AlmostSolved;
        notes.push(Warning::WarpSlowedFastest { factor });
        return Ok((slowed, info));
    }
    Ok((b, info))
}

/// Where the fastest law is behind the `desired` node times after the start (a law from
/// rest, or a robot held), the law that catches up as fast as it can and then runs at the
/// desired speeds: the time-optimal law under the fastest law's speeds up to the first node
/// it reaches no later than the schedule and the `initial` (desired) squared speeds from
/// there. The minimal warp is near it where the schedule is feasible once caught up, so the
/// interior point starts there. `None` where the fastest law is not behind at the first
/// node after the start, never catches up, or the pass fails.
fn catch_up_law<const R: usize>(
    chain: Chain<'_, R>,
    desired: &[f64],
    fastest: &[f64],
    initial: &[f64],
) -> Option<Vec<f64>> {
    let tau = node_times(fastest, chain.sigma);
    let caught = (1..tau.len()).find(|&k| tau[k] <= desired[k])?;
    if caught == 1 {
        return None;
    }
    let capped: Vec<Stage<R>> = chain
        .stages
        .iter()
        .enumerate()
        .map(|(i, st)| Stage {
            b_max: st
                .b_max
                .min(if i < caught { fastest[i] } else { initial[i] }),
            ..*st
        })
        .collect();
    let capped_chain = Chain {
        stages: &capped,
        ..chain
    };
    windowed::time_optimal(capped_chain, TimeOptimalSolver::Reachability)
        .ok()
        .map(|found| found.0)
}

/// The desired squared speed of each node (the mean of its segments' speeds under the
/// `desired` node times), clipped to the `fastest` law, which bounds every admissible one when
/// the pass is exact. A segment the schedule crosses in no time has no desired speed: the
/// fastest law's there.
pub(crate) fn desired_speeds(sigma: &[f64], desired: &[f64], fastest: &[f64]) -> Vec<f64> {
    let n = sigma.len() - 1;
    let seg_speed = |i: usize| (sigma[i + 1] - sigma[i]) / (desired[i + 1] - desired[i]);
    (0..=n)
        .map(|i| {
            let v = match i {
                0 => seg_speed(0),
                _ if i == n => seg_speed(n - 1),
                _ => 0.5 * (seg_speed(i - 1) + seg_speed(i)),
            };
            (v * v).min(fastest[i])
        })
        .collect()
}

/// Node times from 0 of the squared node speeds `b` on `sigma` (constant path acceleration
/// between nodes).
fn node_times(b: &[f64], sigma: &[f64]) -> Vec<f64> {
    let mut tau = Vec::with_capacity(b.len());
    tau.push(0.0);
    for i in 0..b.len() - 1 {
        tau.push(tau[i] + segment_time(b[i], b[i + 1], sigma[i + 1] - sigma[i]));
    }
    tau
}

/// Squared node speeds of the minimal warp under the acceleration limit `accel` (the rows of
/// `stages` on `sigma`, the fixed `ends`), towards the `desired` node times, from the
/// admissible `fastest` law (the time-optimal one) and the desired squared speeds
/// `initial`, or the `inner` law (admissible under lowered limits: strictly inside every row)
/// where a fixed nonzero end speed leaves those outside; `None` where no start is strictly
/// feasible or a Newton matrix cannot be factored.
pub(crate) fn minimal_warp_speeds<const R: usize>(
    (stages, sigma, accel, ends): (&[Stage<R>], &[f64], f64, Ends),
    desired: Desired<'_>,
    (initial, fastest, inner): (&[f64], &[f64], Option<&[f64]>),
    max_iterations: usize,
) -> Option<Interior> {
    let clock = std::time::Instant::now();
    let n = stages.len() - 1;
    let fixed = fixed_speeds(stages, ends);
    let scale = speed_scale(stages);
    // A fixed node's part of a row moves to its side.
    let at = |i: usize| fixed[i].unwrap_or(0.0) / scale;
    let mut problem = SpeedsProblem::new(&fixed, sigma, desired, scale);
    let (free, var) = (problem.free.clone(), problem.var.clone());
    // The rows in the scaled free variables: each segment's acceleration rows as the pass
    // takes them (the sides that can bind below the node's bound, $\pm(x_{i+1} - s x_i) \le
    // A h$, and the cap on $x_i$ alone), and the speed bounds.
    let pass_rows = leans(stages, sigma, true);
    let mut upper: Vec<f64> = stages.iter().map(|st| st.b_max / scale).collect();
    let mut rows = Rows::default();
    for i in 0..n {
        let (st, lean) = (&stages[i], &pass_rows[i]);
        let (bound, sides) = lean.scaled_sides(st, accel * st.accel_scale, scale);
        upper[i] = bound;
        for (on_x, on_y, h) in sides {
            match (var[i], var[i + 1]) {
                (Some(j), Some(_)) => rows.push(j, (on_x, on_y), h),
                (Some(j), None) if on_x != 0.0 => rows.push(j, (on_x, 0.0), h - on_y * at(i + 1)),
                (None, Some(j)) => rows.push(j, (on_y, 0.0), h - on_x * at(i)),
                _ => {}
            }
        }
    }
    for (i, &bound) in upper.iter().enumerate() {
        if let Some(j) = var[i] {
            rows.push(j, (1.0, 0.0), bound);
            rows.push(j, (-1.0, 0.0), 0.0);
        }
    }
    let rows = rows.tightest_bounds(free.len());
    let duration = desired.times[n].abs().max(f64::MIN_POSITIVE);
    let floor = 1e-8 * duration * duration;
    // A schedule the limits allow comes back as it is: where the law through its node times
    // (from the fixed start speed) holds every row and keeps the schedule's pace, its pace
    // term within PACE_KEPT of the law's own pace deviations (in the sum of squares). Its
    // middles come from an interpolation of the user's samples or from a law of position
    // that is not the law's own constant acceleration in the travelled distance, so the two
    // paces differ by a little even where the schedule is the law; a law that alternates
    // between rest and twice the speed to keep a schedule from rest at a constant speed at
    // the nodes has a pace term of the order of its own deviations.
    if let Some(b) = schedule_law(&fixed, sigma, desired.times) {
        let x: Vec<f64> = free.iter().map(|&i| b[i] / scale).collect();
        if rows.hold_within_rounding(&x) && keeps_pace(&b, sigma, desired) {
            let info = SolverInfo {
                status: SolveStatus::Solved,
                iterations: 0,
                seconds: clock.elapsed().as_secs_f64(),
            };
            return Some(Interior {
                b,
                info,
                residual: 0.0,
            });
        }
    }
    // A strictly feasible start from an admissible law x (the rows are homogeneous in x with
    // the ends at rest): z = theta x + eps with eps_j a quarter of (1 - theta) times the least
    // of 1 and the limits of the rows at j. A row, its coefficients at most 1 in size, then
    // takes at most theta h + (1 - theta) h / 2 < h, and every free node is positive, also
    // where x is zero. The caller's law (the catch-up law, or the desired speeds clipped to
    // the fastest law) where that is admissible, else the fastest law. Close to the law
    // (1 % inside): where it runs along many active rows (a catch-up from rest or after a
    // hold), the interior point needs fewer iterations the closer it starts.
    const THETA: f64 = 0.99;
    let mut eps = vec![1.0f64; free.len()];
    for r in 0..rows.len() {
        if rows.h[r] > 0.0 {
            eps[rows.var[r]] = eps[rows.var[r]].min(rows.h[r]);
            if rows.b[r] != 0.0 {
                eps[rows.var[r] + 1] = eps[rows.var[r] + 1].min(rows.h[r]);
            }
        }
    }
    let start = |law: &[f64]| -> Vec<f64> {
        free.iter()
            .zip(&eps)
            .map(|(&i, e)| THETA * law[i] / scale + 0.25 * (1.0 - THETA) * e)
            .collect()
    };
    // With a fixed nonzero speed the rows are not homogeneous and that start may break them
    // (from a fast start the first segment's braking row bounds x_1 from below): then the
    // caller's `inner` law, strictly inside every row.
    let mut s = vec![0.0; rows.len()];
    let inner_start = |law: &[f64]| -> Vec<f64> { free.iter().map(|&i| law[i] / scale).collect() };
    let candidates = [
        Some(start(initial)),
        Some(start(fastest)),
        inner.map(inner_start),
    ];
    let mut x = candidates
        .into_iter()
        .flatten()
        .find(|x| rows.slacks(x, &mut s))?;
    let outcome = interior_point(&mut problem, &rows, &mut x, (floor, max_iterations))?;
    Some(Interior {
        b: problem.nodes_of(&x),
        info: SolverInfo {
            status: if outcome.converged {
                SolveStatus::Solved
            } else {
                SolveStatus::AlmostSolved
            },
            iterations: outcome.iterations as u32,
            seconds: clock.elapsed().as_secs_f64(),
        },
        residual: outcome.residual,
    })
}

/// What [`minimal_warp_speeds`] found: the squared node speeds of the interior point's last
/// iterate, admissible (every iterate is strictly feasible); `Solved` where it converged,
/// else `AlmostSolved`; and the dual residual it reached, relative to its scale.
pub(crate) struct Interior {
    pub b: Vec<f64>,
    pub info: SolverInfo,
    pub residual: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::refine::chain::{leans, Chain};
    use crate::refine::problem::violation;
    use crate::refine::{convex, reachability};
    use proptest::prelude::*;

    /// The Newton matrix of the warp in the squared speeds is the objective's Hessian: its
    /// inverse applied to unit vectors (the saddle-point solve, no rows) against central
    /// differences of the gradient, on a chain from rest with a fixed end at rest.
    #[test]
    fn the_newton_matrix_is_the_objectives_hessian() {
        let n = 7;
        let sigma: Vec<f64> = (0..=n)
            .map(|i| 0.1 * i as f64 + 0.003 * (i * i) as f64)
            .collect();
        let desired: Vec<f64> = (0..=n)
            .map(|i| 0.5 * i as f64 + 0.1 * (i as f64).sin())
            .collect();
        // Middles off the segments' mean times, so that the schedule's pace enters.
        let middles: Vec<f64> = (0..n)
            .map(|i| 0.5 * (desired[i] + desired[i + 1]) + 0.02 * (i as f64).cos())
            .collect();
        let fixed: Vec<Option<f64>> = (0..=n).map(|i| (i == 0 || i == n).then_some(0.0)).collect();
        for smoothness in [0.0, 0.3] {
            let schedule = Desired {
                times: &desired,
                middles: &middles,
                smoothness,
            };
            let mut problem = SpeedsProblem::new(&fixed, &sigma, schedule, 0.7);
            let free = problem.free.clone();
            let x: Vec<f64> = (0..free.len()).map(|j| 0.05 + 0.04 * j as f64).collect();
            let m = free.len();
            let zeros = vec![0.0; m];
            assert!(
                problem.factor(&x, &zeros, &zeros),
                "the exact matrix factors here"
            );
            let grad = |problem: &SpeedsProblem<'_>, x: &[f64]| {
                let mut g = vec![0.0; m];
                problem.gradient(x, &mut g);
                g
            };
            // The gradient against central differences of the value.
            let g = grad(&problem, &x);
            for j in 0..m {
                let e = 1e-6 * x[j];
                let (mut up, mut down) = (x.clone(), x.clone());
                up[j] += e;
                down[j] -= e;
                let fd = (problem.value(&up) - problem.value(&down)) / (2.0 * e);
                assert!(
                    (fd - g[j]).abs() <= 1e-5 * g[j].abs().max(1.0),
                    "gradient {j}: {fd} against {}",
                    g[j]
                );
            }
            for j in 0..m {
                let mut col = vec![0.0; m];
                col[j] = 1.0;
                problem.solve(&mut col);
                // H col should be e_j: H by central differences of the gradient.
                let e = 1e-6;
                let up: Vec<f64> = x.iter().zip(&col).map(|(a, c)| a + e * c).collect();
                let down: Vec<f64> = x.iter().zip(&col).map(|(a, c)| a - e * c).collect();
                let (gu, gd) = (grad(&problem, &up), grad(&problem, &down));
                for k in 0..m {
                    let hc = (gu[k] - gd[k]) / (2.0 * e);
                    let want = if k == j { 1.0 } else { 0.0 };
                    assert!(
                        (hc - want).abs() <= 1e-4,
                        "(H H^-1)[{k}][{j}] = {hc}, smoothness {smoothness}"
                    );
                }
            }
        }
    }

    /// The objectives of the Gauss-Newton QPs on Clarabel from each of `starts` (those that
    /// solve), the independent reference of the interior point's warp.
    fn gauss_newton_objectives(
        problem: convex::WarpProblem<'_, 4>,
        starts: &[&[f64]],
        fastest: &[f64],
    ) -> Vec<f64> {
        starts
            .iter()
            .filter_map(|start| {
                let mut notes = Vec::new();
                let (g, _) =
                    convex::minimal_warp_accel(problem, (start, fastest), &mut notes).ok()?;
                Some(law_objective(&g, problem.sigma, problem.desired))
            })
            .collect()
    }

    /// A schedule at a constant `speed` from 0 on `sigma`: its node times and middles.
    fn at_speed(sigma: &[f64], speed: f64) -> (Vec<f64>, Vec<f64>) {
        let law = crate::timing::ConstantSpeed::new(speed, sigma[sigma.len() - 1]).expect("valid");
        let (mut times, mut middles) = (Vec::new(), Vec::new());
        schedule_times(
            &law,
            sigma.iter().copied(),
            0.0,
            (&mut times, &mut middles),
            "t",
        )
        .expect("finite");
        (times, middles)
    }

    /// The schedule of the law with squared node speeds `b`: its node times and its times at
    /// each segment's middle, by the constant acceleration's own formula ($\Delta/2 = p t +
    /// a t^2/2$, $a = (y - x)/(2\Delta)$), not by [`pace`].
    fn law_schedule(b: &[f64], sigma: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let tau = node_times(b, sigma);
        let middles = (0..b.len() - 1)
            .map(|i| {
                let delta = sigma[i + 1] - sigma[i];
                let (p, a) = (b[i].sqrt(), (b[i + 1] - b[i]) / (2.0 * delta));
                let half = if a.abs() < 1e-12 * (b[i] + b[i + 1]) / delta {
                    0.5 * delta / p
                } else {
                    (-p + (p * p + a * delta).sqrt()) / a
                };
                tau[i] + half
            })
            .collect();
        (tau, middles)
    }

    /// The schedule's times at the nodes and middles: a constant speed's exactly, never
    /// earlier than the node before where the positions step back, each middle within its
    /// segment's times; a time that is not finite is an error naming the law's field.
    #[test]
    fn schedule_times_are_the_laws_at_the_nodes_and_middles() {
        use crate::timing::ConstantSpeed;
        let law = ConstantSpeed::new(0.5, 10.0).expect("valid");
        let (mut times, mut middles) = (Vec::new(), Vec::new());
        let at = [0.0, 1.0, 3.0, 2.999, 6.0];
        schedule_times(
            &law,
            at.iter().copied(),
            1.0,
            (&mut times, &mut middles),
            "t",
        )
        .expect("finite");
        assert_eq!(times, vec![-1.0, 1.0, 5.0, 5.0, 11.0]);
        let want = [0.0, 3.0, 5.0, 7.999];
        for (m, w) in middles.iter().zip(want) {
            assert!((m - w).abs() <= 1e-12, "{middles:?}");
        }
        // Where the positions step back, the segment's times are equal and its middle is
        // clamped to them.
        schedule_times(
            &law,
            [0.0, 2.0, 1.0].into_iter(),
            0.0,
            (&mut times, &mut middles),
            "t",
        )
        .expect("finite");
        assert_eq!(
            (times.clone(), middles.clone()),
            (vec![0.0, 4.0, 4.0], vec![2.0, 4.0])
        );
        // Not finite: the error names the field.
        let err = schedule_times(
            &law,
            [0.0, f64::NAN].into_iter(),
            0.0,
            (&mut times, &mut middles),
            "desired timing",
        )
        .expect_err("not finite");
        assert!(err.to_string().contains("desired timing"), "{err}");
    }

    /// The pace deviation is the time to a segment's middle under its constant acceleration,
    /// less half the segment's duration.
    #[test]
    fn the_pace_is_the_time_to_the_middle_less_half_the_segment() {
        for (x, y) in [(0.0, 1.0), (1.0, 0.0), (0.3, 0.7), (2.0, 0.02), (0.5, 0.5)] {
            let sigma = [0.0, 0.04];
            let (tau, middles) = law_schedule(&[x, y], &sigma);
            let want = middles[0] - 0.5 * tau[1];
            let got = pace(x, y, 0.04).0;
            assert!(
                (got - want).abs() <= 1e-12 * tau[1],
                "({x}, {y}): {got} against {want}"
            );
        }
    }

    fn chain_stages(coef: &[(f64, f64, f64)], sigma: &[f64]) -> Vec<Stage<4>> {
        (0..sigma.len())
            .map(|k| {
                let mut st = Stage::<4> {
                    sigma: sigma[k],
                    s: sigma[k],
                    b_max: coef[k].2,
                    a: [0.0; 4],
                    c: [0.0; 4],
                    rows: 4,
                    accel_scale: 1.0,
                };
                let (a, c, _) = coef[k];
                st.a = [1.0, 1.0 - a, a, 0.5];
                st.c = [c, 0.1 * c, -0.3 * c, 0.0];
                st
            })
            .collect()
    }

    /// The chain from rest to rest of `stages` on `sigma` with the unit acceleration limit.
    fn at_rest<'a>(
        stages: &'a [Stage<4>],
        leans: &'a [crate::refine::chain::Lean<4>],
        sigma: &'a [f64],
    ) -> Chain<'a, 4> {
        Chain {
            stages,
            leans,
            sigma,
            accel: Some(1.0),
            ends: (Some(0.0), Some(0.0)),
        }
    }

    /// A random chain from rest to rest on `nodes` nodes `delta` apart, and its fastest law.
    fn rest_chain(
        nodes: usize,
        delta: f64,
        coef: &[(f64, f64, f64)],
    ) -> (Vec<f64>, Vec<Stage<4>>, Vec<f64>) {
        let sigma: Vec<f64> = (0..nodes).map(|k| k as f64 * delta).collect();
        let stages = chain_stages(coef, &sigma);
        let all = leans(&stages, &sigma, false);
        let chain = at_rest(&stages, &all, &sigma);
        let mut ws = reachability::Workspace::default();
        reachability::solve(chain, false, &mut ws).expect("rest is feasible");
        (sigma, stages, ws.x)
    }

    /// A schedule from rest at a constant speed slow enough that the law through its node
    /// times, alternating between rest and twice the speed, meets every row: the minimal warp
    /// is solved, has a twentieth of that law's pace term (most of what is left is the first
    /// segment's, from rest, which no law from rest avoids), and runs
    /// at the schedule's speed (to 1e-6) but for a transient at either end (the law from rest
    /// rings for a few nodes as it catches up, the node times still pulling it that way).
    #[test]
    fn a_slow_schedule_from_rest_is_kept_between_the_nodes_too() {
        let nodes = 80;
        let (sigma, stages, fastest) = rest_chain(nodes, 0.05, &[(0.0, 0.0, 3.0); 80]);
        let all = leans(&stages, &sigma, false);
        let chain = at_rest(&stages, &all, &sigma);
        let (times, middles) = at_speed(&sigma, 0.1);
        let desired = Desired {
            times: &times,
            middles: &middles,
            smoothness: 0.0,
        };
        let fixed: Vec<Option<f64>> = (0..nodes).map(|i| (i == 0).then_some(0.0)).collect();
        let alternating = schedule_law(&fixed, &sigma, &times).expect("a law through the times");
        assert!(
            violation(&alternating, &stages, &sigma, 1.0) <= 1e-9,
            "it meets every row"
        );
        assert!(
            alternating[1] > 0.03 && alternating[2] < 1e-12,
            "and alternates"
        );
        let mut notes = Vec::new();
        let (b, info) = minimal_warp_law(chain, desired, &fastest, &mut notes).expect("a law");
        assert_eq!(info.status, SolveStatus::Solved, "{notes:?}");
        assert!(violation(&b, &stages, &sigma, 1.0) <= 1e-9);
        for (i, &bi) in b.iter().enumerate().take(nodes - 15).skip(15) {
            assert!((bi / 0.01 - 1.0).abs() <= 1e-6, "node {i}: {bi} in {b:?}");
        }
        let pace_term = |b: &[f64]| {
            law_objective(b, &sigma, desired) - {
                warp_objective(&node_times(b, &sigma), &times, 0.0)
            }
        };
        assert!(
            pace_term(&b) <= 0.05 * pace_term(&alternating),
            "pace term {} against the alternating law's {}",
            pace_term(&b),
            pace_term(&alternating)
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// Speed limits only: the law is the QP's optimum on Clarabel (to its tolerance:
        /// 1e-9 relative above, 1e-5 below, where Clarabel's own objective may lie above the
        /// exact optimum; the law's times are checked feasible here) with and without
        /// smoothness; without it the exact pool adjacent violators, checked also against the
        /// interior point that solves the smooth case (to 1e-9 relative).
        #[test]
        fn the_speed_only_warp_is_the_qps_optimum(
            dts in prop::collection::vec((0.01f64..1.0, 0.0f64..2.0), 2..300),
            smooth in prop::option::of(0.01f64..10.0),
        ) {
            let min_dt: Vec<f64> = dts.iter().map(|d| d.0).collect();
            let mut desired = vec![0.0];
            for d in &dts {
                let last = desired[desired.len() - 1];
                desired.push(last + d.0 * d.1);
            }
            let lambda = smooth.unwrap_or(0.0);
            let (tau, info) = minimal_warp_times(&desired, &min_dt, lambda).expect("converges");
            prop_assert_eq!(info.status, SolveStatus::Solved);
            prop_assert_eq!(tau[0], 0.0);
            for i in 0..min_dt.len() {
                prop_assert!(tau[i + 1] - tau[i] >= min_dt[i] * (1.0 - 1e-12));
            }
            let f = warp_objective(&tau, &desired, lambda);
            let duration = desired[desired.len() - 1].max(min_dt.iter().sum());
            let floor = 1e-12 * (desired.len() as f64) * duration * duration;
            let (t, _) = convex::minimal_warp_qp(&desired, &min_dt, lambda).expect("solves");
            let qp = warp_objective(&t, &desired, lambda);
            prop_assert!(
                f <= qp * (1.0 + 1e-9) + floor && f >= qp * (1.0 - 1e-5) - floor,
                "warp {f}, QP on Clarabel {qp}"
            );
            if smooth.is_none() {
                let (t, _) = interior_point_times(&desired, &min_dt, 0.0).expect("converges");
                let ip = warp_objective(&t, &desired, 0.0);
                prop_assert!(
                    (f - ip).abs() <= 1e-9 * ip + floor,
                    "isotonic {f}, interior point {ip}"
                );
            }
        }

        /// Under an acceleration limit, from rest to rest on random chains, a schedule faster
        /// than the limits allow: the method converges, its law meets every constraint, and
        /// its objective is no larger than the Gauss-Newton QPs' on Clarabel from either of
        /// their starts (to 1e-6 relative).
        #[test]
        fn the_warp_under_an_acceleration_limit_is_no_worse_than_gauss_newton(
            nodes in 5usize..80,
            delta in 0.005f64..0.05,
            coef in prop::collection::vec((-1.0f64..1.0, -20.0f64..20.0, 0.2f64..3.0), 80),
            speed in 1.0f64..4.0,
            smooth in prop::option::of(0.01f64..1.0),
        ) {
            let (sigma, stages, fastest) = rest_chain(nodes, delta, &coef);
            let ends = (Some(0.0), Some(0.0));
            // Desired: a constant speed above every bound, so faster than the law can be.
            let (times, middles) = at_speed(&sigma, speed);
            let lambda = smooth.unwrap_or(0.0);
            let desired = Desired { times: &times, middles: &middles, smoothness: lambda };
            let initial: Vec<f64> = fastest.iter().map(|&b| b.min(speed * speed)).collect();
            let Interior { b, info, .. } = minimal_warp_speeds(
                (&stages, &sigma, 1.0, ends),
                desired,
                (&initial, &fastest, None),
                MAX_ITERATIONS,
            )
            .expect("a start");
            prop_assert_eq!(info.status, SolveStatus::Solved);
            prop_assert!(violation(&b, &stages, &sigma, 1.0) <= 1e-9);
            let f = law_objective(&b, &sigma, desired);
            let problem = convex::WarpProblem {
                stages: &stages, sigma: &sigma, accel: 1.0, ends, desired,
            };
            for fg in gauss_newton_objectives(problem, &[&initial, &fastest], &fastest) {
                prop_assert!(f <= fg * (1.0 + 1e-6) + 1e-15, "interior point {f}, Gauss-Newton {fg}");
            }
        }

        /// From a moving start (a fraction of the fastest speed the chain admits there) to
        /// rest: started from the fastest law under limits lowered by 1e-3 (strictly inside
        /// every row, where the homogeneous start is not), the method converges, its law
        /// meets every constraint and starts at that speed, and its objective is no larger than
        /// the Gauss-Newton QPs' from either of their starts (to 1e-6 relative).
        #[test]
        fn the_warp_from_a_moving_start_is_no_worse_than_gauss_newton(
            nodes in 5usize..80,
            delta in 0.005f64..0.05,
            coef in prop::collection::vec((-1.0f64..1.0, -20.0f64..20.0, 0.2f64..3.0), 80),
            speed in 1.0f64..4.0,
            fraction in 0.05f64..0.95,
        ) {
            let (sigma, stages, _) = rest_chain(nodes, delta, &coef);
            let all = leans(&stages, &sigma, false);
            let pass = |stages: &[Stage<4>], accel: f64, ends: Ends| {
                let chain = Chain { stages, leans: &all, sigma: &sigma, accel: Some(accel), ends };
                let mut ws = reachability::Workspace::default();
                reachability::solve(chain, false, &mut ws).ok().map(|_| ws.x)
            };
            let largest = pass(&stages, 1.0, (None, Some(0.0))).expect("a free start")[0];
            prop_assume!(largest > 0.0);
            let ends = (Some(fraction * largest), Some(0.0));
            let fastest = pass(&stages, 1.0, ends).expect("a slower start is feasible");
            let lowered: Vec<Stage<4>> = stages
                .iter()
                .enumerate()
                .map(|(i, st)| Stage { b_max: if i == 0 { st.b_max } else { st.b_max * (1.0 - 1e-3) }, ..*st })
                .collect();
            let inner = pass(&lowered, 1.0 - 1e-3, ends);
            prop_assume!(inner.is_some());
            let (times, middles) = at_speed(&sigma, speed);
            let desired = Desired { times: &times, middles: &middles, smoothness: 0.0 };
            let initial: Vec<f64> = fastest.iter().map(|&b| b.min(speed * speed)).collect();
            let Interior { b, info, .. } = minimal_warp_speeds(
                (&stages, &sigma, 1.0, ends),
                desired,
                (&initial, &fastest, inner.as_deref()),
                MAX_ITERATIONS,
            )
            .expect("a start");
            prop_assert_eq!(info.status, SolveStatus::Solved);
            prop_assert!(violation(&b, &stages, &sigma, 1.0) <= 1e-9);
            prop_assert_eq!(b[0], fraction * largest);
            let f = law_objective(&b, &sigma, desired);
            let problem = convex::WarpProblem {
                stages: &stages, sigma: &sigma, accel: 1.0, ends, desired,
            };
            for fg in gauss_newton_objectives(problem, &[&initial, &fastest], &fastest) {
                prop_assert!(f <= fg * (1.0 + 1e-6) + 1e-15, "interior point {f}, Gauss-Newton {fg}");
            }
        }

        /// Whatever ends the minimal warp (the interior point converged, or stopped short and
        /// the QPs took over from its last iterate), the law meets every constraint and is no
        /// farther from the schedule than the interior point's last iterate (from the same
        /// start) nor than the QPs from the desired speeds; `solved` only where the interior
        /// point converged or the QPs' law won, and a law that is the iterate says so. Schedules from rest at a
        /// constant speed below what the chain allows, the interior point stopped after a
        /// random number of iterations (from 1, so that the fallback runs) or its default.
        #[test]
        fn the_warp_is_no_farther_than_any_of_its_methods(
            nodes in 5usize..80,
            delta in 0.005f64..0.05,
            coef in prop::collection::vec((-1.0f64..1.0, -20.0f64..20.0, 0.2f64..3.0), 80),
            fraction in 0.05f64..0.6,
            cap in prop::option::of(1usize..40),
        ) {
            let cap = cap.unwrap_or(MAX_ITERATIONS);
            let (sigma, stages, fastest) = rest_chain(nodes, delta, &coef);
            let all = leans(&stages, &sigma, false);
            let ends = (Some(0.0), Some(0.0));
            let chain = Chain { stages: &stages, leans: &all, sigma: &sigma, accel: Some(1.0), ends };
            // A constant speed from t = 0, a fraction of the fastest law's mean speed.
            let mean = sigma[nodes - 1] / node_times(&fastest, &sigma)[nodes - 1];
            // A chain whose fastest law stands still somewhere has no schedule to keep.
            prop_assume!(mean > 0.0 && mean.is_finite());
            let (times, middles) = at_speed(&sigma, fraction * mean);
            let desired = Desired { times: &times, middles: &middles, smoothness: 0.0 };
            let mut notes = Vec::new();
            let (b, info) = minimal_warp_law_within(chain, desired, &fastest, &mut notes, cap)
                .expect("a law");
            prop_assert!(violation(&b, &stages, &sigma, 1.0) <= 1e-9);
            let f = law_objective(&b, &sigma, desired);
            let initial = desired_speeds(&sigma, &times, &fastest);
            let start = catch_up_law(chain, &times, &fastest, &initial);
            if let Some(found) = minimal_warp_speeds(
                (&stages, &sigma, 1.0, ends),
                desired,
                (start.as_deref().unwrap_or(&initial), &fastest, None),
                cap,
            ) {
                let fi = law_objective(&found.b, &sigma, desired);
                prop_assert!(f <= fi * (1.0 + 1e-12) + 1e-15, "law {f}, interior point {fi}");
                let iterate = notes.iter().any(|w| matches!(w, Warning::WarpNotConverged { .. }));
                prop_assert!(!iterate || info.status == SolveStatus::AlmostSolved);
                if found.info.status == SolveStatus::Solved {
                    prop_assert_eq!(info.status, SolveStatus::Solved);
                    prop_assert!(!iterate);
                }
            }
            let problem = convex::WarpProblem {
                stages: &stages, sigma: &sigma, accel: 1.0, ends, desired,
            };
            for fg in gauss_newton_objectives(problem, &[&initial], &fastest) {
                // (A QP law that stands still somewhere takes forever: no comparison.)
                prop_assert!(!(fg < f * (1.0 - 1e-6) - 1e-15), "law {f}, Gauss-Newton {fg}");
            }
        }

        /// A schedule the limits allow everywhere (a fraction of the fastest law) comes back
        /// unchanged: node times within 1e-9 of the duration.
        #[test]
        fn a_feasible_schedule_comes_back_unchanged(
            nodes in 5usize..80,
            delta in 0.005f64..0.05,
            coef in prop::collection::vec((-1.0f64..1.0, -20.0f64..20.0, 0.2f64..3.0), 80),
            fraction in 0.2f64..0.9,
        ) {
            let (sigma, stages, fastest) = rest_chain(nodes, delta, &coef);
            // A schedule that stops at a free node (where the fastest law does): next to the
            // stop a node time moves as the square root of the speed, which the interior
            // point approaches from above, and the method may not reach its tolerance there
            // (the caller then uses the QPs). Left out here.
            prop_assume!(fastest[1..nodes - 1].iter().all(|&b| b > 0.0));
            let ends = (Some(0.0), Some(0.0));
            let slow: Vec<f64> = fastest.iter().map(|b| fraction * b).collect();
            let (desired, middles) = law_schedule(&slow, &sigma);
            let Interior { b, .. } = minimal_warp_speeds(
                (&stages, &sigma, 1.0, ends),
                Desired { times: &desired, middles: &middles, smoothness: 0.0 },
                (&slow, &fastest, None),
                MAX_ITERATIONS,
            )
            .expect("a start");
            let tau = node_times(&b, &sigma);
            let duration = desired[desired.len() - 1];
            for k in 0..tau.len() {
                prop_assert!(
                    (tau[k] - desired[k]).abs() <= 1e-9 * duration,
                    "node {k}: {} against {}", tau[k], desired[k]
                );
            }
        }
    }
}
