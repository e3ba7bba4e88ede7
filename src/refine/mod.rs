//! Time-warp refinement: a timing law along the closed loop that keeps every wheel within
//! its speed (and optionally acceleration) limit, by convex optimisation.
//!
//! # The problem
//! The closed-loop geometry ([`ClosedLoopGeometry`](crate::geometry::ClosedLoopGeometry)) gives, along the distance travelled
//! $\sigma$, the wheel path $q^\prime(\sigma) = B_V(\beta(\sigma))^{-1}(\cos\theta_c, \sin\theta_c)$ and
//! its derivative $q^{\prime\prime}(\sigma)$, analytically. Any timing $\sigma(t)$ then gives the wheel
//! speeds and accelerations exactly,
//! $$u = \dot\sigma\thinspace q^\prime(\sigma), \qquad \dot u = \ddot\sigma\thinspace q^\prime(\sigma) + \dot\sigma^2 q^{\prime\prime}(\sigma).$$
//! With the sign law, where the direction chatters between $\theta_t \pm \eta$, every
//! constraint is imposed for both directions. With $b = \dot\sigma^2$ and $a = \ddot\sigma$
//! (Verscheure et al. 2009) the speed limit $|u_i| \le U_m$ is a bound $b \le \bar b(\sigma)$
//! and the acceleration limit $|\dot u_i| \le A_m$ is linear in $(a, b)$. Limits are
//! tightened by a safety margin (default 0.5 %) so that what happens between grid nodes and
//! under the zero-order hold of a real controller stays inside the true limits.
//!
//! # Objectives ([`Objective`])
//! 1. **TimeOptimal**: the fastest law, rest to rest (or between given boundary speeds) with
//!    an acceleration limit, free ends without one. Default solver: the O(N) reachability
//!    pass (backward controllable sets, greedy forward pass, each stage's 2-variable linear
//!    program solved exactly); reference: the SOCP of Verscheure et al. on Clarabel.
//! 2. **MinimalWarp**: node times $\tau_i$ as close as the limits allow to the desired
//!    schedule $t_i$ (least squares, optional smoothness weight on the warp rate; the
//!    objective is stated in the `warp` module). It slows down only where the limits force it
//!    and catches up where there is slack, which the online $\gamma$ of eq. (18) cannot. With
//!    speed limits only the law holds one speed per segment, $\tau_{i+1} - \tau_i \ge
//!    \Delta_i/\bar v_i$: a convex QP. With an acceleration limit the node times are convex
//!    functions of the squared speeds and the objective is not convex. Both are solved by a
//!    primal-dual interior-point method on the chain of nodes, O(N) per iteration (banded
//!    Newton systems), which stops on a measured optimality residual: the QP's optimum, and
//!    under an acceleration limit a stationary point, from rest (or the end at rest) at the
//!    ends. Where it has no strictly feasible start (a fixed nonzero boundary speed) or does
//!    not converge, a sequence of QPs on Clarabel (Gauss-Newton with a line search, see the
//!    convex module) gives the law.
//! 3. **GlobalRescale**: eq. (15) as a time scaling of the desired law, with the paper's or the
//!    tight bound; **OnlineGamma**: $v = \min(v_d, v_{\max})$, what eq. (18) does online. Both
//!    are baselines in the same output type.
//!
//! # Output
//! A [`Refined`]: the timing law ([`RefinedTiming`], a [`TimingLaw`](crate::timing::TimingLaw) over $\sigma$, and
//! [`Refined::speed_law`] for the controller) and a [`Report`] whose wheel speeds and
//! accelerations are measured on a dense resampling between the nodes (at least ten points
//! per segment), not only at the nodes. With `strict`, limits are tightened and the problem
//! solved again until that resampling shows no excess at all.
//!
//! # Closed-loop guarantee
//! Fed to the [`crate::controller::PathFollower`] by distance travelled ([`Refined::speed_law`]), a refined
//! law needs no online scaling: $\gamma = 1$ at every tick. What this rests on, and what is
//! tested:
//! 1. the geometry is timing-independent, so the law's wheel speeds are the controller's;
//! 2. the grid has nodes at every corner (where the law stops if the acceleration is limited)
//!    and every break of the geometry (layer edges, the start of sliding), and the node
//!    bounds are the least over the dense samples of the adjacent segments;
//! 3. just before the sign law starts sliding both chattering directions are constrained,
//!    since a sampled controller may start chattering a little early;
//! 4. the margin covers the zero-order hold: the sampled sign law's chattering drifts the
//!    heading from the sliding average by a term that grows faster than
//!    $v\thinspace \delta t/(L\sin\phi)$. The property test holds $\gamma = 1$ for random robots and
//!    paths at $v\thinspace \delta t \le 5\cdot10^{-4} L\sin\phi$; the Section V robot at 1 kHz
//!    ($v\thinspace \delta t \approx 0.012\thinspace L\sin\phi$) holds it too. Faster holds call for a larger margin
//!    or the boundary layer;
//! 5. the start is well conditioned. The heading's equilibrium $\beta = \theta_c$ is unstable:
//!    from a narrow band of start headings the heading stays near it along much of the path,
//!    and any perturbation, the hold's or a real robot's, grows by up to
//!    $e^{\sigma/(L\sin\phi)}$. No offline law is robust there. The property test measures
//!    the amplification of a start-heading error with a second geometry and leaves out starts
//!    above 100, where a start heading a few hundredths of a radian away would follow
//!    another law.
//!
//! # Optimality of the reachability pass
//! The greedy forward pass is exactly optimal when every bound that decides its choice rises
//! with the current state (the greedy sequence then dominates every feasible one; proof in
//! the reachability module). Where a wheel nearly stops in a heading transient a falling
//! bound can decide it; the pass then solves a window of a few dozen nodes around that stage
//! exactly (the window's time-optimal problem with its entry at most the greedy state and its
//! exit in the controllable set, by a primal-dual interior-point method on the problem's
//! tridiagonal structure, `banded`) and splices it in when the window enters at the greedy
//! state and leaves at the top of the controllable set, which certifies the splice (see
//! `windowed`); the window grows until it does (threefold in distance, so that a graded grid,
//! dense in the transient, grows it as a uniform one would). The law is the optimum of the discretised problem from any
//! start, at nearly O(N): status `Exact` when no window was needed, `Solved` otherwise. From a
//! steady start on the path no wheel stops and the pass certifies itself.
//!
//! # References
//! D. Verscheure, B. Demeulenaere, J. Swevers, J. De Schutter, M. Diehl, "Time-optimal path
//! tracking for robots: a convex optimization approach", IEEE TAC 54(10), 2009.
//! H. Pham, Q.-C. Pham, "A new approach to time-optimal path parameterization based on
//! reachability analysis", IEEE T-RO 34(3), 2018.

pub(crate) mod band;
pub(crate) mod banded;
pub(crate) mod chain;
pub(crate) mod convex;
pub(crate) mod discretise;
pub(crate) mod grid;
pub(crate) mod problem;
pub(crate) mod reachability;
pub(crate) mod refiner;
pub(crate) mod results;
pub(crate) mod settings;
pub(crate) mod shared;
pub(crate) mod timing;
pub(crate) mod warp;
pub(crate) mod windowed;

pub use refiner::Refiner;
pub use results::{
    Objective, ObjectiveKind, Refined, Report, ScheduleDeviation, SolveStatus, SolverInfo,
};
pub use settings::{
    Boundary, Grid, Limits, RefineSettings, Spacing, TimeOptimalSolver, DEFAULT_MARGIN,
    DEFAULT_PERIOD, MAX_GRID, ROUNDING_EXCESS,
};
pub use shared::{
    shared_time_optimal, SharedMember, SharedRefined, SharedSettings, MAX_SHARED_SEGMENTS,
};
pub use timing::RefinedTiming;

pub(crate) use settings::check_period;
