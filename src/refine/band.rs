//! Symmetric banded matrices and their $LDL^T$ factorisation without pivoting, for the
//! Newton systems of the interior-point methods on a chain of nodes.
//!
//! Entry $(i, j)$ with $|i - j| \le w$ is stored once, in row $\max(i, j)$. The factorisation
//! $A = LDL^T$ ($L$ unit lower triangular with the band of $A$, $D$ diagonal) costs
//! $O(n w^2)$. Without pivoting it exists for every ordering of a *quasi-definite* matrix
//! $\begin{bmatrix} B & J^T \\ J & -C\end{bmatrix}$ with $B$ and $C$ positive definite
//! (Vanderbei 1995), which is the form of the saddle-point systems the methods solve. The
//! signs of the pivots count the matrix's positive and negative eigenvalues (its inertia),
//! which tells the methods whether a Newton matrix is positive definite on the primal part.

/// A symmetric banded matrix of order `n` with half-bandwidth `w`, factored in place.
#[derive(Debug, Clone)]
pub(crate) struct Band {
    n: usize,
    w: usize,
    /// Row `i` holds entries `(i, i - w) .. (i, i)` at `i * (w + 1) ..`.
    data: Vec<f64>,
}

impl Band {
    /// The zero matrix of order `n` and half-bandwidth `w`.
    pub(crate) fn zeros(n: usize, w: usize) -> Self {
        Band {
            n,
            w,
            data: vec![0.0; n * (w + 1)],
        }
    }

    /// Sets every entry to zero, keeping the shape.
    pub(crate) fn clear(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
    }

    fn index(&self, i: usize, j: usize) -> usize {
        let (hi, lo) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(
            hi - lo <= self.w && hi < self.n,
            "({i}, {j}) outside the band"
        );
        hi * (self.w + 1) + (self.w - (hi - lo))
    }

    /// Adds `v` to entries $(i, j)$ and $(j, i)$ (once on the diagonal).
    pub(crate) fn add(&mut self, i: usize, j: usize, v: f64) {
        let k = self.index(i, j);
        self.data[k] += v;
    }

    /// Entry $(i, j)$ (before factoring).
    #[cfg(test)]
    pub(crate) fn get(&self, i: usize, j: usize) -> f64 {
        let (hi, lo) = if i >= j { (i, j) } else { (j, i) };
        if hi - lo > self.w {
            return 0.0;
        }
        self.data[self.index(i, j)]
    }

    /// Factors in place into $LDL^T$; the number of positive pivots, which is the number of
    /// positive eigenvalues (Sylvester's law of inertia), or `None` where a pivot is zero or
    /// not finite.
    pub(crate) fn factor(&mut self) -> Option<usize> {
        let (n, w) = (self.n, self.w);
        let s = w + 1;
        let mut positive = 0;
        for i in 0..n {
            let first = i.saturating_sub(w);
            for j in first..i {
                // l_ij d_j = a_ij - sum_k l_ik d_k l_jk over the columns both rows hold.
                let mut v = self.data[i * s + w - (i - j)];
                for k in first.max(j.saturating_sub(w))..j {
                    let lik = self.data[i * s + w - (i - k)];
                    let ljk = self.data[j * s + w - (j - k)];
                    v -= lik * self.data[k * s + w] * ljk;
                }
                self.data[i * s + w - (i - j)] = v / self.data[j * s + w];
            }
            let mut d = self.data[i * s + w];
            for k in first..i {
                let lik = self.data[i * s + w - (i - k)];
                d -= lik * lik * self.data[k * s + w];
            }
            if !d.is_finite() || d == 0.0 {
                return None;
            }
            positive += usize::from(d > 0.0);
            self.data[i * s + w] = d;
        }
        Some(positive)
    }

    /// Solves $LDL^T x = b$ in place, after [`Band::factor`].
    pub(crate) fn solve(&self, b: &mut [f64]) {
        let (n, w) = (self.n, self.w);
        let s = w + 1;
        for i in 0..n {
            let first = i.saturating_sub(w);
            let row = &self.data[i * s + w - (i - first)..i * s + w];
            let v: f64 = row.iter().zip(&b[first..i]).map(|(l, x)| l * x).sum();
            b[i] -= v;
        }
        for (i, v) in b.iter_mut().enumerate().take(n) {
            *v /= self.data[i * s + w];
        }
        for i in (0..n).rev() {
            let last = (i + w + 1).min(n);
            let v: f64 = (i + 1..last)
                .zip(&b[i + 1..last])
                .map(|(k, x)| self.data[k * s + w - (k - i)] * x)
                .sum();
            b[i] -= v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Band;
    use proptest::prelude::*;

    proptest! {
        /// A random quasi-definite banded matrix, factored and solved, against its product
        /// with the solution computed densely.
        #[test]
        fn solves_quasi_definite_banded_systems(
            n in 1usize..40,
            w in 1usize..4,
            seed in any::<u64>(),
        ) {
            let mut state = seed | 1;
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            // Alternating blocks: positive pivots at even indices, negative at odd ones, each
            // diagonal dominating its row.
            let positive = |i: usize| i.is_multiple_of(2);
            let mut a = Band::zeros(n, w);
            for i in 0..n {
                for j in i.saturating_sub(w)..i {
                    a.add(i, j, next());
                }
            }
            for i in 0..n {
                let sign = if positive(i) { 1.0 } else { -1.0 };
                a.add(i, i, sign * (2.0 * w as f64 + 1.0 + next().abs()));
            }
            let dense: Vec<Vec<f64>> =
                (0..n).map(|i| (0..n).map(|j| a.get(i, j)).collect()).collect();
            let b: Vec<f64> = (0..n).map(|_| next()).collect();
            let mut x = b.clone();
            let mut f = a.clone();
            prop_assert_eq!(f.factor(), Some(n.div_ceil(2)));
            f.solve(&mut x);
            for i in 0..n {
                let ax: f64 = (0..n).map(|j| dense[i][j] * x[j]).sum();
                prop_assert!((ax - b[i]).abs() <= 1e-10, "row {i}: {ax} against {}", b[i]);
            }
            // A zero pivot is refused.
            let mut g = Band::zeros(n, w);
            prop_assert_eq!(g.factor(), None);
        }
    }
}
