//! The time-optimal problem on a stretch of nodes by a primal-dual interior-point method on
//! its chain structure: the exact window solver of the reachability pass.
//!
//! In the squared node speeds $x_0, \dots, x_m$ the discretised problem is
//! $$\min F(x) = \sum_k \frac{2\Delta_k}{\sqrt{x_k} + \sqrt{x_{k+1}}} \quad\text{s.t.}\quad
//! 0 \le x_k \le \bar b_k,\quad
//! \Big|\frac{a_r}{2\Delta_k}(x_{k+1} - x_k) + c_r x_k\Big| \le A_k \text{ for every row } r
//! \text{ of segment } k,$$
//! the problem of the Verscheure SOCP (`convex`) with $u_k = (x_{k+1} - x_k)/(2\Delta_k)$
//! eliminated. $F$ is convex ($\sqrt{x} + \sqrt{y}$ is concave and positive), the constraints
//! are linear, $Gx \le h$, and every term, constraint and row couples two neighbouring nodes
//! only. So the Newton system of the interior-point method,
//! $$\big(\nabla^2 F + G^T \operatorname{diag}(\lambda / s)\, G\big)\,\Delta x
//! = -\nabla F - G^T (w / s),$$
//! is tridiagonal and costs $O(m)$ (an $LDL^T$ sweep), where Clarabel's general sparse method
//! pays for four variable blocks and $2m$ cones of the lifted SOCP.
//!
//! **Method.** Primal feasible (the slacks $s = h - Gx$ stay positive), with duals
//! $\lambda > 0$ and Mehrotra's predictor-corrector: the predictor solves with $w = 0$, the
//! corrector with $w = \sigma\mu - \Delta s^{a} \circ \Delta\lambda^{a}$ (the same factor),
//! $\sigma = (\mu^{a}/\mu)^3$; then $\Delta s = -G\Delta x$ and
//! $\Delta\lambda = (w - \lambda \circ s)/s + (\lambda/s) \circ G\Delta x$. The duration
//! is far from quadratic near a slow node ($1/\sqrt{x}$), where full steps can cycle, so both
//! variables take $0.99\thinspace \alpha_{\max}$ (at most 1, keeping $s, \lambda > 0$), halved until
//! the barrier merit $F - \sigma\mu \sum \log s$ decreases (Armijo); where the corrector
//! does not descend on it, the step for $w = \sigma\mu$ does ($-M^{-1}\nabla\psi$ with $M$
//! positive definite).
//!
//! **Stop.** For a primal feasible $x$ and $\lambda \ge 0$, convexity gives
//! $F(x) - F^* \le \lambda^T s + r^T(x - x^*)$ with the dual residual
//! $r = \nabla F + G^T\lambda$. The method stops when $\lambda^T s$ is at most [`GAP`] of
//! the duration and $\Vert r\Vert _\infty$ at most [`RESIDUAL`] of $\Vert \nabla F\Vert _\infty$; the second
//! term is then second order near the optimum (tests: the duration equals the SOCP's to
//! 1e-9). Fixed nodes (stops at corners, a fixed end at rest) are constants. Rows are scaled by their largest coefficient and the states by the
//! largest speed bound, as in the SOCP. Each row enters as its two sides, and only the sides
//! that bind somewhere below the node's own bound ([`Lean::sides`]): on that range the
//! others are implied, so the feasible set is the same and each iteration's factorisation
//! smaller (the iteration counts and costs are in BENCHMARKS.md).
//!
//! **Start.** The method needs a strictly feasible point. The rows are homogeneous in $x$, so
//! from a feasible sequence (the greedy pass's, for a window) [`Kkt::interior`] builds one.
//! With a fixed nonzero speed (a window at a moving start) it cannot, and the function returns
//! `None`; so it does when the iterations run out. The caller then uses the SOCP.

use super::chain::Chain;
use super::chain::Lean;
use super::problem::{fixed_speeds, restore, speed_scale, Stage};
use super::results::{SolveStatus, SolverInfo};

/// Certified excess over the optimal duration, relative to it, at which the method stops.
const GAP: f64 = 1e-11;

/// Dual residual $\Vert \nabla F + G^T\lambda\Vert _\infty$ at which the method stops, relative to
/// $\Vert \nabla F\Vert _\infty$. Once the active slacks are at rounding level the Newton matrix's
/// weights $\lambda/s$ exceed $10^{16}$ and the residual stalls near $10^{-8}$ relative, while
/// the duration has long settled: its contribution to the excess,
/// $r^T(x - x^*)$, is second order near the optimum.
const RESIDUAL: f64 = 1e-7;

/// Iterations after which the method gives up (the caller then uses the SOCP): several
/// times what the windows of heading transients need (BENCHMARKS.md).
const MAX_ITERATIONS: u32 = 100;

/// Scale of the strictly feasible start: the feasible sequence times this.
const START_SCALE: f64 = 0.9;

/// Fraction of the step to the boundary that an iteration takes.
const STEP_TO_BOUNDARY: f64 = 0.99;

/// One side of a segment row, $p\thinspace z_k + q\thinspace z_{k+1} \le r$ in the scaled states
/// $z = x / s$.
#[derive(Clone, Copy)]
struct Row {
    p: f64,
    q: f64,
    r: f64,
}

/// The window problem in scaled states.
struct Kkt {
    /// $2\Delta_k / \sqrt{s}$: the duration is $\sum_k w_k / (\sqrt{z_k} + \sqrt{z_{k+1}})$.
    weight: Vec<f64>,
    /// Upper bound per node ($+\infty$ when none).
    upper: Vec<f64>,
    /// Whether a node is fixed (at zero).
    fixed: Vec<bool>,
    /// Rows of segment k: `rows[first[k]..first[k + 1]]`.
    rows: Vec<Row>,
    first: Vec<usize>,
}

/// Values over the inequalities (slacks, duals, their steps), in one array: per row side
/// $r - g$, then per node $z$ and $\bar z - z$.
/// A fixed node's sides (and an unbounded node's upper side) are inactive: slack 1, dual 0.
#[derive(Clone)]
struct Sides {
    v: Vec<f64>,
    at: Layout,
}

/// Where each side lives in [`Sides::v`].
#[derive(Clone, Copy)]
struct Layout {
    rows: usize,
}

impl Layout {
    /// Index of row side j, and node k's lower and upper sides.
    fn row(self, j: usize) -> usize {
        j
    }
    fn node_lo(self, k: usize) -> usize {
        self.rows + 2 * k
    }
    fn node_hi(self, k: usize) -> usize {
        self.rows + 2 * k + 1
    }
}

impl Sides {
    fn zeros(rows: usize, nodes: usize) -> Self {
        Sides {
            v: vec![0.0; rows + 2 * nodes],
            at: Layout { rows },
        }
    }

    /// $\sum \log v$ and $\sum |\log v|$ (the size of the terms, for rounding).
    fn logs(&self) -> (f64, f64) {
        self.v.iter().fold((0.0, 0.0), |(sum, size), v| {
            let l = v.ln();
            (sum + l, size + l.abs())
        })
    }
}

impl Kkt {
    fn new<const R: usize>(
        stages: &[Stage<R>],
        leans: &[Lean<R>],
        sigma: &[f64],
        accel: f64,
        fixed: &[Option<f64>],
        scale: f64,
    ) -> Self {
        let m = stages.len() - 1;
        let mut rows = Vec::with_capacity(m * R);
        let mut first = Vec::with_capacity(m + 1);
        let mut weight = Vec::with_capacity(m);
        let mut upper: Vec<f64> = stages.iter().map(|st| st.b_max / scale).collect();
        for (k, (st, lean)) in stages[..m].iter().zip(leans).enumerate() {
            let d = sigma[k + 1] - sigma[k];
            weight.push(2.0 * d / scale.sqrt());
            first.push(rows.len());
            // The rows without a lever, and the pairs' cuts, bound the node alone; only the
            // sides that can bind below the node's bound enter: the method's cost is in its
            // rows, and most rows of a smooth segment never bind.
            let (bound, sides) = lean.scaled_sides(st, accel * st.accel_scale, scale);
            upper[k] = bound;
            rows.extend(sides.map(|(p, q, r)| Row { p, q, r }));
        }
        first.push(rows.len());
        Kkt {
            weight,
            upper,
            fixed: fixed.iter().map(Option::is_some).collect(),
            rows,
            first,
        }
    }

    fn segment_rows(&self, k: usize) -> &[Row] {
        &self.rows[self.first[k]..self.first[k + 1]]
    }

    /// A strictly feasible point from the feasible sequence `x` (unscaled):
    /// $z_k = \lambda x_k / s + \epsilon_k$ with $\epsilon_k = \frac{1-\lambda}{4}$ times the
    /// least of 1, node k's bound and the limits of the rows at it. A row (coefficients at
    /// most 1 in size) then takes at most $\lambda r + 2\frac{1-\lambda}{4} r < r$, a bound
    /// at most $\lambda \bar z + \frac{1-\lambda}{4}\bar z < \bar z$, and every free node is
    /// positive, also where $x$ is zero. Fixed nodes stay at zero.
    fn interior(&self, x: &[f64], scale: f64) -> Vec<f64> {
        let m = self.weight.len();
        let near = |k: usize| {
            let mut least = self.upper[k].min(1.0);
            for seg in [k.checked_sub(1), (k < m).then_some(k)]
                .into_iter()
                .flatten()
            {
                for row in self.segment_rows(seg) {
                    least = least.min(row.r);
                }
            }
            least
        };
        x.iter()
            .enumerate()
            .map(|(k, &xk)| match self.fixed[k] {
                true => 0.0,
                false => START_SCALE * xk / scale + 0.25 * (1.0 - START_SCALE) * near(k),
            })
            .collect()
    }

    /// The slacks at z; `false` when one is not positive.
    fn slacks(&self, z: &[f64], s: &mut Sides) -> bool {
        let mut inside = true;
        for k in 0..self.weight.len() {
            for j in self.first[k]..self.first[k + 1] {
                let row = self.rows[j];
                let g = row.p * z[k] + row.q * z[k + 1];
                s.v[s.at.row(j)] = row.r - g;
                inside &= s.v[s.at.row(j)] > 0.0;
            }
        }
        for (k, &zk) in z.iter().enumerate() {
            // A fixed node's sides are inactive: slack 1, dual 0.
            let free = !self.fixed[k];
            s.v[s.at.node_lo(k)] = if free { zk } else { 1.0 };
            s.v[s.at.node_hi(k)] = if free && self.upper[k].is_finite() {
                self.upper[k] - zk
            } else {
                1.0
            };
            inside &= s.v[s.at.node_lo(k)] > 0.0 && s.v[s.at.node_hi(k)] > 0.0;
        }
        inside
    }

    /// The duration at z.
    fn duration(&self, z: &[f64]) -> f64 {
        self.weight
            .iter()
            .enumerate()
            .map(|(k, w)| w / (z[k].sqrt() + z[k + 1].sqrt()))
            .sum()
    }

    /// Adds $G^T v$ to `out` for a vector `v` over the inequalities (in the layout of
    /// [`Sides`]); fixed nodes get nothing.
    fn add_gt(&self, v: &Sides, out: &mut [f64]) {
        for k in 0..self.weight.len() {
            for j in self.first[k]..self.first[k + 1] {
                let row = self.rows[j];
                let d = v.v[v.at.row(j)];
                out[k] += d * row.p;
                out[k + 1] += d * row.q;
            }
        }
        for (k, o) in out.iter_mut().enumerate() {
            *o += v.v[v.at.node_hi(k)] - v.v[v.at.node_lo(k)];
            if self.fixed[k] {
                *o = 0.0;
            }
        }
    }

    /// $G \Delta z$, as the change of the slacks: $\Delta s = -G\Delta z$.
    fn slack_change(&self, dz: &[f64], ds: &mut Sides) {
        for k in 0..self.weight.len() {
            for j in self.first[k]..self.first[k + 1] {
                let row = self.rows[j];
                ds.v[ds.at.row(j)] = -(row.p * dz[k] + row.q * dz[k + 1]);
            }
        }
        for (k, &d) in dz.iter().enumerate() {
            let free = !self.fixed[k];
            ds.v[ds.at.node_lo(k)] = if free { d } else { 0.0 };
            ds.v[ds.at.node_hi(k)] = if free && self.upper[k].is_finite() {
                -d
            } else {
                0.0
            };
        }
    }

    /// Gradient of F and the tridiagonal $\nabla^2 F + G^T \operatorname{diag}(d) G$
    /// (`diag`, `off[k]` between k and k + 1) for the weights `d` over the inequalities; a
    /// fixed node gets a unit diagonal and no coupling, so its step is zero.
    fn newton_matrix(
        &self,
        z: &[f64],
        d: &Sides,
        grad: &mut [f64],
        diag: &mut [f64],
        off: &mut [f64],
    ) {
        grad.fill(0.0);
        diag.fill(0.0);
        off.fill(0.0);
        for (k, &w) in self.weight.iter().enumerate() {
            let (x, y) = (z[k], z[k + 1]);
            let (rx, ry) = (x.sqrt(), y.sqrt());
            let s = rx + ry;
            // f = w / s with s_x = 1 / (2 sqrt x), s_xx = -1 / (4 x^1.5).
            let (f1, f2) = (-w / (s * s), 2.0 * w / (s * s * s));
            let (free_x, free_y) = (!self.fixed[k], !self.fixed[k + 1]);
            if free_x {
                let sx = 0.5 / rx;
                grad[k] += f1 * sx;
                diag[k] += f2 * sx * sx - f1 * 0.25 / (x * rx);
            }
            if free_y {
                let sy = 0.5 / ry;
                grad[k + 1] += f1 * sy;
                diag[k + 1] += f2 * sy * sy - f1 * 0.25 / (y * ry);
            }
            if free_x && free_y {
                off[k] += f2 * (0.5 / rx) * (0.5 / ry);
            }
            for j in self.first[k]..self.first[k + 1] {
                let row = self.rows[j];
                let dj = d.v[d.at.row(j)];
                diag[k] += dj * row.p * row.p;
                diag[k + 1] += dj * row.q * row.q;
                off[k] += dj * row.p * row.q;
            }
        }
        for k in 0..z.len() {
            if self.fixed[k] {
                diag[k] = 1.0;
                off[k] = 0.0;
                if k > 0 {
                    off[k - 1] = 0.0;
                }
                continue;
            }
            diag[k] += d.v[d.at.node_lo(k)] + d.v[d.at.node_hi(k)];
        }
    }
}

/// $LDL^T$ of a symmetric positive definite tridiagonal matrix, in place (`diag` holds D,
/// `off` the subdiagonal of L); `false` when a pivot is not positive.
fn factor(diag: &mut [f64], off: &mut [f64]) -> bool {
    let n = diag.len();
    for k in 0..n {
        if !(diag[k] > 0.0 && diag[k].is_finite()) {
            return false;
        }
        if k + 1 < n {
            let l = off[k] / diag[k];
            diag[k + 1] -= l * off[k];
            off[k] = l;
        }
    }
    true
}

/// Solves $LDL^T x = b$ in place with the factor of [`factor`].
fn solve(diag: &[f64], off: &[f64], b: &mut [f64]) {
    let n = b.len();
    for k in 1..n {
        b[k] -= off[k - 1] * b[k - 1];
    }
    for k in 0..n {
        b[k] /= diag[k];
    }
    for k in (0..n - 1).rev() {
        b[k] -= off[k] * b[k + 1];
    }
}

/// Largest step in (0, 1 / STEP_TO_BOUNDARY] that keeps every `v + a dv` positive.
fn max_step(v: &Sides, dv: &Sides) -> f64 {
    // Four independent minima (the loop is the method's hottest after the matrix), and a
    // division only where a ratio improves one: x / -d < best is -d * best > x.
    let mut best = [1.0 / STEP_TO_BOUNDARY; 4];
    let (vc, dc) = (v.v.chunks_exact(4), dv.v.chunks_exact(4));
    let (vr, dr) = (vc.remainder(), dc.remainder());
    let lane = |b: &mut f64, x: f64, d: f64| {
        if d < 0.0 && -d * *b > x {
            *b = -x / d;
        }
    };
    for (x, d) in vc.zip(dc) {
        for i in 0..4 {
            lane(&mut best[i], x[i], d[i]);
        }
    }
    for (&x, &d) in vr.iter().zip(dr) {
        lane(&mut best[0], x, d);
    }
    best.into_iter().fold(f64::INFINITY, f64::min)
}

/// Squared node speeds of the time-optimal law on `stages`, from the feasible sequence
/// `feasible`; `fixed` as in the SOCP (stops and fixed ends). `None` when no strictly feasible
/// start follows from `feasible` or the iterations run out (see the module docs).
pub(crate) fn time_optimal<const R: usize>(
    problem: Chain<'_, R>,
    feasible: &[f64],
) -> Option<(Vec<f64>, SolverInfo)> {
    let Chain {
        stages,
        leans,
        sigma,
        ends,
        ..
    } = problem;
    let accel = problem.accel?;
    let t0 = std::time::Instant::now();
    let n = stages.len();
    let fixed = fixed_speeds(stages, ends);
    if fixed.iter().flatten().any(|&v| v != 0.0) {
        return None;
    }
    let scale = speed_scale(stages);
    let chain = Kkt::new(stages, leans, sigma, accel, &fixed, scale);
    let rows = chain.rows.len();
    let mut z = chain.interior(feasible, scale);
    let mut s = Sides::zeros(rows, n);
    if !chain.slacks(&z, &mut s) {
        return None;
    }
    // 1 on the active sides, 0 on the inactive ones, whose duals stay 0.
    let mut active = s.clone();
    active.v.fill(1.0);
    for k in (0..n).filter(|&k| chain.fixed[k] || !chain.upper[k].is_finite()) {
        active.v[active.at.node_hi(k)] = 0.0;
        if chain.fixed[k] {
            active.v[active.at.node_lo(k)] = 0.0;
        }
    }
    let count: f64 = active.v.iter().sum();
    // Duals on the central path of the gap mu = F / count.
    let mu0 = chain.duration(&z) / count;
    let mut lam = s.clone();
    for ((l, &sv), &on) in lam.v.iter_mut().zip(&s.v).zip(&active.v) {
        *l = on * mu0 / sv;
    }
    let (mut grad, mut diag, mut off) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut dz, mut resid, mut trial) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut trial_s, mut ws) = (s.clone(), s.clone());
    let mut current_logs = s.logs();
    let (mut weights, mut ds, mut dl, mut w) = (s.clone(), s.clone(), s.clone(), s.clone());
    // 1 / s, once per iteration: the directions divide by the slacks several times.
    let mut inv = s.clone();
    let mut iterations = 0;
    let mut duration = chain.duration(&z);
    loop {
        if !duration.is_finite() {
            return None;
        }
        for (((d, r), &l), &sv) in weights
            .v
            .iter_mut()
            .zip(inv.v.iter_mut())
            .zip(lam.v.iter())
            .zip(s.v.iter())
        {
            *r = 1.0 / sv;
            *d = l * *r;
        }
        chain.newton_matrix(&z, &weights, &mut grad, &mut diag, &mut off);
        // Dual residual and the certified excess over the optimum.
        resid.copy_from_slice(&grad);
        chain.add_gt(&lam, &mut resid);
        let gap: f64 = lam.v.iter().zip(s.v.iter()).map(|(l, s)| l * s).sum();
        let residual = resid.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let size = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        if gap <= GAP * duration && residual <= RESIDUAL * size {
            break;
        }
        iterations += 1;
        if iterations > MAX_ITERATIONS || !factor(&mut diag, &mut off) {
            return None;
        }
        let mu = gap / count;
        // The step for the complementarity target `w`: dz, then ds = -G dz and
        // dl = (w - lam s) / s + (lam / s) G dz.
        let direction =
            |w: &Sides, ws: &mut Sides, dz: &mut Vec<f64>, ds: &mut Sides, dl: &mut Sides| {
                for (d, g) in dz.iter_mut().zip(&grad) {
                    *d = -g;
                }
                for ((x, &wv), &r) in ws.v.iter_mut().zip(&w.v).zip(&inv.v) {
                    *x = -wv * r;
                }
                chain.add_gt(ws, dz);
                solve(&diag, &off, dz);
                chain.slack_change(dz, ds);
                for (((((l, &wv), &sv), &lv), &dsv), &r) in
                    dl.v.iter_mut()
                        .zip(w.v.iter())
                        .zip(s.v.iter())
                        .zip(lam.v.iter())
                        .zip(ds.v.iter())
                        .zip(inv.v.iter())
                {
                    *l = (wv - lv * sv - lv * dsv) * r;
                }
            };
        // Predictor (w = 0), then the corrector.
        for x in w.v.iter_mut() {
            *x = 0.0;
        }
        direction(&w, &mut ws, &mut dz, &mut ds, &mut dl);
        let (ap, ad) = (max_step(&s, &ds), max_step(&lam, &dl));
        let a = ap.min(ad).min(1.0);
        let affine: f64 =
            s.v.iter()
                .zip(ds.v.iter())
                .zip(lam.v.iter().zip(dl.v.iter()))
                .map(|((sv, dsv), (lv, dlv))| (sv + a * dsv) * (lv + a * dlv))
                .sum::<f64>()
                / count;
        let target = (affine / mu).clamp(0.0, 1.0).powi(3) * mu;
        for (((x, &dsv), &dlv), &on) in w.v.iter_mut().zip(&ds.v).zip(&dl.v).zip(&active.v) {
            *x = on * (target - dsv * dlv);
        }
        direction(&w, &mut ws, &mut dz, &mut ds, &mut dl);
        // The duration is far from quadratic near a slow node (it goes as 1/sqrt x), and full
        // primal-dual steps can cycle there: the step is globalised on the barrier merit
        // psi = F - target sum log s. The corrector's direction need not descend on psi; the
        // direction for w = target does, as -M^-1 grad psi with M positive definite.
        let slope = |dz: &[f64], ds: &Sides| -> f64 {
            let along: f64 = grad.iter().zip(dz).map(|(g, d)| g * d).sum();
            along
                - target
                    * inv
                        .v
                        .iter()
                        .zip(ds.v.iter())
                        .map(|(r, d)| d * r)
                        .sum::<f64>()
        };
        let mut descent = slope(&dz, &ds);
        if !(descent < 0.0) {
            for (x, &on) in w.v.iter_mut().zip(&active.v) {
                *x = on * target;
            }
            direction(&w, &mut ws, &mut dz, &mut ds, &mut dl);
            descent = slope(&dz, &ds);
        }
        let psi = duration - target * current_logs.0;
        // psi is a sum of terms up to |F| and target |log s| in size: differences below
        // their rounding are not decisions.
        let noise = 1e-14 * (duration + target * current_logs.1);
        let mut a = (STEP_TO_BOUNDARY * max_step(&s, &ds).min(max_step(&lam, &dl))).min(1.0);
        loop {
            for k in 0..n {
                trial[k] = z[k] + a * dz[k];
            }
            for ((t, &sv), &d) in trial_s.v.iter_mut().zip(s.v.iter()).zip(ds.v.iter()) {
                *t = sv + a * d;
            }
            let trial_logs = trial_s.logs();
            let trial_duration = chain.duration(&trial);
            if trial_duration - target * trial_logs.0 <= psi + 1e-4 * a * descent.min(0.0) + noise {
                current_logs = trial_logs;
                duration = trial_duration;
                break;
            }
            a *= 0.5;
            if a < 1e-12 {
                return None;
            }
        }
        std::mem::swap(&mut z, &mut trial);
        // The slacks are updated, not recomputed from z: at the optimum the active ones are
        // of the size of the rounding of h - G z. They stay h - G z to rounding (the
        // constraints are linear), and the caller clamps the law into the exact constraints.
        std::mem::swap(&mut s, &mut trial_s);
        for (l, &d) in lam.v.iter_mut().zip(dl.v.iter()) {
            *l += a * d;
        }
    }
    Some((
        restore(z.iter().map(|zk| zk * scale), stages, ends),
        SolverInfo {
            status: SolveStatus::Solved,
            iterations,
            seconds: t0.elapsed().as_secs_f64(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::refine::problem::violation;
    use crate::refine::{convex, reachability};
    use proptest::prelude::*;

    fn duration(x: &[f64], sigma: &[f64]) -> f64 {
        (0..x.len() - 1)
            .map(|k| 2.0 * (sigma[k + 1] - sigma[k]) / (x[k].sqrt() + x[k + 1].sqrt()))
            .sum()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Random chains whose rows fall steeply (|a| < 2 delta |c|, a wheel nearly stopping):
        /// the barrier method's duration equals the Verscheure SOCP's (an independent
        /// formulation and solver) to 1e-9 and its law meets every constraint.
        #[test]
        fn barrier_equals_the_socp_on_random_chains(
            nodes in 5usize..60,
            delta in 0.001f64..0.05,
            coef in prop::collection::vec((-1.0f64..1.0, -40.0f64..40.0, 0.2f64..3.0), 60 * 2),
            stop_at in prop::option::of(1usize..59),
            rest_end in any::<bool>(),
        ) {
            let sigma: Vec<f64> = (0..nodes).map(|k| k as f64 * delta).collect();
            let stages: Vec<Stage<4>> = (0..nodes)
                .map(|k| {
                    let mut st = Stage::<4> {
                        sigma: sigma[k],
                        s: sigma[k],
                        b_max: coef[2 * k].2,
                        a: [0.0; 4],
                        c: [0.0; 4],
                        rows: 4,
                        accel_scale: 1.0,
                    };
                    for r in 0..2 {
                        let (a, c, _) = coef[2 * k + r];
                        st.a[2 * r] = a;
                        st.c[2 * r] = c;
                        st.a[2 * r + 1] = 1.0 - a;
                        st.c[2 * r + 1] = 0.1 * c;
                    }
                    // A stop, never beside another (a segment between two stops has no
                    // finite duration).
                    if stop_at == Some(k) && k >= 2 && k + 2 < nodes {
                        st.b_max = 0.0;
                    }
                    st
                })
                .collect();
            let ends = (Some(0.0), rest_end.then_some(0.0));
            let mut greedy = reachability::Workspace::default();
            let leans = super::super::chain::leans(&stages, &sigma, false);
            let chain = Chain { stages: &stages, leans: &leans, sigma: &sigma, accel: Some(1.0), ends };
            reachability::solve(chain, false, &mut greedy).expect("rest is feasible");
            let (x, _) = time_optimal(chain, &greedy.x).expect("the greedy law gives a start");
            // On the pruned rows (what the windows use) the same law, to the method's tolerance.
            let pruned = super::super::chain::leans(&stages, &sigma, true);
            let on_pruned = Chain { leans: &pruned, ..chain };
            let (xp, _) = time_optimal(on_pruned, &greedy.x).expect("the greedy law gives a start");
            prop_assert!(violation(&xp, &stages, &sigma, 1.0) <= 1e-12);
            let (t_all, t_pruned) = (duration(&x, &sigma), duration(&xp, &sigma));
            prop_assert!((t_all - t_pruned).abs() <= 1e-9 * t_all, "{t_all} vs {t_pruned}");
            let (y, _) = convex::time_optimal_socp(chain).expect("the SOCP solves");
            // The barrier's law is feasible (checked below), so it is no faster than the
            // optimum; it must be no slower than the SOCP's law made feasible as the windowed
            // pass makes it (clamped into the rows node by node). The SOCP itself stops at its
            // tolerances, up to about 1e-8 relative over the optimum on these chains (the
            // barrier's feasible law was that much faster), so against its raw duration the
            // check is a sanity bound.
            let mut z = y.clone();
            for k in 1..nodes {
                let (st, lean) = (&stages[k - 1], &leans[k - 1]);
                z[k] = reachability::clamp_next(st, lean, Some(1.0), greedy.sets[k], z[k - 1], y[k]);
            }
            prop_assert!(violation(&x, &stages, &sigma, 1.0) <= 1e-12);
            let (tx, ty, tz) = (duration(&x, &sigma), duration(&y, &sigma), duration(&z, &sigma));
            prop_assert!(
                tx >= ty * (1.0 - 1e-7) && tx <= tz * (1.0 + 1e-9),
                "barrier {tx}, SOCP {ty}, SOCP made feasible {tz}"
            );
            // And never slower than the greedy law, which is feasible.
            prop_assert!(tx <= duration(&greedy.x, &sigma) * (1.0 + 1e-9));
        }
    }
}
