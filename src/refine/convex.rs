//! The convex programs on Clarabel: the time-optimal SOCP of Verscheure et al. (the
//! independent reference for the reachability pass) and the minimal-warp QP.
//!
//! **SOCP.** Variables $b_i$ ($N+1$), $a_i$ ($N$), $c_i$ ($N+1$), $d_i$ ($N$):
//! $$\min \sum_i 2\Delta_i d_i \quad\text{s.t.}\quad b_{i+1} - b_i = 2\Delta_i a_i,\;
//! 0 \le b_i \le \bar b_i,\; |q'_k a_i + q''_k b_i| \le A,\;
//! c_i^2 \le b_i,\; d_i (c_i + c_{i+1}) \ge 1,$$
//! the last two as rotated second-order cones $\Vert (2c_i, b_i - 1)\Vert  \le b_i + 1$ and
//! $\Vert (2, c_i + c_{i+1} - d_i)\Vert  \le c_i + c_{i+1} + d_i$. At the optimum
//! $d_i = 1/(\sqrt{b_i} + \sqrt{b_{i+1}})$, so the objective is the duration.
//!
//! **QP.** Node times $\tau_i$ with $\tau_0 = 0$:
//! $$\min \sum_i (\tau_i - t_i)^2 + \lambda \sum_i \big((\tau_{i+1} - \tau_i) - (t_{i+1} - t_i)\big)^2
//! \quad\text{s.t.}\quad \tau_{i+1} - \tau_i \ge \Delta_i / \bar v_i,$$
//! with $\bar v_i$ the smallest admissible speed on segment $i$ (dense resampling), so a
//! constant speed per segment respects the wheel limit everywhere on it.
//!
//! The interior-point methods of the `warp` module solve the minimal warp first; the QPs
//! here are the fallback and the tests' independent reference.
//!
//! **Minimal warp under an acceleration limit: a short sequence of QPs.** The constraints are
//! linear in the squared node speeds $b$ (as in the time-optimal SOCP), but the node times
//! $\tau_k(b) = \sum_{i<k} h_i(b_i, b_{i+1})$, $h_i = 2\Delta_i/(\sqrt{b_i} + \sqrt{b_{i+1}})$,
//! are convex *functions* of $b$, so $\sum_k (\tau_k(b) - t_k)^2$ is not convex (it is where the
//! law is behind the schedule, not where it is ahead). Gauss-Newton with a line search
//! solves it (the objective with the pace term of the `warp` module, whose deviations
//! $d_i(b) - c_i$ it linearises too, one auxiliary variable each): each round linearises the
//! $h_i$ at the current $b$ (the node times become
//! linear, through auxiliary variables $L_{k+1} = L_k + \hat h_k(b)$ that keep the QP sparse),
//! adds a light Levenberg damping $10^{-3}\sum_i w_i (b_i - \bar b_i)^2$ ($w_i$ the squared
//! sensitivity of the times to $b_i$), and solves the QP under the exact constraints. The
//! admissible set is convex, so every point between the current law and the QP's answer is
//! admissible: the step is halved until the true objective falls, and the rounds stop when
//! one lowers it by less than $10^{-6}$ relative (or by less than the QPs resolve of the
//! node times). A sequence that is still improving after 40 rounds (slow schedules from
//! rest converge only linearly, a few percent per round) returns its admissible law as
//! `AlmostSolved`, with a warning. The first linearisation point is the
//! desired speeds clipped to the time-optimal law (not necessarily admissible: a constant
//! speed can break an acceleration row); from the first QP's answer on every iterate meets
//! every constraint and the objective falls monotonically. The result is a stationary point
//! (the problem is not convex), which the tests compare with the best uniformly slowed
//! time-optimal law. A convex-concave procedure
//! (majorising the part ahead of the schedule by the tangent of $\tau_k$, an SOCP per round)
//! reached the same objective but needed over 40 rounds where Gauss-Newton needs about 6.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus as ClarabelStatus, SupportedConeT,
};

use super::chain::Chain;
use super::problem::{fixed_speeds, restore, speed_scale, Ends, Stage};
use super::results::{SolveStatus, SolverInfo};
use super::warp::{law_objective, pace, Desired};
use crate::error::{ConvexFailure, ConvexProblem, Error, Result};
use crate::warning::Warning;

/// Rows of `A x + s = b` as triplets, with the cone of each block.
#[derive(Default)]
struct Builder {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    rhs: Vec<f64>,
}

impl Builder {
    /// Adds the row `sum coef * x[col] + s = rhs`.
    fn row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.rhs.len();
        for &(c, v) in entries {
            if v != 0.0 {
                self.rows.push(r);
                self.cols.push(c);
                self.vals.push(v);
            }
        }
        self.rhs.push(rhs);
    }
}

fn run(
    problem: ConvexProblem,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: Builder,
    cones: Vec<SupportedConeT<f64>>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let n = q.len();
    let m = a.rhs.len();
    let amat = CscMatrix::new_from_triplets(m, n, a.rows, a.cols, a.vals);
    // Tighter than Clarabel's defaults: the SOCP is the reference for the exact pass.
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|_| Error::Solver {
            problem,
            status: ConvexFailure::Setup("invalid settings".into()),
            iterations: 0,
        })?;
    let start = Instant::now();
    let mut solver =
        DefaultSolver::new(&p, &q, &amat, &a.rhs, &cones, settings).map_err(|e| Error::Solver {
            problem,
            status: ConvexFailure::Setup(e.to_string()),
            iterations: 0,
        })?;
    solver.solve();
    let sol = &solver.solution;
    let status = match sol.status {
        ClarabelStatus::Solved => SolveStatus::Solved,
        ClarabelStatus::AlmostSolved => SolveStatus::AlmostSolved,
        other => {
            return Err(Error::Solver {
                problem,
                status: match other {
                    ClarabelStatus::PrimalInfeasible => ConvexFailure::PrimalInfeasible,
                    ClarabelStatus::DualInfeasible => ConvexFailure::DualInfeasible,
                    ClarabelStatus::AlmostPrimalInfeasible => ConvexFailure::AlmostPrimalInfeasible,
                    ClarabelStatus::AlmostDualInfeasible => ConvexFailure::AlmostDualInfeasible,
                    ClarabelStatus::MaxIterations => ConvexFailure::MaxIterations,
                    ClarabelStatus::MaxTime => ConvexFailure::MaxTime,
                    ClarabelStatus::NumericalError => ConvexFailure::NumericalError,
                    ClarabelStatus::InsufficientProgress => ConvexFailure::InsufficientProgress,
                    other => ConvexFailure::Other(format!("{other:?}")),
                },
                iterations: sol.iterations,
            })
        }
    };
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(Error::Solver {
            problem,
            status: ConvexFailure::Other("non-finite solution".into()),
            iterations: sol.iterations,
        });
    }
    Ok((
        sol.x.clone(),
        SolverInfo {
            status,
            iterations: sol.iterations,
            seconds: start.elapsed().as_secs_f64(),
        },
    ))
}

/// Squared node speeds of the time-optimal law, by the Verscheure SOCP.
pub(crate) fn time_optimal_socp<const R: usize>(
    chain: Chain<'_, R>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let Chain {
        stages,
        sigma,
        accel,
        ends: (start, end),
        ..
    } = chain;
    let n = stages.len() - 1;
    // Solved in b / scale, so that the squared speeds are of order one whatever the units of
    // the parameter (a shared warp's rad^2/s^2 are small): the cones and the objective keep
    // their form, the speed and acceleration bounds divide by the scale.
    let scale = speed_scale(stages);
    let (ib, ia, ic, id) = (0, n + 1, 2 * n + 1, 3 * n + 2);
    let nvar = 4 * n + 2;
    let mut q = vec![0.0; nvar];
    let mut zero = Builder::default();
    for i in 0..n {
        let d = sigma[i + 1] - sigma[i];
        q[id + i] = 2.0 * d;
        zero.row(
            &[(ib + i + 1, 1.0), (ib + i, -1.0), (ia + i, -2.0 * d)],
            0.0,
        );
    }
    // A fixed rest also fixes c = 0, without its cone.
    let fixed = fixed_speeds(stages, (start, end));
    let fixed = |i: usize| fixed[i];
    let at_rest = |i: usize| fixed(i) == Some(0.0);
    for i in 0..=n {
        if let Some(v) = fixed(i) {
            zero.row(&[(ib + i, 1.0)], v / scale);
        }
        if at_rest(i) {
            zero.row(&[(ic + i, 1.0)], 0.0);
        }
    }
    let nzero = zero.rhs.len();
    let mut a = zero;
    for (i, st) in stages.iter().enumerate() {
        if fixed(i).is_none() {
            a.row(&[(ib + i, 1.0)], st.b_max / scale);
            a.row(&[(ib + i, -1.0)], 0.0);
        }
        if let (Some(am), true) = (accel, i < n) {
            let am = am * st.accel_scale / scale;
            for k in 0..st.rows {
                // Each row divided by its largest coefficient: the rows of one stage can differ
                // by orders of magnitude (a wheel nearly stopping has a tiny q').
                let w = st.a[k].abs().max(st.c[k].abs()).max(f64::MIN_POSITIVE);
                let (ak, ck) = (st.a[k] / w, st.c[k] / w);
                a.row(&[(ia + i, ak), (ib + i, ck)], am / w);
                a.row(&[(ia + i, -ak), (ib + i, -ck)], am / w);
            }
        }
    }
    let nnon = a.rhs.len() - nzero;
    let mut ncones = 0;
    for i in (0..=n).filter(|&i| !at_rest(i)) {
        // (b + 1, 2c, b - 1) in the cone: c^2 <= b.
        a.row(&[(ib + i, -1.0)], 1.0);
        a.row(&[(ic + i, -2.0)], 0.0);
        a.row(&[(ib + i, -1.0)], -1.0);
        ncones += 1;
    }
    for i in 0..n {
        // (c + c' + d, 2, c + c' - d) in the cone: d (c + c') >= 1.
        a.row(&[(ic + i, -1.0), (ic + i + 1, -1.0), (id + i, -1.0)], 0.0);
        a.row(&[], 2.0);
        a.row(&[(ic + i, -1.0), (ic + i + 1, -1.0), (id + i, 1.0)], 0.0);
    }
    let mut cones = vec![
        SupportedConeT::ZeroConeT(nzero),
        SupportedConeT::NonnegativeConeT(nnon),
    ];
    cones.extend((0..ncones + n).map(|_| SupportedConeT::SecondOrderConeT(3)));
    let p = CscMatrix::zeros((nvar, nvar));
    let (x, info) = run(ConvexProblem::TimeOptimalSocp, p, q, a, cones)?;
    let b = (0..=n).map(|i| x[ib + i] * scale);
    Ok((restore(b, stages, (start, end)), info))
}

/// Node times of the minimal-warp law: closest to `desired` (node times of the desired
/// schedule) under `min_dt[i]`, the least duration of segment `i`.
pub(crate) fn minimal_warp_qp(
    desired: &[f64],
    min_dt: &[f64],
    smoothness: f64,
) -> Result<(Vec<f64>, SolverInfo)> {
    let n = min_dt.len();
    let nvar = n + 1;
    // P = 2 (I + lambda D^T D), upper triangle only (Clarabel ignores the lower one).
    let mut pr = vec![];
    let mut pc = vec![];
    let mut pv = vec![];
    let mut q = vec![0.0; nvar];
    for i in 0..nvar {
        let deg = (i > 0) as usize + (i < n) as usize;
        pr.push(i);
        pc.push(i);
        pv.push(2.0 * (1.0 + smoothness * deg as f64));
        if i < n {
            pr.push(i);
            pc.push(i + 1);
            pv.push(-2.0 * smoothness);
        }
        q[i] = -2.0 * desired[i];
    }
    if smoothness > 0.0 {
        for i in 0..n {
            let dt = desired[i + 1] - desired[i];
            // -2 lambda D^T (D t): +dt on tau_{i+1}, -dt on tau_i.
            q[i + 1] -= 2.0 * smoothness * dt;
            q[i] += 2.0 * smoothness * dt;
        }
    }
    let p = CscMatrix::new_from_triplets(nvar, nvar, pr, pc, pv);
    let mut a = Builder::default();
    a.row(&[(0, 1.0)], 0.0);
    for (i, &dt) in min_dt.iter().enumerate() {
        a.row(&[(i, 1.0), (i + 1, -1.0)], -dt);
    }
    let cones = vec![
        SupportedConeT::ZeroConeT(1),
        SupportedConeT::NonnegativeConeT(n),
    ];
    let (mut tau, info) = run(ConvexProblem::MinimalWarpQp, p, q, a, cones)?;
    // Interior-point solutions meet the constraints to the solver's tolerance; make the
    // segment durations exact so no segment is faster than its limit.
    tau[0] = 0.0;
    for i in 0..n {
        tau[i + 1] = tau[i + 1].max(tau[i] + min_dt[i]);
    }
    Ok((tau, info))
}

/// Most QPs of the minimal warp under an acceleration limit.
const MAX_WARP_ROUNDS: usize = 40;

/// Relative decrease of the objective below which the sequence stops.
const WARP_DECREASE: f64 = 1e-6;

/// Resolution of the node times, relative to the desired duration: a decrease of the
/// objective below $(N + 1)$ times its square is below what the QPs resolve (an admissible
/// desired law leaves an objective of that order, whose relative decreases never end).
const WARP_TIME_RESOLUTION: f64 = 1e-8;

/// Levenberg damping of the Gauss-Newton steps, relative to each node's sensitivity.
const GN_DAMPING: f64 = 1e-3;

/// The minimal-warp problem under an acceleration limit: node stages and distances, the
/// limit, the fixed ends, and the desired schedule (node times, segment middles and the
/// smoothness weight).
#[derive(Clone, Copy)]
pub(crate) struct WarpProblem<'a, const R: usize> {
    pub stages: &'a [Stage<R>],
    pub sigma: &'a [f64],
    pub accel: f64,
    pub ends: Ends,
    pub desired: Desired<'a>,
}

/// Squared node speeds of the minimal-warp law under an acceleration limit: the Gauss-Newton
/// sequence of the module docs from `initial` (positive where the speed may be), with
/// `fastest` (the time-optimal law, admissible) as the fallback first point.
pub(crate) fn minimal_warp_accel<const R: usize>(
    problem: WarpProblem<'_, R>,
    (initial, fastest): (&[f64], &[f64]),
    notes: &mut Vec<Warning>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let clock = Instant::now();
    let WarpProblem { sigma, desired, .. } = problem;
    let round = |bar: &[f64]| problem.round(bar);
    // The start need not be admissible (desired speeds clipped to the fastest law may break an
    // acceleration row): it is only the first linearisation point. The first QP's answer is
    // admissible, and from it every step stays so. Should that QP fail, the fastest law (an
    // admissible point) is the linearisation point instead.
    let (mut b, info) = round(initial).or_else(|_| round(fastest))?;
    let mut best = law_objective(&b, sigma, desired);
    let times = desired.times;
    let duration = times[times.len() - 1].abs().max(f64::MIN_POSITIVE);
    let resolution = times.len() as f64 * (WARP_TIME_RESOLUTION * duration).powi(2);
    let mut iterations = info.iterations;
    let mut status = info.status;
    // Whether the sequence stopped for a reason of its own rather than at the round limit,
    // and its last relative decrease (for the warning when it did not).
    let mut settled = false;
    let mut last_decrease = f64::NAN;
    for _ in 1..MAX_WARP_ROUNDS {
        let (cand, info) = match round(&b) {
            Ok(r) => r,
            Err(e) => {
                // The current law is admissible and better than every earlier one: keep it.
                notes.push(Warning::WarpQpFailed {
                    reason: e.to_string(),
                });
                status = SolveStatus::AlmostSolved;
                settled = true;
                break;
            }
        };
        iterations += info.iterations;
        // The constraint set is convex: every point between two admissible laws is one.
        let mut step = 1.0;
        let mut next = cand.clone();
        let mut f = law_objective(&next, sigma, desired);
        while !(f < best) && step > 1.0 / 64.0 {
            step *= 0.5;
            next = b
                .iter()
                .zip(&cand)
                .map(|(x, y)| x + step * (y - x))
                .collect();
            f = law_objective(&next, sigma, desired);
        }
        if !(f < best) {
            // No step along the QP's direction improves: the sequence has settled.
            settled = true;
            break;
        }
        if info.status == SolveStatus::AlmostSolved {
            status = SolveStatus::AlmostSolved;
        }
        let decrease = best - f;
        last_decrease = decrease / f.max(f64::MIN_POSITIVE);
        b = next;
        best = f;
        if decrease <= WARP_DECREASE * f + resolution {
            settled = true;
            break;
        }
    }
    if !settled {
        notes.push(Warning::WarpNotSettled {
            rounds: MAX_WARP_ROUNDS,
            last_decrease,
        });
        status = SolveStatus::AlmostSolved;
    }
    Ok((
        b,
        SolverInfo {
            status,
            iterations,
            seconds: clock.elapsed().as_secs_f64(),
        },
    ))
}

/// One Gauss-Newton QP: the node times, segment durations and pace deviations linearised at
/// `bar`, under the
/// exact (linear) constraints, with a light damping. Its variables are the step
/// $\delta = b - \bar b$ and the deviations $E_k = L_k - t_k$ themselves, so that the solver's
/// tolerances act on the quantities that are small at the answer.
impl<const R: usize> WarpProblem<'_, R> {
    /// One Gauss-Newton round about `bar`: the QP of the module docs, and its squared speeds.
    fn round(&self, bar: &[f64]) -> Result<(Vec<f64>, SolverInfo)> {
        let WarpProblem {
            stages,
            sigma,
            accel,
            ends: (start, end),
            desired:
                Desired {
                    times: desired,
                    smoothness,
                    ..
                },
        } = *self;
        let n = stages.len() - 1;
        let smooth = smoothness > 0.0;
        // The steps, the node deviations, the pace deviations and the smoothness residuals.
        let (ib, ie, ip, ir) = (0, n + 1, 2 * n + 2, 3 * n + 2);
        let nvar = if smooth { 4 * n + 2 } else { 3 * n + 2 };
        let floor = 1e-12 * bar.iter().copied().fold(0.0, f64::max).max(1e-300);
        let values = fixed_speeds(stages, (start, end));
        let fixed = |i: usize| values[i].is_some();
        let mut zero = Builder::default();
        zero.row(&[(ie, 1.0)], -desired[0]);
        let mut weight = vec![0.0; n + 1];
        for i in 0..n {
            let delta = sigma[i + 1] - sigma[i];
            let (x, y) = (bar[i].max(floor), bar[i + 1].max(floor));
            let (rx, ry) = (x.sqrt(), y.sqrt());
            let h = 2.0 * delta / (rx + ry);
            // dh/dx = -delta / (sqrt(x) (sqrt(x) + sqrt(y))^2), and the same in y.
            let gx = if fixed(i) {
                0.0
            } else {
                -delta / (rx * (rx + ry).powi(2))
            };
            let gy = if fixed(i + 1) {
                0.0
            } else {
                -delta / (ry * (rx + ry).powi(2))
            };
            weight[i] += gx * gx;
            weight[i + 1] += gy * gy;
            let excess = h - (desired[i + 1] - desired[i]);
            zero.row(
                &[
                    (ie + i + 1, 1.0),
                    (ie + i, -1.0),
                    (ib + i, -gx),
                    (ib + i + 1, -gy),
                ],
                excess,
            );
            if smooth {
                zero.row(&[(ir + i, 1.0), (ib + i, -gx), (ib + i + 1, -gy)], excess);
            }
            // The pace deviation, linearised: P_i = d_i(bar) + grad d_i . step - the
            // schedule's.
            let (d, dx, dy, ..) = pace(bar[i], bar[i + 1], delta);
            let (dx, dy) = (
                if fixed(i) { 0.0 } else { dx },
                if fixed(i + 1) { 0.0 } else { dy },
            );
            zero.row(
                &[(ip + i, 1.0), (ib + i, -dx), (ib + i + 1, -dy)],
                d - self.desired.schedule_pace(i),
            );
        }
        for (i, v) in values.iter().enumerate() {
            if let Some(v) = v {
                zero.row(&[(ib + i, 1.0)], v - bar[i]);
            }
        }
        let nzero = zero.rhs.len();
        let mut a = zero;
        for (i, st) in stages.iter().enumerate() {
            if !fixed(i) {
                a.row(&[(ib + i, 1.0)], st.b_max - bar[i]);
                a.row(&[(ib + i, -1.0)], bar[i]);
            }
            if i < n {
                let am = accel * st.accel_scale;
                let delta = sigma[i + 1] - sigma[i];
                for k in 0..st.rows {
                    // a_i = (b_{i+1} - b_i) / (2 delta); the row on b = bar + step.
                    // Divided by its largest coefficient, as in the SOCP.
                    let (ak, ck) = (st.a[k] / (2.0 * delta), st.c[k]);
                    let w = ak.abs().max((ck - ak).abs()).max(f64::MIN_POSITIVE);
                    let (ak, ck, am) = (ak / w, ck / w, am / w);
                    let now = ak * bar[i + 1] + (ck - ak) * bar[i];
                    a.row(&[(ib + i + 1, ak), (ib + i, ck - ak)], am - now);
                    a.row(&[(ib + i + 1, -ak), (ib + i, ak - ck)], am + now);
                }
            }
        }
        let nnon = a.rhs.len() - nzero;
        let cones = vec![
            SupportedConeT::ZeroConeT(nzero),
            SupportedConeT::NonnegativeConeT(nnon),
        ];
        // sum E^2 + smoothness sum r^2 + damping sum w step^2, w the squared sensitivity of the
        // times to each b (the scale of its step).
        let mut diag = vec![];
        for (i, w) in weight.iter().enumerate() {
            diag.push((ib + i, 2.0 * GN_DAMPING * w));
        }
        for i in 0..=n {
            diag.push((ie + i, 2.0));
        }
        for i in 0..n {
            diag.push((ip + i, 2.0));
        }
        if smooth {
            for i in 0..n {
                diag.push((ir + i, 2.0 * smoothness));
            }
        }
        let (pi, pv): (Vec<usize>, Vec<f64>) = diag.into_iter().unzip();
        let p = CscMatrix::new_from_triplets(nvar, nvar, pi.clone(), pi, pv);
        let q = vec![0.0; nvar];
        let (x, info) = run(ConvexProblem::MinimalWarpGaussNewton, p, q, a, cones)?;
        let b = (0..=n).map(|i| bar[i] + x[ib + i]);
        Ok((restore(b, stages, (start, end)), info))
    }
}
