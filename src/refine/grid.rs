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
/// node, into `sigma` (cleared first; no other buffer). A graded grid is graded only under
/// an acceleration limit (`accel_limited`), see the module docs.
///
/// # Errors
/// The caller's nodes when they do not start at 0, end at the travel or increase.
pub(crate) fn nodes_into(
    grid: &Grid,
    geometry: &ClosedLoopGeometry,
    accel_limited: bool,
    sigma: &mut Vec<f64>,
) -> Result<()> {
    let travel = geometry.travel();
    sigma.clear();
    match grid {
        Grid::Uniform(n) => uniform(travel, *n, sigma),
        Grid::Graded(n) if accel_limited => graded(geometry, *n, sigma),
        Grid::Graded(n) => uniform(travel, *n, sigma),
        Grid::Nodes(nodes) => {
            check_nodes(nodes, travel)?;
            sigma.extend_from_slice(nodes);
            // Within the tolerance of the ends: exactly on them.
            let n = sigma.len() - 1;
            (sigma[0], sigma[n]) = (0.0, travel);
        }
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
    Ok(())
}

/// `n` equal segments into `out` (empty).
fn uniform(travel: f64, n: usize, out: &mut Vec<f64>) {
    out.extend((0..=n).map(|i| travel * i as f64 / n as f64));
    out[n] = travel;
}

/// `n` segments with density $\rho$ of the module docs, into `out` (empty): three passes
/// over the integration intervals (the mean of $\sqrt w$, the total density, its inverse at
/// `n` equal steps), with no buffer of their own.
fn graded(geometry: &ClosedLoopGeometry, n: usize, out: &mut Vec<f64>) {
    let travel = geometry.travel();
    let root = geometry.turning_roots();
    let x = |j: usize| geometry.node_sigma(j);
    let len = |j: usize| x(j + 1) - x(j);
    let mean = (0..root.len()).map(|j| root[j] * len(j)).sum::<f64>() / travel;
    // No turning anywhere (a line from its steady heading), or fewer than two integration
    // nodes: nothing to grade by.
    if !(mean > 0.0 && mean.is_finite()) {
        return uniform(travel, n, out);
    }
    let span = |j: usize| (0.5 + 0.5 * root[j] / mean).min(MAX_DENSITY) * len(j);
    let total = (0..root.len()).map(span).sum::<f64>();
    // The cumulative density is piecewise linear over the intervals: invert it at n equal
    // steps, walking the intervals once (`below`, the density before interval `j`).
    out.reserve(n + 1);
    out.push(0.0);
    let (mut j, mut below) = (0, 0.0);
    for i in 1..n {
        let target = total * i as f64 / n as f64;
        while j + 1 < root.len() && below + span(j) < target {
            below += span(j);
            j += 1;
        }
        let here = span(j);
        let f = if here > 0.0 {
            ((target - below) / here).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let at = x(j) + f * len(j);
        // Strictly increasing even where an interval is shorter than rounding.
        let prev = out[out.len() - 1];
        out.push(if at > prev { at } else { prev.next_up() });
    }
    out.push(travel);
    if out[n - 1] >= travel {
        out.clear();
        uniform(travel, n, out);
    }
}

fn check_nodes(nodes: &[f64], travel: f64) -> Result<()> {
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
    Ok(())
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

    fn graded_nodes(geo: &ClosedLoopGeometry, n: usize) -> Vec<f64> {
        let mut out = vec![];
        graded(geo, n, &mut out);
        out
    }

    /// The graded grid has `n` segments, increasing from 0 to the travel, none longer than
    /// twice the uniform one, and the start transient holds more nodes than the uniform
    /// grid gives it.
    #[test]
    fn graded_nodes_concentrate_in_the_transient() {
        let geo = geometry(0.2);
        let travel = geo.travel();
        for n in [1, 2, 10, 1000] {
            let g = graded_nodes(&geo, n);
            assert_eq!(g.len(), n + 1);
            assert_eq!((g[0], g[n]), (0.0, travel));
            for pair in g.windows(2) {
                assert!(pair[1] > pair[0], "{pair:?}");
                assert!(pair[1] - pair[0] <= 2.0 * travel / n as f64 * (1.0 + 1e-9));
            }
        }
        // The first 5 % of the travel, where the heading turns onto the path.
        let g = graded_nodes(&geo, 1000);
        let early = g.iter().filter(|&&x| x < 0.05 * travel).count();
        assert!(early > 2 * 50, "{early} nodes in the first 5 %");
    }
}
