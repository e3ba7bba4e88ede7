//! The discretised time-optimal problem as every solver of it takes it (the reachability
//! pass, its exact windows, the SOCP), as argmin separates a problem from its solvers: the
//! node stages $i = 0..N$ with their rows for the pass, the nodes' travelled distances
//! $\sigma_i$, the acceleration limit (which each stage scales) and the squared speeds fixed
//! at the ends. A window is the same problem on the nodes $p..=q$.

use super::problem::{Ends, Stage};
use super::reachability::Lean;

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
