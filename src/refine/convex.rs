//! The convex programs on Clarabel: the time-optimal SOCP of Verscheure et al. (the
//! independent reference for the reachability pass) and the minimal-warp QP.
//!
//! **SOCP.** Variables $b_i$ ($N+1$), $a_i$ ($N$), $c_i$ ($N+1$), $d_i$ ($N$):
//! $$\min \sum_i 2\Delta_i d_i \quad\text{s.t.}\quad b_{i+1} - b_i = 2\Delta_i a_i,\;
//! 0 \le b_i \le \bar b_i,\; |q'_k a_i + q''_k b_i| \le A,\;
//! c_i^2 \le b_i,\; d_i (c_i + c_{i+1}) \ge 1,$$
//! the last two as rotated second-order cones $\|(2c_i, b_i - 1)\| \le b_i + 1$ and
//! $\|(2, c_i + c_{i+1} - d_i)\| \le c_i + c_{i+1} + d_i$. At the optimum
//! $d_i = 1/(\sqrt{b_i} + \sqrt{b_{i+1}})$, so the objective is the duration.
//!
//! **QP.** Node times $\tau_i$ with $\tau_0 = 0$:
//! $$\min \sum_i (\tau_i - t_i)^2 + \lambda \sum_i \big((\tau_{i+1} - \tau_i) - (t_{i+1} - t_i)\big)^2
//! \quad\text{s.t.}\quad \tau_{i+1} - \tau_i \ge \Delta_i / \bar v_i,$$
//! with $\bar v_i$ the smallest admissible speed on segment $i$ (dense resampling), so a
//! constant speed per segment respects the wheel limit everywhere on it.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::problem::Stage;
use super::{SolveStatus, SolverInfo};
use crate::error::{Error, Result};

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
    problem: &'static str,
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
            status: "invalid settings".into(),
            iterations: 0,
        })?;
    let start = Instant::now();
    let mut solver =
        DefaultSolver::new(&p, &q, &amat, &a.rhs, &cones, settings).map_err(|e| Error::Solver {
            problem,
            status: format!("setup failed: {e}"),
            iterations: 0,
        })?;
    solver.solve();
    let sol = &solver.solution;
    let status = match sol.status {
        SolverStatus::Solved => SolveStatus::Solved,
        SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
        other => {
            return Err(Error::Solver {
                problem,
                status: format!("{other:?}"),
                iterations: sol.iterations,
            })
        }
    };
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(Error::Solver {
            problem,
            status: "non-finite solution".into(),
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
pub(crate) fn time_optimal_socp(
    stages: &[Stage],
    sigma: &[f64],
    accel: Option<f64>,
    start: Option<f64>,
    end: Option<f64>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let n = stages.len() - 1;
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
    if let Some(b0) = start {
        zero.row(&[(ib, 1.0)], b0);
    }
    if let Some(bn) = end {
        zero.row(&[(ib + n, 1.0)], bn);
    }
    let nzero = zero.rhs.len();
    let mut a = zero;
    for (i, st) in stages.iter().enumerate() {
        a.row(&[(ib + i, 1.0)], st.b_max);
        a.row(&[(ib + i, -1.0)], 0.0);
        if let (Some(am), true) = (accel, i < n) {
            let am = am * st.accel_scale;
            for k in 0..st.rows {
                a.row(&[(ia + i, st.a[k]), (ib + i, st.c[k])], am);
                a.row(&[(ia + i, -st.a[k]), (ib + i, -st.c[k])], am);
            }
        }
    }
    let nnon = a.rhs.len() - nzero;
    for i in 0..=n {
        // (b + 1, 2c, b - 1) in the cone: c^2 <= b.
        a.row(&[(ib + i, -1.0)], 1.0);
        a.row(&[(ic + i, -2.0)], 0.0);
        a.row(&[(ib + i, -1.0)], -1.0);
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
    cones.extend((0..2 * n + 1).map(|_| SupportedConeT::SecondOrderConeT(3)));
    let p = CscMatrix::zeros((nvar, nvar));
    let (x, info) = run("time-optimal SOCP", p, q, a, cones)?;
    // The interior point meets the bounds to its tolerance only: fixed ends and speed bounds
    // are restored exactly (a law that should end at rest does).
    let mut b: Vec<f64> = (0..=n)
        .map(|i| x[ib + i].clamp(0.0, stages[i].b_max))
        .collect();
    if let Some(b0) = start {
        b[0] = b0;
    }
    if let Some(bn) = end {
        b[n] = bn;
    }
    Ok((b, info))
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
    let (mut tau, info) = run("minimal-warp QP", p, q, a, cones)?;
    // Interior-point solutions meet the constraints to the solver's tolerance; make the
    // segment durations exact so no segment is faster than its limit.
    tau[0] = 0.0;
    for i in 0..n {
        tau[i + 1] = tau[i + 1].max(tau[i] + min_dt[i]);
    }
    Ok((tau, info))
}
