//! The grid's nodes in travelled distance: equal segments, graded segments, or the caller's;
//! then every corner and break of the geometry made a node.
//!
//! # Why graded
//! Each segment holds one path acceleration $a_i = (b_{i+1} - b_i)/(2\Delta_i)$ and its
//! wheel accelerations $q^\prime a_i + q^{\prime\prime} b$ must stay within the limit at every
//! point of it. Where the acceleration limit binds, the continuous optimum follows
//! $a = g(\sigma, b) = (A_m - q^{\prime\prime} b)/q^\prime$ (for the binding wheel), and the
//! segment's constant $a_i$ can only take the least of $g$ over the segment: it loses about
//! $\tfrac12\Delta_i |g^\prime|$, the squared speed $\Delta_i^2 |g^\prime|$ per segment, and
//! the duration $\sum_i \Delta_i^2 w_i \approx \int \Delta(\sigma) w(\sigma)\thinspace d\sigma$,
//! first order in the spacing. In a heading transient $g$ varies fast ($q^{\prime\prime}$ and
//! $q^{\prime\prime\prime}$ follow the turning rate $\psi^\prime = \theta_c^\prime - \beta^\prime$
//! of the direction in the body frame and its derivative), so that is where the error of a
//! uniform grid comes from. For a fixed number of segments $\int \Delta w$ is least when
//! $\Delta \propto w^{-1/2}$ (Lagrange on $\int \Delta^{-1} d\sigma = N$).
//!
//! [`Grid::Graded`] places the nodes so that the density $1/\Delta$ is proportional to
//! $$\rho(\sigma) = \min\Big(\tfrac12 + \tfrac12\thinspace \frac{\sqrt{w(\sigma)}}{\overline{\sqrt w}},\ 2\Big),
//! \qquad w = |\psi^{\prime\prime}| + \psi^{\prime 2},$$
//! with $\overline{\sqrt w}$ the mean of $\sqrt w$ over the travel: at least half the uniform
//! density everywhere (no segment is longer than twice the uniform one, and the
//! speed-limited stretches keep their second-order bounds), up to four times the least where
//! the turning rate changes (the cap: [`MAX_DENSITY`]). $w$ is taken per interval of the
//! geometry's own integration nodes (which its step control already concentrates in
//! transients), from two interior samples, so that a break or a corner (where $\psi^\prime$
//! jumps) is never differenced across: O(integration nodes + N).
//!
//! Only under an acceleration limit: with speed limits alone the law runs on its speed bound,
//! whose node bounds are second order already ([`super::discretise`]), and a grid dense in
//! a transient makes the law follow the bound closely where the heading turns fastest (just
//! after a corner, which the law then takes at speed): there the sampled controller's
//! zero-order hold departs from the geometry by more than the default margin covers (the
//! Section V robot 2 at 1 kHz: 10.04 against 10 rad/s, 2.5 mm after its corner). That is the
//! hold's, not the grading's: a uniform grid fine enough to resolve the same transient does it
//! too (30000 segments: 10.038), so keeping the graded grid uniform here only keeps the
//! default as safe as it was. Under an acceleration limit the law is slow in such transients
//! (at rest at corners and at the start), and the same robot keeps gamma = 1.
//!
//! Measured (`cargo run --release --example convergence`, against the converged optimum):
//! from a start 0.2 rad off the path's direction the duration error falls from 6.6e-4 to
//! 2.4e-4 (S-curve, N = 1000) and from 4.1e-4 to 1.2e-4 (1001-point path), at N = 10000 from
//! 5.8e-5 / 2.6e-5 to 2.1e-5 / 7.8e-6; from a steady start, where a uniform grid's error is
//! small already, it is up to four times the uniform grid's (8.3e-5 against 4.0e-5 at
//! N = 1000 on the 1001-point path).

use super::settings::Grid;
use crate::error::{finite, Error, Result};
use crate::geometry::ClosedLoopGeometry;

/// The largest density $\rho$: a transient gets at most four times the nodes of the
/// stretch with the fewest. The discretisation error keeps falling with a higher cap, but
/// the exact windows of the reachability pass span the transient's distance, and their cost
/// grows with the nodes in it (BENCHMARKS.md, "Convergence", has both).
const MAX_DENSITY: f64 = 2.0;

/// The nodes of `grid` on `geometry`, from 0 to its travel, with every corner and break a
/// node. A graded grid is graded only under an acceleration limit (`accel_limited`), see the
/// module docs.
///
/// # Errors
/// The caller's nodes when they do not start at 0, end at the travel or increase.
pub(crate) fn nodes(
    grid: &Grid,
    geometry: &ClosedLoopGeometry,
    accel_limited: bool,
) -> Result<Vec<f64>> {
    let travel = geometry.travel();
    let mut sigma = match grid {
        Grid::Uniform(n) => uniform(travel, *n),
        Grid::Graded(n) if accel_limited => graded(geometry, *n),
        Grid::Graded(n) => uniform(travel, *n),
        Grid::Nodes(nodes) => check_nodes(nodes, travel)?,
    };
    // Corners and breaks are always nodes: the wheel path or its derivative jumps there.
    let gap = 1e-9 * (1.0 + travel);
    for &c in geometry.corners().iter().chain(geometry.breaks()) {
        let k = sigma.partition_point(|&x| x < c);
        let near = |j: usize| sigma.get(j).is_some_and(|&x| (x - c).abs() <= gap);
        if !(near(k) || (k > 0 && near(k - 1))) && c > 0.0 && c < travel {
            sigma.insert(k, c);
        }
    }
    Ok(sigma)
}

fn uniform(travel: f64, n: usize) -> Vec<f64> {
    let mut s: Vec<f64> = (0..=n).map(|i| travel * i as f64 / n as f64).collect();
    s[n] = travel;
    s
}

/// `n` segments with density $\rho$ of the module docs.
fn graded(geometry: &ClosedLoopGeometry, n: usize) -> Vec<f64> {
    let travel = geometry.travel();
    let xs: Vec<f64> = geometry.node_sigmas().collect();
    let mut cursor = 0;
    let mut turning = |x: f64| {
        let s = geometry.sample_near(x, &mut cursor);
        s.direction_rate - s.heading_rate
    };
    // sqrt(w) per integration interval, from samples at its quarter points.
    let root: Vec<f64> = xs
        .windows(2)
        .map(|pair| {
            let h = pair[1] - pair[0];
            if !(h > 0.0) {
                return 0.0;
            }
            let (a, b) = (turning(pair[0] + 0.25 * h), turning(pair[0] + 0.75 * h));
            let mid = 0.5 * (a + b);
            let w = ((b - a) / (0.5 * h)).abs() + mid * mid;
            if w.is_finite() {
                w.sqrt()
            } else {
                0.0
            }
        })
        .collect();
    let mean = xs
        .windows(2)
        .zip(&root)
        .map(|(pair, r)| r * (pair[1] - pair[0]))
        .sum::<f64>()
        / travel;
    // No turning anywhere (a line from its steady heading), or fewer than two integration
    // nodes: nothing to grade by.
    if !(mean > 0.0 && mean.is_finite()) {
        return uniform(travel, n);
    }
    // The cumulative density is piecewise linear over the integration intervals: invert it
    // at n equal steps.
    let mut cum = Vec::with_capacity(xs.len());
    cum.push(0.0);
    for (pair, r) in xs.windows(2).zip(&root) {
        let last = cum[cum.len() - 1];
        cum.push(last + (0.5 + 0.5 * r / mean).min(MAX_DENSITY) * (pair[1] - pair[0]));
    }
    let total = cum[cum.len() - 1];
    let mut out = Vec::with_capacity(n + 1);
    out.push(0.0);
    let mut j = 0;
    for i in 1..n {
        let target = total * i as f64 / n as f64;
        while j + 2 < cum.len() && cum[j + 1] < target {
            j += 1;
        }
        let span = cum[j + 1] - cum[j];
        let f = if span > 0.0 {
            ((target - cum[j]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let x = xs[j] + f * (xs[j + 1] - xs[j]);
        // Strictly increasing even where an interval is shorter than rounding.
        let prev = out[out.len() - 1];
        out.push(if x > prev { x } else { prev.next_up() });
    }
    out.push(travel);
    if out[n - 1] >= travel {
        return uniform(travel, n);
    }
    out
}

fn check_nodes(nodes: &[f64], travel: f64) -> Result<Vec<f64>> {
    if nodes.len() < 2 {
        return Err(Error::TooFewPoints {
            field: "grid",
            required: 2,
            got: nodes.len(),
        });
    }
    for &x in nodes {
        finite("grid", x)?;
    }
    let tol = 1e-9 * (1.0 + travel);
    if nodes[0].abs() > tol {
        return Err(Error::OutOfRange {
            field: "grid",
            range: "{0} at the first node",
            value: nodes[0],
            note: "",
        });
    }
    let last = nodes[nodes.len() - 1];
    if (last - travel).abs() > tol {
        return Err(Error::OutOfRange {
            field: "grid",
            range: "the geometry's travel at the last node",
            value: last,
            note: " (see ClosedLoopGeometry::travel)",
        });
    }
    for i in 1..nodes.len() {
        if !(nodes[i] > nodes[i - 1]) {
            return Err(Error::NotIncreasing {
                field: "grid",
                index: i,
                previous: nodes[i - 1],
                value: nodes[i],
            });
        }
    }
    let mut out = nodes.to_vec();
    out[0] = 0.0;
    let n = out.len() - 1;
    out[n] = travel;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::Spline;
    use crate::robot::Robot;
    use crate::steering::{Pose, SteeringSettings};
    use std::sync::Arc;

    fn geometry(turn: f64) -> ClosedLoopGeometry {
        let path = Arc::new(
            Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]).expect("a spline"),
        );
        let f = crate::path::Path::frame(path.as_ref(), 0.0);
        let start = Pose::new(f.point.x, f.point.y, f.tangent_angle + turn).expect("finite");
        ClosedLoopGeometry::new(Robot::table_i(), path, start, SteeringSettings::default())
            .expect("reaches the end")
    }

    /// The graded grid has `n` segments, increasing from 0 to the travel, none longer than
    /// twice the uniform one, and the start transient holds more nodes than the uniform
    /// grid gives it.
    #[test]
    fn graded_nodes_concentrate_in_the_transient() {
        let geo = geometry(0.2);
        let travel = geo.travel();
        for n in [1, 2, 10, 1000] {
            let g = graded(&geo, n);
            assert_eq!(g.len(), n + 1);
            assert_eq!((g[0], g[n]), (0.0, travel));
            for pair in g.windows(2) {
                assert!(pair[1] > pair[0], "{pair:?}");
                assert!(pair[1] - pair[0] <= 2.0 * travel / n as f64 * (1.0 + 1e-9));
            }
        }
        // The first 5 % of the travel, where the heading turns onto the path.
        let g = graded(&geo, 1000);
        let early = g.iter().filter(|&&x| x < 0.05 * travel).count();
        assert!(early > 2 * 50, "{early} nodes in the first 5 %");
    }
}
