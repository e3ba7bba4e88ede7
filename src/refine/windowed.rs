//! The time-optimal law of a discretised problem: the reachability pass, exact where its
//! greedy choice is certified and repaired by an exact window solve where it is not, or the
//! SOCP.

use super::chain::Chain;
use super::reachability::{self, Workspace};
use super::results::{SolveStatus, SolverInfo};
use super::settings::TimeOptimalSolver;
use super::{banded, convex};
use std::time::Instant;

use crate::error::{ConvexFailure, Error, Result};

/// Squared node speeds of the time-optimal law by `solver`: the reachability pass, exact
/// everywhere (see [`windowed`]), or the SOCP.
///
/// `leans` are the stages' rows for the pass ([`chain::leans`](super::chain::leans)), which do not depend
/// on the limits or the stages' acceleration scales.
pub(crate) fn time_optimal<const R: usize>(
    chain: Chain<'_, R>,
    solver: TimeOptimalSolver,
) -> Result<(Vec<f64>, SolverInfo)> {
    if solver == TimeOptimalSolver::Reachability {
        let mut ws = Workspace::default();
        let info = windowed(chain, &mut ws)?;
        return Ok((ws.x, info));
    }
    match convex::time_optimal_socp(chain) {
        Err(
            e @ Error::Solver {
                status: ConvexFailure::PrimalInfeasible | ConvexFailure::AlmostPrimalInfeasible,
                ..
            },
        ) => {
            // Clarabel's certificate says no law exists but not where: the exact pass names
            // the boundary speed that cannot be met and the largest that can.
            reachability::solve(chain, false, &mut Workspace::default())?;
            Err(e)
        }
        other => other,
    }
}

/// Nodes a window of the windowed solve starts with on each side of the stage it repairs.
const WINDOW_PAD: usize = 8;

/// The time-optimal law by the reachability pass, exact where its greedy choice is not
/// certified too.
///
/// Where a falling bound decides the greedy choice at stage $i$ (a wheel nearly stopping),
/// a window $[p, q]$ around it is solved exactly, with $x_p \le x^g_p$ (the greedy state,
/// which dominates every feasible one there) and $x_q$ in the controllable set $K_q$. When the
/// window's optimum has $x_p = x^g_p$ and $x_q = \max K_q$ the splice is optimal: the greedy
/// prefix dominates any feasible sequence up to $p$, the greedy pass from the top of $K_q$
/// dominates any feasible suffix, and the window's value is the least over all states that
/// can enter and leave it, so no feasible sequence is faster on any of the three parts (the
/// duration falls in every state). Otherwise the window grows on the side that failed (and
/// swallows an earlier window it reaches; at worst it becomes the whole problem), and the
/// greedy pass resumes from $q$. The windows span a heading transient, a few dozen to a few
/// hundred nodes at N = 1000 to 10000, so the solve stays nearly O(N) there.
///
/// A window is solved by the interior-point method of `banded` (O(size) per iteration),
/// started from the greedy pass through the window; where that cannot start
/// (a window at a start with a fixed nonzero speed) or does not converge, by the SOCP. The
/// window's states are clamped into the pass's own constraints, node by node, so the law is
/// exactly feasible; the status is `Exact` when no window was needed, else `Solved`
/// (`AlmostSolved` when a window was solved only to Clarabel's reduced accuracy).
///
/// The squared speeds are left in `ws.x`. With no window the solve allocates nothing once
/// `ws` has grown to the problem's size; a window allocates its own small problem.
pub(crate) fn windowed<const R: usize>(
    chain: Chain<'_, R>,
    ws: &mut Workspace,
) -> Result<SolverInfo> {
    let t0 = Instant::now();
    let Chain {
        stages,
        leans,
        sigma,
        accel: am,
        ends: (start, end),
    } = chain;
    let n = stages.len() - 1;
    let mut next = reachability::solve(chain, true, ws)?;
    let Workspace {
        x, sets, feasible, ..
    } = ws;
    let mut iterations = 0;
    // The previous window, which a later one may have to swallow.
    let mut last: Option<(usize, usize)> = None;
    // A window solved only to reduced accuracy makes the whole law AlmostSolved.
    let mut almost = false;
    // The window and its growth measured in distance (WINDOW_PAD mean spacings on each side
    // to start with, at least that many nodes), so that a graded grid, dense in the transient
    // and sparse after it, grows its windows as a uniform grid would.
    let pad = WINDOW_PAD as f64 * (sigma[n] - sigma[0]) / n as f64;
    let back = |k: usize, d: f64| {
        sigma
            .partition_point(|&x| x < sigma[k] - d)
            .min(k.saturating_sub(1))
    };
    let ahead = |k: usize, d: f64| {
        (sigma
            .partition_point(|&x| x <= sigma[k] + d)
            .saturating_sub(1))
        .max(k + 1)
        .min(n)
    };
    while let Some(i) = next {
        let (mut p, mut q) = (
            back(i, pad).min(i.saturating_sub(WINDOW_PAD)),
            ahead(i + 1, pad).max((i + 1 + WINDOW_PAD).min(n)),
        );
        loop {
            if let Some((lp, lq)) = last {
                if p < lq {
                    p = p.min(lp);
                }
            }
            let top = sets[q].1;
            let ends = (
                if p == 0 { start } else { None },
                if q == n { end } else { None },
            );
            let (w, info) = solve_window(chain.window(p, q, ends), (x[p], &sets[p..=q]), feasible)?;
            iterations += info.iterations;
            almost |= info.status == SolveStatus::AlmostSolved;
            // The certificate's ends, to 1e-9 of the state: the window's states at its ends
            // are accurate far beyond that (1e-15 where the exit meets the top), and an entry
            // a few 1e-8 below the greedy state is a real one. Accepting 1e-7 spliced laws up
            // to 4.5e-8 slower than the optimum (graded grids, the SOCP proptest).
            let close = |a: f64, b: f64| a >= b - 1e-9 * b.abs() - 1e-15;
            let left = p == 0 || close(w[0], x[p]);
            let right = q == n || close(w[q - p], top);
            if left && right {
                for k in p + 1..=q {
                    let want = if k == q && q < n { top } else { w[k - p] };
                    let (st, lean) = (&stages[k - 1], &leans[k - 1]);
                    x[k] = reachability::clamp_next(st, lean, am, sets[k], x[k - 1], want);
                }
                break;
            }
            let grow = 2.0 * (sigma[q] - sigma[p]);
            if !left {
                p = back(p, grow);
            }
            if !right {
                q = ahead(q, grow);
            }
        }
        last = Some((p, q));
        next = reachability::forward(stages, leans, am, sets, x, q, true);
    }
    let status = if last.is_none() {
        SolveStatus::Exact
    } else if almost {
        SolveStatus::AlmostSolved
    } else {
        SolveStatus::Solved
    };
    Ok(SolverInfo {
        status,
        iterations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Squared node speeds of the time-optimal law on a window of `stages`, entering at most at
/// the greedy state `x0` and leaving within the last of the controllable `sets`: by the banded
/// interior-point method started from the greedy pass through the window (`feasible` is its
/// buffer), or by the SOCP where that method cannot start or converge.
fn solve_window<const R: usize>(
    chain: Chain<'_, R>,
    (x0, sets): (f64, &[(f64, f64)]),
    feasible: &mut Vec<f64>,
) -> Result<(Vec<f64>, SolverInfo)> {
    let Chain {
        stages,
        leans,
        accel: am,
        ..
    } = chain;
    let m = stages.len() - 1;
    let mut window = stages.to_vec();
    window[0].b_max = window[0].b_max.min(x0);
    window[m].b_max = window[m].b_max.min(sets[m].1);
    feasible.clear();
    feasible.resize(m + 1, 0.0);
    feasible[0] = x0;
    reachability::forward(stages, leans, am, sets, feasible, 0, false);
    let window = chain.with_stages(&window);
    match banded::time_optimal(window, feasible) {
        Some(solved) => Ok(solved),
        None => convex::time_optimal_socp(window),
    }
}
