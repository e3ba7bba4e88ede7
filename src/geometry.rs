//! The closed-loop geometry: the curve $(X, Y, \beta)$ the Theorem III controller drives,
//! as a function of the distance travelled, before any timing is chosen.
//!
//! The robot is driftless and the commanded direction $\theta_c$ depends on position only
//! ([`crate::steering::SteeringSettings`]), so with the distance travelled by the CoM,
//! $d\sigma = v\thinspace dt$, the closed loop (eq. 19 with eq. 1) is
//! $$\frac{dX}{d\sigma} = \cos\theta_c,\quad \frac{dY}{d\sigma} = \sin\theta_c,\quad
//! \frac{d\beta}{d\sigma} = -\frac{\sin(\theta_c - \beta)}{L\sin\phi},$$
//! whatever the speed law $v$. The heading therefore relaxes towards $\theta_c + \pi$ (the
//! robot drives backwards, CoM ahead of the axle) at a rate up to $1/(L\sin\phi)$ per metre,
//! about 34 /m for the robot of Table I. This is what makes an offline time-warp exact: the
//! wheel speeds are $u = \dot\sigma\thinspace  q^\prime(\sigma)$ with $q'(\sigma) = B_V(\beta(\sigma))^{-1}
//! (\cos\theta_c, \sin\theta_c)$, whatever $\dot\sigma$ turns out to be.
//!
//! # Integration
//! 1. Classical RK4 with step-size control: the embedded third-order solution
//!    $y + h(k_1/6 + k_2/3 + k_3/3 + k_5/6)$, $k_5 = f(y_{n+1})$, differs from RK4's by
//!    $h(k_4 - k_5)/6$, an error estimate that costs nothing (the right-hand side at the new node
//!    is needed there anyway and is the next step's $k_1$). Steps are at most half the
//!    relaxation length ($0.5\thinspace L\sin\phi$, and $0.5\thinspace \varepsilon/\eta$ in a boundary layer),
//!    inside RK4's stability region; they are short through transients and long where the
//!    heading has settled.
//! 2. With the sign law, the reaching phase keeps $\operatorname{sgn}(G)$ fixed; the step that
//!    crosses $G = 0$ is cut at the crossing (bisection on the step length). From there the
//!    robot slides along the path: the Filippov average of the two directions
//!    $\theta_t \pm \eta$ gives $ds/d\sigma = \cos\eta$ and
//!    $d\beta/d\sigma = -\cos\eta\thinspace \sin(\theta_t - \beta)/(L\sin\phi)$. The wheel-speed
//!    constraints downstream then cover both chattering directions. While sliding, the steps
//!    are taken in the path's own parameter where it has one (a spline's chord parameter:
//!    no arc-length inversion per stage), on the heading's unit vector (no sine or cosine
//!    per stage), and end at the spline's knots, where RK4's error estimate would not see
//!    the loss of order.
//! 3. Steps are also cut where the projection reaches a corner of the path
//!    ([`Path::corners`]), with one node on each side of the jump in direction, and where
//!    it reaches the end of the path.
//! 4. Every node stores the $\sigma$-derivatives of its quantities, so samples between nodes
//!    are cubic Hermite interpolants (fourth-order accurate, like the integrator).

use std::sync::Arc;

use nalgebra::Vector2;

use crate::error::{positive, Error, Result, Why};
use crate::path::{Frame, NativeParameter, Path, Projection};
use crate::robot::{Robot, WheelSpeeds};
use crate::steering::{Pose, SteeringSettings, Switching};
use crate::warning::{Uncertified, Warning};

/// The largest heading swing per control tick, at the limit's speed, for which
/// [`ClosedLoopGeometry::tick_inflation`] bounds the sampled loop (rad).
pub const MAX_TICK_SWING: f64 = 0.1;

/// The largest relaxation of the heading per control tick, $\lambda$ of
/// [`ClosedLoopGeometry::tick_inflation`], for which it bounds the sampled loop.
pub const MAX_TICK_RELAXATION: f64 = 0.1;

/// A heading within this angle (rad) of the commanded direction $\theta_c$, its unstable
/// equilibrium, turns round ([`ClosedLoopGeometry::uncertified`]). Away from it the heading
/// relaxes towards $\theta_c + \pi$ at a rate $|\sin(\beta - \theta_c)|/(L\sin\phi)$ of at
/// least $\sin(\pi/4)$ of its largest, the way it would from the steady heading: a square
/// corner, where the commanded direction turns by a right angle and the sign law's $\eta$
/// more, is not a turn round; a near-reversal is.
pub const TURN_ROUND_BAND: f64 = std::f64::consts::FRAC_PI_4;

/// With the boundary layer, the smallest $\phi$ (rad) for which the sampled loop is
/// certified: below it a heading error costs the wheels $1/\tan\phi$ times over and the
/// sampled loop may ask a little more than [`ClosedLoopGeometry::tick_inflation`] bounds.
pub const CERTIFIED_MIN_PHI: f64 = 0.05;

/// With the boundary layer, the smallest relaxation length $L\sin\phi$ (m) for which a start
/// that turns the robot round is certified for the sampled loop.
pub const CERTIFIED_MIN_RELAXATION: f64 = 1e-3;

/// What the sampled controller asks beyond the curve at one sample
/// ([`ClosedLoopGeometry::tick_inflation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInflation {
    /// The factor $F \ge 1$ on the wheel speeds per unit speed.
    pub factor: f64,
    /// How near the period is to the longest for which $F$ holds: at most 1 where it
    /// holds, and the period over `strain` is that longest period.
    pub strain: f64,
}

/// Options of the geometry integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryOptions {
    /// Largest internal step (m of travel); `None` picks $0.5\thinspace L\sin\phi$ (and
    /// $0.5\thinspace \varepsilon/\eta$ for a boundary layer).
    pub max_step: Option<f64>,
    /// Local error allowed per step (m, rad), estimated by the embedded third-order formula.
    /// Default $10^{-6}$, which keeps the wheel speed per unit speed far inside the default
    /// margin (`cargo run --release --example heading_tolerance` and the benchmark report
    /// measure how far). With `margin: 0` the wheel-speed error is what the limit may be
    /// exceeded by: pass a smaller tolerance there.
    pub tolerance: f64,
    /// Give up when the robot has travelled this many times the path length plus its initial
    /// distance from the path without reaching the end. Default 20.
    pub max_travel_factor: f64,
}

impl Default for GeometryOptions {
    fn default() -> Self {
        GeometryOptions {
            max_step: None,
            tolerance: 1e-6,
            max_travel_factor: 20.0,
        }
    }
}

/// The closed-loop state at one travelled distance $\sigma$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometrySample {
    /// Distance travelled by the CoM, $\sigma$ (m).
    pub sigma: f64,
    /// CoM position.
    pub point: Vector2<f64>,
    /// Heading $\beta$ (rad, continuous: not wrapped).
    pub heading: f64,
    /// $d\beta/d\sigma$.
    pub heading_rate: f64,
    /// Arc length of the CoM's projection onto the path.
    pub s: f64,
    /// $ds/d\sigma$.
    pub s_rate: f64,
    /// Signed lateral offset $G$.
    pub offset: f64,
    /// Commanded direction $\theta_c$; in sliding, the path tangent $\theta_t$ (continuous).
    pub direction: f64,
    /// $d\theta_c/d\sigma$.
    pub direction_rate: f64,
    /// Whether the sign law is sliding (chattering between $\theta_t \pm \eta$).
    pub sliding: bool,
}

/// The wheel path at one $\sigma$: wheel speeds per unit CoM speed, $q^\prime(\sigma)$, and their
/// derivative $q^{\prime\prime}(\sigma)$, for each direction the controller may command there (two while
/// the sign law chatters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelPath {
    /// $q^\prime(\sigma)$ for each direction: $u = \dot\sigma\thinspace q^\prime$.
    pub first: [WheelSpeeds; 2],
    /// $q^{\prime\prime}(\sigma)$: $\dot u = \ddot\sigma\thinspace q^\prime + \dot\sigma^2 q^{\prime\prime}$.
    pub second: [WheelSpeeds; 2],
    /// $\partial q^\prime/\partial\psi$ for each direction, $\psi = \theta_c - \beta$: how the
    /// wheel speeds per unit speed change with the heading
    /// ($q^{\prime\prime} = (\theta_c^\prime - \beta^\prime)\thinspace\partial q^\prime/\partial\psi$).
    pub turning: [WheelSpeeds; 2],
    /// How many of the two entries are used (1 or 2).
    pub count: usize,
}

impl WheelPath {
    /// $\max_i |q^\prime_i|$ over the directions: wheel speed per unit CoM speed.
    pub fn max_rate(&self) -> f64 {
        self.first[..self.count]
            .iter()
            .map(WheelSpeeds::max_abs)
            .fold(0.0, f64::max)
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    sigma: f64,
    /// The state at `sigma`.
    value: LoopState,
    /// Its derivative with respect to `sigma`.
    rate: LoopState,
    sliding: bool,
}

/// The closed loop's state at one travelled distance (or its rate of change along it): CoM
/// position, heading $\beta$, the projection's arc length $s$, the lateral offset $G$ and
/// the commanded direction $\theta_c$.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct LoopState {
    x: f64,
    y: f64,
    heading: f64,
    s: f64,
    offset: f64,
    direction: f64,
}

impl LoopState {
    /// The integrated part of the free motion, $(x, y, \beta)$.
    fn pose(&self) -> [f64; 3] {
        [self.x, self.y, self.heading]
    }

    fn to_array(self) -> [f64; 6] {
        [
            self.x,
            self.y,
            self.heading,
            self.s,
            self.offset,
            self.direction,
        ]
    }

    fn from_array(a: [f64; 6]) -> Self {
        LoopState {
            x: a[0],
            y: a[1],
            heading: a[2],
            s: a[3],
            offset: a[4],
            direction: a[5],
        }
    }
}

/// The closed-loop curve of a robot under the Theorem III direction law.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use diffdrive_refine::prelude::*;
/// use diffdrive_refine::path::wrap_angle;
/// use nalgebra::Vector2;
/// let path = Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?);
/// let start = Pose::new(0.0, 0.1, 0.0)?;
/// let geo = ClosedLoopGeometry::new(Robot::table_i(), path, start, SteeringSettings::default())?;
/// // The robot ends on the path, driving backwards (heading = tangent + pi).
/// let end = geo.sample(geo.travel());
/// assert!(end.offset.abs() < 1e-9);
/// assert!((wrap_angle(end.heading - std::f64::consts::PI)).abs() < 1e-6);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct ClosedLoopGeometry {
    robot: Robot,
    steering: SteeringSettings,
    nodes: Vec<Node>,
    corners: Vec<f64>,
    breaks: Vec<f64>,
    /// sin and cos of eta, for the two chattering directions of every sample.
    eta_sin_cos: (f64, f64),
    /// The robot's constants every sample's rows use: $1/r$, $k = 1/\tan\phi$,
    /// $1/(L\sin\phi)$ and the amplitude $\sqrt{1 + k^2}/r$ of a wheel's rate.
    rows: RowConstants,
    /// [`turning_roots`](Self::turning_roots), computed at its first use.
    turning: std::sync::OnceLock<Vec<f64>>,
}

/// Per-robot constants of the wheel path's rows, computed once (the refiner reads them at
/// every dense sample).
#[derive(Debug, Clone, Copy)]
struct RowConstants {
    inv_r: f64,
    k: f64,
    inv_axle: f64,
    amplitude: f64,
}

impl RowConstants {
    fn of(robot: &Robot) -> Self {
        let (r, k) = (robot.wheel_radius(), robot.lateral_cost());
        RowConstants {
            inv_r: 1.0 / r,
            k,
            inv_axle: 1.0 / robot.axle_offset(),
            amplitude: (1.0 + k * k).sqrt() / r,
        }
    }
}

struct Integrator<'a> {
    path: &'a dyn Path,
    /// Where the sliding phase steps.
    chart: Chart<'a>,
    steering: &'a SteeringSettings,
    /// 1 / (L sin phi).
    relax: f64,
    hint: f64,
    /// The last frame evaluated while sliding, by the chart's parameter: a step's last
    /// right-hand side and the node it accepts read the same one.
    frame: std::cell::Cell<(f64, Frame)>,
    /// The last $c^\prime(p)$, by the chart's parameter: an RK4 step's two middle stages
    /// read the same one.
    velocity: std::cell::Cell<(f64, Vector2<f64>)>,
}

/// The parameter $p$ the sliding phase steps in: the path's own
/// ([`Path::native`]) where it has one, so that a step reads $c^\prime(p)$ instead of
/// inverting the arc length four times; else the arc length. With $ds/dp = \Vert
/// c^\prime\Vert$, $d\beta/dp = \omega = -\Vert c^\prime\Vert \sin(\theta_t - \beta)/(L\sin\phi)
/// = -(c^\prime_y\cos\beta - c^\prime_x\sin\beta)/(L\sin\phi)$. The integrated state is the
/// heading's unit vector $e = (\cos\beta, \sin\beta)$, $de/dp = \omega\thinspace (-e_y, e_x)$,
/// renormalised after each step: its right-hand side needs no sine or cosine.
#[derive(Clone, Copy)]
enum Chart<'a> {
    ArcLength(&'a dyn Path),
    Native(&'a dyn NativeParameter),
}

impl Chart<'_> {
    /// The chart of `path`: its own parameter when it has one and no corners (a step is
    /// cut at a corner by its arc length).
    fn of(path: &dyn Path) -> Chart<'_> {
        match path.native() {
            Some(native) if path.corners().is_empty() => Chart::Native(native),
            _ => Chart::ArcLength(path),
        }
    }

    fn p_at(&self, s: f64) -> f64 {
        match self {
            Chart::ArcLength(_) => s,
            Chart::Native(n) => n.parameter_at(s),
        }
    }

    fn s_at(&self, p: f64) -> f64 {
        match self {
            Chart::ArcLength(_) => p,
            Chart::Native(n) => n.arc_length_at(p),
        }
    }

    /// Where the chart's parameter is less smooth: steps are cut there.
    fn breaks(&self) -> Vec<f64> {
        match self {
            Chart::ArcLength(_) => Vec::new(),
            Chart::Native(n) => n.breaks(),
        }
    }

    /// $ds/dp$.
    fn speed(&self, p: f64) -> f64 {
        match self {
            Chart::ArcLength(_) => 1.0,
            Chart::Native(n) => n.velocity(p).norm(),
        }
    }
}

impl Integrator<'_> {
    fn project(&mut self, x: f64, y: f64) -> Projection {
        let pr = self.path.project(Vector2::new(x, y), Some(self.hint));
        self.hint = pr.s;
        pr
    }

    /// Commanded direction, with the sign of the reaching phase frozen when given.
    fn direction(&self, pr: &Projection, frozen_sign: Option<f64>) -> f64 {
        match frozen_sign {
            Some(sg) => pr.tangent_angle - self.steering.eta * sg,
            None => self.steering.direction(pr),
        }
    }

    /// Right-hand side in free (non-sliding) motion: (dx, dy, dbeta).
    fn free_rhs(&mut self, y: [f64; 3], frozen: Option<f64>) -> [f64; 3] {
        let pr = self.project(y[0], y[1]);
        let th = self.direction(&pr, frozen);
        let (sin, cos) = th.sin_cos();
        [cos, sin, -(th - y[2]).sin() * self.relax]
    }

    /// One RK4 step of length `h` from `y`, whose right-hand side `k1` the caller has: every
    /// trial step of an event search starts from the same state.
    /// Also returns the last stage `k4`, for the error estimate.
    fn free_step(
        &mut self,
        y: [f64; 3],
        k1: [f64; 3],
        h: f64,
        frozen: Option<f64>,
    ) -> ([f64; 3], [f64; 3]) {
        let add =
            |a: [f64; 3], k: [f64; 3], c: f64| [a[0] + c * k[0], a[1] + c * k[1], a[2] + c * k[2]];
        let k2 = self.free_rhs(add(y, k1, 0.5 * h), frozen);
        let k3 = self.free_rhs(add(y, k2, 0.5 * h), frozen);
        let k4 = self.free_rhs(add(y, k3, h), frozen);
        let mut out = y;
        for i in 0..3 {
            out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        (out, k4)
    }

    /// The path's frame at the chart's parameter `p`, the last one again when it is asked
    /// twice.
    fn frame(&self, p: f64) -> Frame {
        let (at, f) = self.frame.get();
        if at == p {
            return f;
        }
        let f = match self.chart {
            Chart::ArcLength(path) => path.frame(p),
            Chart::Native(n) => n.frame_at(p),
        };
        self.frame.set((p, f));
        f
    }

    /// $c^\prime(p)$ of the chart (the unit tangent for the arc length), the last one again
    /// when it is asked twice.
    fn velocity(&self, p: f64) -> Vector2<f64> {
        let (at, v) = self.velocity.get();
        if at == p {
            return v;
        }
        let v = match self.chart {
            Chart::ArcLength(_) => self.frame(p).tangent(),
            Chart::Native(n) => n.velocity(p),
        };
        self.velocity.set((p, v));
        v
    }

    /// $\omega = d\beta/dp$ with the heading's unit vector `e`.
    fn slide_omega(&self, p: f64, e: Vector2<f64>) -> f64 {
        let v = self.velocity(p);
        -(v.y * e.x - v.x * e.y) * self.relax
    }

    /// Sliding right-hand side in the chart's parameter: $de/dp$.
    fn slide_rhs(&self, p: f64, e: Vector2<f64>) -> Vector2<f64> {
        self.slide_omega(p, e) * Vector2::new(-e.y, e.x)
    }

    /// One RK4 step in `p` from `e` with right-hand side `k1` there; also returns `k4`.
    fn slide_step(
        &self,
        p: f64,
        e: Vector2<f64>,
        k1: Vector2<f64>,
        h: f64,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let k2 = self.slide_rhs(p + 0.5 * h, e + 0.5 * h * k1);
        let k3 = self.slide_rhs(p + 0.5 * h, e + 0.5 * h * k2);
        let k4 = self.slide_rhs(p + h, e + h * k3);
        (e + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), k4)
    }

    /// A node in free motion, with analytic sigma-derivatives.
    fn free_node(&mut self, sigma: f64, y: [f64; 3], frozen: Option<f64>, prev_theta: f64) -> Node {
        let pr = self.project(y[0], y[1]);
        let th = unwrap_near(self.direction(&pr, frozen), prev_theta);
        let (dg, cos_rel) = (th - pr.tangent_angle).sin_cos();
        // Beyond an end the projection stays clamped there; on the end's normal line it moves
        // with the robot when the robot moves inwards (a start exactly on the path's start).
        let rate = cos_rel / (1.0 - pr.curvature * pr.offset);
        let pinned = |outwards: f64| {
            let (sin, cos) = pr.tangent_angle.sin_cos();
            let along = (Vector2::new(y[0], y[1]) - pr.point).dot(&Vector2::new(cos, sin));
            along * outwards > 0.0 || (along == 0.0 && rate * outwards > 0.0)
        };
        let clamped = (pr.s <= 0.0 && pinned(-1.0)) || (pr.s >= self.path.length() && pinned(1.0));
        let ds = if clamped { 0.0 } else { rate };
        let inside = match (self.steering.switching, frozen) {
            (Switching::BoundaryLayer(eps), None) => pr.offset.abs() < eps,
            _ => false,
        };
        let (th_sin, th_cos) = th.sin_cos();
        let mut node = Node {
            sigma,
            value: LoopState {
                x: y[0],
                y: y[1],
                heading: y[2],
                s: pr.s,
                offset: pr.offset,
                direction: th,
            },
            rate: LoopState {
                x: th_cos,
                y: th_sin,
                heading: -(th - y[2]).sin() * self.relax,
                s: ds,
                offset: dg,
                direction: 0.0,
            },
            sliding: false,
        };
        node.rate.direction = self.direction_rate_with(pr.curvature, &node, inside);
        node
    }

    /// $d\theta_c/d\sigma = \kappa\thinspace ds/d\sigma - (\eta/\varepsilon)\thinspace dG/d\sigma$ inside the layer.
    fn direction_rate_with(&self, curvature: f64, n: &Node, inside: bool) -> f64 {
        let layer = match self.steering.switching {
            Switching::BoundaryLayer(eps) if inside => self.steering.eta / eps,
            _ => 0.0,
        };
        curvature * n.rate.s - layer * n.rate.offset
    }

    /// The direction rate at a free node as seen from inside (or outside) the layer.
    fn direction_rate(&self, n: &Node, inside: bool) -> f64 {
        self.direction_rate_with(self.path.curvature(n.value.s), n, inside)
    }

    /// A sliding node at arc length `s`, where the path's frame is `f`.
    fn slide_node(&self, sigma: f64, s: f64, f: Frame, beta: f64, prev_theta: f64) -> Node {
        let th = unwrap_near(f.tangent_angle, prev_theta);
        let ce = self.steering.eta.cos();
        let rate = -ce * (f.tangent_angle - beta).sin() * self.relax;
        self.slide_node_with(sigma, s, (f, f.tangent()), (beta, rate), th)
    }

    /// A sliding node with the path's frame and unit tangent there, the heading and its
    /// rate, and the tangent angle unwrapped.
    fn slide_node_with(
        &self,
        sigma: f64,
        s: f64,
        (f, t): (Frame, Vector2<f64>),
        (beta, rate): (f64, f64),
        th: f64,
    ) -> Node {
        let ce = self.steering.eta.cos();
        Node {
            sigma,
            value: LoopState {
                x: f.point.x,
                y: f.point.y,
                heading: beta,
                s,
                offset: 0.0,
                direction: th,
            },
            rate: LoopState {
                x: ce * t.x,
                y: ce * t.y,
                heading: rate,
                s: ce,
                offset: 0.0,
                direction: f.curvature * ce,
            },
            sliding: true,
        }
    }
}

/// What the two phases of the integration share: the integrator, the step controller's
/// settings and state, and the loop built so far. The step controller is RK4 with the
/// embedded third-order estimate $h/6\thinspace |k_4 - k_5|$, $k_5$ the right-hand side at the new
/// node (needed there anyway, and the next step's $k_1$).
struct Run<'a> {
    it: Integrator<'a>,
    len: f64,
    corners: Vec<f64>,
    ctl: Controller,
    sigma: f64,
    /// The next step.
    h: f64,
    nodes: Vec<Node>,
    corner_sigmas: Vec<f64>,
    breaks: Vec<f64>,
}

/// The step controller's tolerance and step bounds, and the travel after which the path's
/// end counts as not reached.
#[derive(Debug, Clone, Copy)]
struct Controller {
    tol: f64,
    h_min: f64,
    h_max: f64,
    budget: f64,
}

/// The first of `corners` strictly ahead of arc length `s`.
fn corner_after(corners: &[f64], s: f64) -> f64 {
    corners
        .iter()
        .copied()
        .find(|&c| c > s + 1e-12 * (1.0 + c))
        .unwrap_or(f64::INFINITY)
}

/// The step's error estimate from the last stage `k4` and the right-hand side `k5` at the
/// new node.
fn gap(k4: &[f64], k5: &[f64], h: f64) -> f64 {
    h / 6.0
        * k4.iter()
            .zip(k5)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
}

impl Run<'_> {
    /// What a step's error `err` shrinks the next step by (when it is refused) and grows it by.
    fn factors(tol: f64) -> (impl Fn(f64) -> f64, impl Fn(f64) -> f64) {
        let shrink = move |err: f64| (0.9 * (tol / err).sqrt().sqrt()).clamp(0.1, 0.9);
        let grow = move |err: f64| {
            if err > 0.0 {
                (0.9 * (tol / err).sqrt().sqrt()).clamp(0.2, 4.0)
            } else {
                4.0
            }
        };
        (shrink, grow)
    }

    /// Free motion from `start` (projected at `p0`): the boundary layer all the way, or the
    /// sign law's reaching phase. `None` when it reaches the path's end; else the node where
    /// the sign law starts sliding.
    fn reach(&mut self, start: Pose, p0: &Projection, sign_law: bool) -> Result<Option<Node>> {
        let Run {
            it,
            len,
            corners,
            ctl,
            sigma: sigma_out,
            h: h_out,
            nodes,
            corner_sigmas,
            breaks,
        } = self;
        let (steering, len, ctl) = (it.steering, *len, *ctl);
        let budget = ctl.budget;
        let (mut sigma, mut h) = (*sigma_out, *h_out);
        let corner_after = |s: f64| corner_after(corners, s);
        let mut y = [start.x, start.y, start.heading];
        let first_theta = steering.direction(p0);
        let mut sg = sign(p0.offset);
        let frozen = |sg: f64| if sign_law { Some(sg) } else { None };
        // Where the right-hand side is smooth: one side of G = 0 (sign law), or inside or
        // outside the layer. Steps are cut where the region changes, so RK4 keeps its order.
        let region = |g: f64| match steering.switching {
            Switching::Sign => sign(g),
            Switching::BoundaryLayer(eps) if g.abs() < eps => 0.0,
            Switching::BoundaryLayer(_) => 2.0 * sign(g),
        };
        let mut node = it.free_node(0.0, y, frozen(sg), first_theta);
        let mut sliding = sign_law && sg == 0.0;
        if sliding {
            node = it.slide_node(0.0, p0.s, it.path.frame(p0.s), start.heading, first_theta);
        }
        nodes.push(node);
        let mut k1 = it.free_rhs(y, frozen(sg));
        let mut k1_sign = sg;

        // Free motion (boundary layer, or the sign law's reaching phase).
        while !sliding {
            if node.value.s >= len {
                (*sigma_out, *h_out) = (sigma, h);
                return Ok(None);
            }
            if sigma > budget || nodes.len() as f64 > 2.0 * MAX_STEPS {
                return Err(Error::EndNotReached {
                    travelled: sigma,
                    s: node.value.s,
                    length: len,
                });
            }
            if k1_sign != sg {
                k1 = it.free_rhs(y, frozen(sg));
                k1_sign = sg;
            }
            let rg = region(node.value.offset);
            let corner = corner_after(node.value.s);
            let event = |n: &Node| region(n.value.offset) != rg || n.value.s >= len.min(corner);
            let from = (y, k1, sigma, node.value.direction);
            let (next, mut nn, hn, cut) = step_to_event(it, from, frozen(sg), (&mut h, ctl), event);
            if let Some(before) = cut {
                if nn.value.s >= len {
                    nn.value.s = len;
                } else if nn.value.s >= corner {
                    // The direction jumps at a corner: one node just before it, one after.
                    let (ylo, _) = it.free_step(y, k1, before, frozen(sg));
                    nodes.push(it.free_node(sigma + before, ylo, frozen(sg), node.value.direction));
                    corner_sigmas.push(sigma + hn);
                } else if sign_law {
                    // Two nodes at the switch, one per side: the derivatives jump there, and
                    // each interpolating interval must see only its own side's.
                    sliding = true;
                    nodes.push(nn);
                    breaks.push(sigma + hn);
                    let f = it.path.frame(nn.value.s);
                    nn = it.slide_node(sigma + hn, nn.value.s, f, next[2], nn.value.direction);
                } else {
                    // At the layer's edge the derivative of theta_c jumps: the interval before
                    // it gets the derivative from the side it came from.
                    let mut before = nn;
                    before.rate.direction = it.direction_rate(&nn, rg == 0.0);
                    nodes.push(before);
                    breaks.push(sigma + hn);
                }
            }
            sigma += hn;
            y = next;
            node = nn;
            nodes.push(node);
            k1 = node.rate.pose();
            sg = sign(node.value.offset);
        }

        (*sigma_out, *h_out) = (sigma, h);
        Ok(Some(node))
    }

    /// Sliding along the path from `node` (the sign law only) to its end, in steps of the
    /// [`Chart`]'s parameter $p$: the arc length follows from $p$, and the travel from
    /// $ds/d\sigma = \cos\eta$.
    fn slide(&mut self, mut node: Node) -> Result<()> {
        let Run {
            it,
            len,
            corners,
            ctl,
            sigma: sigma_out,
            h: h_out,
            nodes,
            corner_sigmas,
            ..
        } = self;
        let len = *len;
        let Controller {
            tol,
            h_min,
            h_max,
            budget,
        } = *ctl;
        let (shrink, grow) = Self::factors(tol);
        let chart = it.chart;
        let ce = it.steering.eta.cos();
        let (sigma0, s0) = (*sigma_out, node.value.s);
        let mut sigma = sigma0;
        let p_end = chart.p_at(len);
        let mut p = chart.p_at(s0);
        let mut beta = node.value.heading;
        let mut e = Vector2::new(beta.cos(), beta.sin());
        let mut k = it.slide_rhs(p, e);
        // RK4's error estimate is blind to a right-hand side that changes with p alone
        // (k4 = k5 there); within a spline's piece that change is a polynomial RK4
        // integrates, across a knot it is not, so steps end at the knots.
        let knots = chart.breaks();
        let ahead = |b: f64, p: f64| b > p + 1e-12 * (1.0 + b.abs());
        let mut knot = knots.partition_point(|&b| !ahead(b, p));
        // Steps are controlled in travel: dp/dsigma = cos(eta) / |c'(p)|.
        let to_p = |h: f64, v: f64| h * ce / v;
        let mut v = chart.speed(p);
        let mut hp = to_p(*h_out, v);
        while p < p_end {
            if sigma > budget || nodes.len() as f64 > 2.0 * MAX_STEPS {
                return Err(Error::EndNotReached {
                    travelled: sigma,
                    s: node.value.s,
                    length: len,
                });
            }
            let corner = corner_after(corners, node.value.s);
            let corner_p = if corner.is_finite() {
                chart.p_at(corner)
            } else {
                f64::INFINITY
            };
            while knot < knots.len() && !ahead(knots[knot], p) {
                knot += 1;
            }
            let next_knot = knots.get(knot).copied().unwrap_or(f64::INFINITY);
            let room = p_end.min(corner_p).min(next_knot) - p;
            let (p_min, p_max) = (to_p(h_min, v), to_p(h_max, v));
            hp = hp.min(p_max);
            let (next, k_next, hn) = loop {
                let hn = hp.min(room);
                let (en, k4) = it.slide_step(p, e, k, hn);
                let k5 = it.slide_rhs((p + hn).min(p_end), en);
                let err = hn / 6.0 * (k4 - k5).amax();
                if err <= tol || hn <= p_min {
                    if hn == hp {
                        hp = (hp * grow(err)).min(p_max);
                    }
                    break (en, k5, hn);
                }
                hp = (hn * shrink(err)).max(p_min);
            };
            let stepped = p + hn;
            p = stepped;
            // The step keeps |e| = 1 to its error; the heading is e's angle.
            e = next.normalize();
            beta = unwrap_near(e.y.atan2(e.x), beta);
            if p_end - p < 1e-12 * (1.0 + p_end.abs()) {
                p = p_end;
            }
            let s = if p >= p_end { len } else { chart.s_at(p) };
            sigma = sigma0 + (s - s0) / ce;
            if p < p_end && corner.is_finite() && (corner_p - p).abs() <= 1e-12 * (1.0 + corner_p) {
                // The tangent jumps at a corner: one node with the old tangent, one with the new.
                let f = it.frame(corner_p - 1e-12 * (1.0 + corner_p));
                let before = it.slide_node(sigma, corner, f, beta, node.value.direction);
                nodes.push(before);
                corner_sigmas.push(sigma);
                p = corner_p;
                node = it.slide_node(sigma, corner, it.frame(p), beta, before.value.direction);
                nodes.push(node);
                k = it.slide_rhs(p, e);
                continue;
            }
            if p != stepped {
                k = it.slide_rhs(p, e);
            } else {
                k = k_next;
            }
            // The node's heading rate from omega: d beta/d sigma = omega cos(eta) / |c'|.
            let vel = it.velocity(p);
            v = vel.norm();
            let omega = it.slide_omega(p, e);
            let f = it.frame(p);
            let th = unwrap_near(f.tangent_angle, node.value.direction);
            node = it.slide_node_with(sigma, s, (f, vel / v), (beta, omega * ce / v), th);
            nodes.push(node);
        }
        *sigma_out = sigma;
        *h_out = hp * v / ce;
        Ok(())
    }
}

/// One accepted step of free motion from state `y` (right-hand side `k1`) at `sigma`, the
/// commanded direction `theta` there: RK4 under the step controller (`h` the trial step, set
/// to the next; `ctl`), cut by bisection at the first event (`event` of a
/// node: a region change of the right-hand side, a corner, the path's end). Returns the new
/// state, its node, the step taken and, when cut, the part of the trial step before the
/// event.
fn step_to_event(
    it: &mut Integrator<'_>,
    (y, k1, sigma, theta): ([f64; 3], [f64; 3], f64, f64),
    frozen: Option<f64>,
    (h, ctl): (&mut f64, Controller),
    event: impl Fn(&Node) -> bool,
) -> ([f64; 3], Node, f64, Option<f64>) {
    let Controller {
        tol, h_min, h_max, ..
    } = ctl;
    let (shrink, grow) = Run::factors(tol);
    loop {
        let (yy, k4) = it.free_step(y, k1, *h, frozen);
        let cand = it.free_node(sigma + *h, yy, frozen, theta);
        if event(&cand) {
            // Cut the step at the first event: a region change, a corner or s = L.
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..EVENT_BISECTIONS {
                let mid = 0.5 * (lo + hi);
                let (ym, _) = it.free_step(y, k1, *h * mid, frozen);
                if event(&it.free_node(sigma + *h * mid, ym, frozen, theta)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let hc = *h * hi;
            let (yc, k4c) = it.free_step(y, k1, hc, frozen);
            let cc = it.free_node(sigma + hc, yc, frozen, theta);
            if gap(&k4c, &cc.rate.pose(), hc) > tol && hc > h_min {
                *h = 0.5 * hc;
                continue;
            }
            return (yc, cc, hc, Some(*h * lo));
        }
        let err = gap(&k4, &cand.rate.pose(), *h);
        if err <= tol || *h <= h_min {
            let taken = *h;
            *h = (*h * grow(err)).min(h_max);
            return (yy, cand, taken, None);
        }
        *h = (*h * shrink(err)).max(h_min);
    }
}

/// The derivatives in $t$ of the cubic Hermite basis on $[0, 1]$ at `t`: the weights of the
/// start value, the start slope, the end value and the end slope (slopes per unit $t$).
fn hermite_slopes(t: f64) -> (f64, f64, f64, f64) {
    let t2 = t * t;
    (
        6.0 * t2 - 6.0 * t,
        3.0 * t2 - 4.0 * t + 1.0,
        -6.0 * t2 + 6.0 * t,
        3.0 * t2 - 2.0 * t,
    )
}

/// `a` shifted by a multiple of 2 pi to lie within pi of `reference`.
fn unwrap_near(a: f64, reference: f64) -> f64 {
    reference + crate::path::wrap_angle(a - reference)
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Largest step, in relaxation lengths: keeps RK4 well inside its stability region and the
/// cubic Hermite resampling between nodes accurate.
const MAX_STEP_FACTOR: f64 = 0.5;

/// Most integration steps a geometry may need (for the path and the initial distance).
const MAX_STEPS: f64 = 4.0e6;

/// Bisection iterations that cut a step at an event (2^-50 of a step).
const EVENT_BISECTIONS: usize = 50;

/// Half-width (rad) of the band of start headings around the heading's unstable equilibrium
/// that [`ClosedLoopGeometry::condition_start`] moves to its edge.
pub const UNSTABLE_HEADING_BAND: f64 = 0.1;

impl ClosedLoopGeometry {
    /// A start pose off the heading's unstable equilibrium, or `None` when `start` is off it
    /// already.
    ///
    /// The heading relaxes towards $\theta_c + \pi$ and is repelled from $\theta_c$ (the robot
    /// facing where its CoM is sent; while sliding, the path tangent): a robot placed on a
    /// path facing along it sits there. On the equilibrium the smooth closed loop stays put
    /// while a sampled controller's chattering, or any real disturbance, grows by
    /// $e^{\sigma/(L\sin\phi)}$ and turns the robot round at a place no offline law can
    /// predict. A start heading within [`UNSTABLE_HEADING_BAND`] of $\theta_c$ is therefore
    /// moved to the band's edge, on its own side ($+$ when exactly on it), so that the
    /// geometry and the controller turn the same way at the same place. The heading's error
    /// then grows by about $1/\text{band} = 10$ before the robot has turned.
    ///
    /// # Examples
    /// ```
    /// use std::sync::Arc;
    /// use diffdrive_refine::prelude::*;
    /// use diffdrive_refine::geometry::UNSTABLE_HEADING_BAND;
    /// use nalgebra::Vector2;
    /// let line = Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?;
    /// let facing_along = Pose::new(0.0, 0.0, 0.0)?;
    /// let moved = ClosedLoopGeometry::condition_start(&line, facing_along,
    ///                                                 &SteeringSettings::default());
    /// assert_eq!(moved.map(|p| p.heading), Some(UNSTABLE_HEADING_BAND));
    /// let steady = Pose::new(0.0, 0.0, std::f64::consts::PI)?;
    /// assert!(ClosedLoopGeometry::condition_start(&line, steady, &SteeringSettings::default())
    ///     .is_none());
    /// # Ok::<(), diffdrive_refine::Error>(())
    /// ```
    pub fn condition_start(
        path: &dyn Path,
        start: Pose,
        steering: &SteeringSettings,
    ) -> Option<Pose> {
        let dev =
            crate::path::wrap_angle(start.heading - Self::facing(path, start.position(), steering));
        if !(dev.abs() < UNSTABLE_HEADING_BAND) {
            return None;
        }
        let edge = if dev < 0.0 {
            -UNSTABLE_HEADING_BAND
        } else {
            UNSTABLE_HEADING_BAND
        };
        Some(Pose {
            heading: start.heading + (edge - dev),
            ..start
        })
    }

    /// The heading's unstable equilibrium $\theta_c$ for a robot at `position`: facing where
    /// the controller sends its CoM (on the path with the sign law, the tangent at the start's
    /// projection). The projection searches from the path's start.
    pub fn facing(path: &dyn Path, position: Vector2<f64>, steering: &SteeringSettings) -> f64 {
        let p0 = path.project(position, Some(0.0));
        let sliding = matches!(steering.switching, Switching::Sign) && p0.offset == 0.0;
        if sliding {
            p0.tangent_angle
        } else {
            steering.direction(&p0)
        }
    }

    /// Where the law of this loop is certified for the curve but not for the sampled loop
    /// that runs, as warnings ([`Uncertified`]). A robot that turns round (its heading within
    /// [`TURN_ROUND_BAND`] of its unstable equilibrium $\theta_c$) after a near-reversal of the
    /// path, or,
    /// with the boundary layer, from a start facing along it with a relaxation length below
    /// [`CERTIFIED_MIN_RELAXATION`], turns at another distance in the sampled loop than on
    /// the curve; with the boundary layer below [`CERTIFIED_MIN_PHI`] a heading error costs
    /// the wheels more than the per-tick bound allows for. Online scaling may act there.
    pub fn uncertified(&self) -> Vec<Warning> {
        let layer = matches!(self.steering.switching, Switching::BoundaryLayer(_));
        let len = self.nodes.last().map_or(0.0, |n| n.value.s);
        if layer && self.robot.phi() < CERTIFIED_MIN_PHI {
            return vec![Warning::NotCertified {
                from: 0.0,
                to: len,
                reason: Uncertified::CloseToAxle,
            }];
        }
        let turned = |n: &Node| {
            crate::path::wrap_angle(n.value.heading - n.value.direction).abs() < TURN_ROUND_BAND
        };
        // The start's own turn round is certified but for the boundary layer's short
        // relaxation lengths; one after a reversal never is.
        let start_certified = !(layer && self.robot.axle_offset() < CERTIFIED_MIN_RELAXATION);
        let mut out = vec![];
        let mut first = 0;
        for run in self.nodes.chunk_by(|a, b| turned(a) == turned(b)) {
            let next = first + run.len();
            if turned(&run[0]) && (first > 0 || !start_certified) {
                out.push(Warning::NotCertified {
                    from: run[0].value.s,
                    // To the node where the heading is back beyond the band.
                    to: self.nodes.get(next).map_or(len, |n| n.value.s),
                    reason: Uncertified::TurnRound,
                });
            }
            first = next;
        }
        out
    }

    /// The steady heading at `position`, $\theta_c + \pi$ in $(-\pi, \pi]$: the stable
    /// equilibrium the heading relaxes to (eq. 21), so that a robot started there has no
    /// heading transient.
    ///
    /// # Examples
    /// ```
    /// use diffdrive_refine::prelude::*;
    /// use nalgebra::Vector2;
    /// let line = Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?;
    /// let steady = ClosedLoopGeometry::steady_heading(&line, Vector2::zeros(),
    ///                                                 &SteeringSettings::default());
    /// assert_eq!(steady, std::f64::consts::PI);
    /// # Ok::<(), diffdrive_refine::Error>(())
    /// ```
    pub fn steady_heading(
        path: &dyn Path,
        position: Vector2<f64>,
        steering: &SteeringSettings,
    ) -> f64 {
        crate::path::wrap_angle(Self::facing(path, position, steering) + std::f64::consts::PI)
    }

    /// Whether a robot started at `start` turns round (its heading swings by more than
    /// $\pi/2$ on its way to the steady heading): it faces within $\pi/2$ of $\theta_c$, as a
    /// robot placed facing along the path does.
    pub fn turns_round(path: &dyn Path, start: Pose, steering: &SteeringSettings) -> bool {
        let dev =
            crate::path::wrap_angle(start.heading - Self::facing(path, start.position(), steering));
        dev.abs() < std::f64::consts::FRAC_PI_2
    }

    /// [`compute`](Self::compute) with the default [`GeometryOptions`].
    ///
    /// # Errors
    /// As [`compute`](Self::compute).
    pub fn new(
        robot: Robot,
        path: Arc<dyn Path>,
        start: Pose,
        steering: SteeringSettings,
    ) -> Result<Self> {
        Self::compute(robot, path, start, steering, GeometryOptions::default())
    }

    /// Integrates the closed loop from `start` until the projection reaches the end of `path`.
    ///
    /// # Errors
    /// Invalid `steering` or `options` ([`Error::OutOfRange`], [`Error::NotPositive`]),
    /// [`Error::StartAtEnd`] when the start projects onto the path's end (the robot would not
    /// move), [`Error::Unsupported`] when the path needs more than 4 million steps at the
    /// robot's scale, and [`Error::EndNotReached`] when the robot travels
    /// `max_travel_factor` times the path length without reaching the end.
    pub fn compute(
        robot: Robot,
        path: Arc<dyn Path>,
        start: Pose,
        steering: SteeringSettings,
        options: GeometryOptions,
    ) -> Result<Self> {
        steering.validate()?;
        Pose::new(start.x, start.y, start.heading)?;
        positive("max_travel_factor", options.max_travel_factor)?;
        let tol = positive("tolerance", options.tolerance)?;
        // The relaxation length: L sin(phi), and eps / eta inside a boundary layer.
        let mut scale = robot.axle_offset();
        if let Switching::BoundaryLayer(eps) = steering.switching {
            scale = scale.min(eps / steering.eta);
        }
        let mut h_max = MAX_STEP_FACTOR * scale;
        if let Some(m) = options.max_step {
            h_max = h_max.min(positive("max_step", m)?);
        }
        let h_start = h_max.min(0.05 * scale);
        let len = path.length();
        let corners = path.corners();
        let mut it = Integrator {
            path: path.as_ref(),
            steering: &steering,
            chart: Chart::of(path.as_ref()),
            relax: 1.0 / robot.axle_offset(),
            hint: 0.0,
            frame: std::cell::Cell::new((f64::NAN, path.frame(0.0))),
            velocity: std::cell::Cell::new((f64::NAN, Vector2::zeros())),
        };
        let p0 = path.project(start.position(), Some(0.0));
        let cusps = path.cusps();
        if p0.s >= len {
            // A path that turns back on itself can end where it started: the cusp, not the
            // start, is what is wrong then.
            if let Some(&c) = cusps.first() {
                let at = path.point(c);
                return Err(Error::Cusp {
                    s: c,
                    x: at.x,
                    y: at.y,
                });
            }
            return Err(Error::StartAtEnd {
                distance: (start.position() - path.point(len)).norm(),
            });
        }
        if let Some(&c) = cusps.iter().find(|&&c| c >= p0.s) {
            let at = path.point(c);
            return Err(Error::Cusp {
                s: c,
                x: at.x,
                y: at.y,
            });
        }
        it.hint = p0.s;
        let budget = options.max_travel_factor * (len + (start.position() - p0.point).norm());
        let needed = (len + (start.position() - p0.point).norm()) / h_max;
        let h_min = 1e-9 * scale;
        if !(needed <= MAX_STEPS) {
            // Name what sets the step: the boundary layer when it is the thinner scale.
            return Err(match steering.switching {
                Switching::BoundaryLayer(eps) if eps / steering.eta < robot.axle_offset() => {
                    Error::Unsupported {
                        field: "switching.boundary_layer",
                        why: Why::LayerTooThin,
                    }
                }
                _ if (start.position() - p0.point).norm() > len => Error::Unsupported {
                    field: "start.position",
                    why: Why::StartTooFar,
                },
                _ => Error::Unsupported {
                    field: "path",
                    why: Why::PathTooLong,
                },
            });
        }
        let sign_law = matches!(steering.switching, Switching::Sign);

        let mut run = Run {
            it,
            len,
            corners,
            ctl: Controller {
                tol,
                h_min,
                h_max,
                budget,
            },
            sigma: 0.0,
            h: h_start,
            nodes: vec![],
            corner_sigmas: vec![],
            breaks: vec![],
        };
        if let Some(node) = run.reach(start, &p0, sign_law)? {
            run.slide(node)?;
        }
        Ok(Self::finish(
            robot,
            steering,
            run.nodes,
            run.corner_sigmas,
            run.breaks,
        ))
    }

    fn finish(
        robot: Robot,
        steering: SteeringSettings,
        nodes: Vec<Node>,
        corners: Vec<f64>,
        breaks: Vec<f64>,
    ) -> Self {
        ClosedLoopGeometry {
            robot,
            steering,
            nodes,
            corners,
            breaks,
            eta_sin_cos: steering.eta.sin_cos(),
            rows: RowConstants::of(&robot),
            turning: std::sync::OnceLock::new(),
        }
    }

    /// Travelled distances where the wheel path's derivative $q^{\prime\prime}$ jumps: the edges of the
    /// boundary layer and the start of the sign law's sliding. A time-warp grid puts nodes
    /// there.
    pub fn breaks(&self) -> &[f64] {
        &self.breaks
    }

    /// Travelled distances at which the robot passes a corner of the path (where the
    /// commanded direction jumps).
    pub fn corners(&self) -> &[f64] {
        &self.corners
    }

    /// The travelled distances of the integration nodes, in order.
    pub(crate) fn node_distances(&self) -> impl Iterator<Item = f64> + '_ {
        self.nodes.iter().map(|n| n.sigma)
    }

    /// Total distance travelled by the CoM until its projection reaches the end, $\sigma_{end}$.
    pub fn travel(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].sigma
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The steering settings.
    pub fn steering(&self) -> &SteeringSettings {
        &self.steering
    }

    /// Number of internal integration nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Per interval between consecutive integration nodes, $\sqrt w$ with
    /// $w = |\psi^{\prime\prime}| + \psi^{\prime 2}$, $\psi^\prime = \theta_c^\prime - \beta^\prime$ the
    /// direction's turning rate in the body frame, from $\psi^\prime$ of the interval's cubic
    /// Hermite interpolant (what [`sample`](Self::sample) gives) at its quarter points, so
    /// that a break or a corner, where $\psi^\prime$ jumps, is never differenced across; 0
    /// where it is not finite. What a graded grid is graded by (`refine::grid`),
    /// kept with the loop: a refiner rebuilt for this loop does not compute it again.
    pub(crate) fn turning_roots(&self) -> &[f64] {
        self.turning.get_or_init(|| {
            self.nodes
                .windows(2)
                .map(|pair| {
                    let h = pair[1].sigma - pair[0].sigma;
                    if !(h > 0.0) {
                        return 0.0;
                    }
                    let psi = |n: &Node| {
                        (
                            n.value.direction - n.value.heading,
                            n.rate.direction - n.rate.heading,
                        )
                    };
                    let ((p0, m0), (p1, m1)) = (psi(&pair[0]), psi(&pair[1]));
                    let rate = |t: f64| {
                        // d01 = -d00: the end values enter through their difference.
                        let (d00, d10, _, d11) = hermite_slopes(t);
                        (d00 * (p0 - p1)) / h + d10 * m0 + d11 * m1
                    };
                    let (a, b) = (rate(0.25), rate(0.75));
                    let mid = 0.5 * (a + b);
                    let w = ((b - a) / (0.5 * h)).abs() + mid * mid;
                    if w.is_finite() {
                        w.sqrt()
                    } else {
                        0.0
                    }
                })
                .collect()
        })
    }

    /// The travelled distance of internal node `j` (below [`node_count`](Self::node_count)).
    pub(crate) fn node_sigma(&self, j: usize) -> f64 {
        self.nodes[j].sigma
    }

    /// The travelled distances of the internal nodes (where the integrator stepped).
    pub fn node_sigmas(&self) -> impl Iterator<Item = f64> + '_ {
        self.nodes.iter().map(|n| n.sigma)
    }

    /// The state at travelled distance `sigma` (clamped to $[0, \sigma_{end}]$), by cubic
    /// Hermite interpolation between the integration nodes.
    pub fn sample(&self, sigma: f64) -> GeometrySample {
        let sigma = sigma.clamp(0.0, self.travel());
        let k = crate::intervals::interval(&self.nodes, |n| n.sigma <= sigma);
        self.sample_in(k, sigma)
    }

    /// As [`sample`](Self::sample), walking from the interval `cursor` (updated), which makes
    /// a sweep through increasing `sigma` cost O(1) per sample.
    pub fn sample_near(&self, sigma: f64, cursor: &mut usize) -> GeometrySample {
        let sigma = sigma.clamp(0.0, self.travel());
        let last = self.nodes.len().saturating_sub(2);
        let mut k = (*cursor).min(last);
        while k > 0 && self.nodes[k].sigma > sigma {
            k -= 1;
        }
        while k < last && self.nodes[k + 1].sigma <= sigma {
            k += 1;
        }
        *cursor = k;
        self.sample_in(k, sigma)
    }

    fn sample_in(&self, k: usize, sigma: f64) -> GeometrySample {
        let a = &self.nodes[k];
        let b = self.nodes.get(k + 1).unwrap_or(a);
        let h = b.sigma - a.sigma;
        let (av, ad) = (a.value.to_array(), a.rate.to_array());
        let (bv, bd) = (b.value.to_array(), b.rate.to_array());
        let mut v = [0.0; 6];
        let mut d = [0.0; 6];
        if h > 0.0 {
            let t = (sigma - a.sigma) / h;
            let (t2, t3) = (t * t, t * t * t);
            let (h00, h10, h01, h11) = (
                2.0 * t3 - 3.0 * t2 + 1.0,
                t3 - 2.0 * t2 + t,
                -2.0 * t3 + 3.0 * t2,
                t3 - t2,
            );
            let (g00, g10, g01, g11) = hermite_slopes(t);
            for i in 0..6 {
                v[i] = h00 * av[i] + h10 * h * ad[i] + h01 * bv[i] + h11 * h * bd[i];
                d[i] = (g00 * av[i] + g01 * bv[i]) / h + g10 * ad[i] + g11 * bd[i];
            }
        } else {
            v = av;
            d = ad;
        }
        let (v, d) = (LoopState::from_array(v), LoopState::from_array(d));
        GeometrySample {
            sigma,
            point: Vector2::new(v.x, v.y),
            heading: v.heading,
            heading_rate: d.heading,
            s: v.s,
            s_rate: d.s,
            offset: v.offset,
            direction: v.direction,
            direction_rate: d.direction,
            sliding: a.sliding,
        }
    }

    /// The travelled distance at which the projection first reaches path arc length `s`,
    /// with $d\sigma/ds$ there, or `None` outside $[0, \ell]$ or where the projection stands
    /// still. The inverse of [`GeometrySample::s`] along the loop: Newton steps on the
    /// interpolant of the node interval that holds `s`, inside its bracket (a bisection step
    /// where one would leave it).
    pub fn travel_at(&self, s: f64) -> Option<(f64, f64)> {
        let last = self.nodes.last()?;
        if !(s >= 0.0 && s <= last.value.s) {
            return None;
        }
        let k = self.nodes.partition_point(|n| n.value.s < s);
        if k == 0 {
            let rate = self.nodes[0].rate.s;
            return (rate > 0.0).then(|| (0.0, 1.0 / rate));
        }
        let (a, b) = (&self.nodes[k - 1], &self.nodes[k.min(self.nodes.len() - 1)]);
        let (mut lo, mut hi) = (a.sigma, b.sigma);
        let span = b.value.s - a.value.s;
        let mut x = if span > 0.0 {
            lo + (hi - lo) * (s - a.value.s) / span
        } else {
            hi
        };
        let tol = 4.0 * f64::EPSILON * (1.0 + s.abs());
        let mut smp = self.sample_in(k - 1, x);
        for _ in 0..100 {
            let f = smp.s - s;
            if f.abs() <= tol {
                break;
            }
            if f < 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let newton = x - f / smp.s_rate;
            let next = if smp.s_rate > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if next == x || hi - lo <= f64::EPSILON * hi.abs() {
                break;
            }
            x = next;
            smp = self.sample_in(k - 1, x);
        }
        (smp.s_rate > 0.0).then(|| (x, 1.0 / smp.s_rate))
    }

    /// Samples at each of `sigmas`.
    pub fn resample(&self, sigmas: &[f64]) -> Vec<GeometrySample> {
        sigmas.iter().map(|&s| self.sample(s)).collect()
    }

    /// How much more the sampled controller may ask of the wheels than the curve does at a
    /// sample: the factor $F \ge 1$ on the wheel speed per unit CoM speed, for a controller
    /// that holds its command for a period in which a wheel at the limit turns by
    /// `wheel_step` $= U_m\thinspace dt$ (rad).
    ///
    /// A command is exact for the heading it is computed at; what differs is the heading.
    /// Held over a tick, the wheel speeds turn the heading by $v\thinspace dt\thinspace
    /// \beta^\prime_j$ for the direction $j$ commanded, so the sampled heading leaves the
    /// curve's by up to
    /// $$\varepsilon = v\thinspace dt\thinspace\bigl(D + \tfrac12|\beta^\prime|\bigr),
    /// \qquad D = \tfrac12\bigl|\beta^\prime_+ - \beta^\prime_-\bigr|
    /// = \frac{\sin\eta\thinspace|\cos(\theta_t - \beta)|}{L\sin\phi}$$
    /// while the sign law chatters between $\theta_t \pm \eta$ (a swing of one tick's
    /// difference, which covers two ticks of one sign in a row), plus half a tick of the
    /// curve's own turning (the lag of a held command; $D = 0$ off the sliding). Each wheel
    /// speed per unit speed is a sinusoid $f(\psi)$ of $\psi = \theta_c - \beta$, so
    /// $|f(\psi - e)| \le |f| + |e|\thinspace|f^\prime| + \tfrac12 e^2 A$ with $A$ its
    /// amplitude; with $v \le U_m/R_0$ ($R_0 = \max|f|$, the speed the limit allows at most)
    /// $$F = 1 + \frac{\varepsilon \max|f^\prime| + \tfrac12\varepsilon^2 A}{R_0},
    /// \qquad \varepsilon = \frac{U_m\thinspace dt}{R_0}\bigl(D + \tfrac12|\beta^\prime|\bigr).$$
    ///
    /// The bound holds while a tick is short against the heading's dynamics: the swing
    /// $\varepsilon$ small ([`MAX_TICK_SWING`]) and the held command's relaxation of the
    /// heading per tick, $\lambda = v\thinspace dt\thinspace|\partial\beta^\prime/\partial\beta|$
    /// with $\partial\beta^\prime/\partial\beta = \cos(\theta_c - \beta)/(L\sin\phi)$ (times
    /// $\cos\eta$ while sliding), well inside the explicit step's stability limit of 2
    /// ([`MAX_TICK_RELAXATION`]). `strain` is the larger of the two against its limit, and
    /// since both grow with the period, the period divided by it is the longest for which
    /// the bound holds here. `wheel_step` 0 (a continuous controller) gives $F = 1$.
    pub fn tick_inflation(&self, sample: &GeometrySample, wheel_step: f64) -> TickInflation {
        self.wheel_rows(sample, wheel_step).1
    }

    /// The sample's wheel path and its [`tick_inflation`](Self::tick_inflation) together,
    /// from one evaluation of $\psi = \theta_c - \beta$'s sine and cosine: what the refiner
    /// needs at every dense sample.
    pub(crate) fn wheel_rows(
        &self,
        sample: &GeometrySample,
        wheel_step: f64,
    ) -> (WheelPath, TickInflation) {
        let psi = (sample.direction - sample.heading).sin_cos();
        let wp = self.wheel_path_at(sample, psi);
        let tick = self.tick_inflation_of(sample, &wp, psi.1.abs(), wheel_step);
        (wp, tick)
    }

    /// [`tick_inflation`](Self::tick_inflation) with the sample's wheel path `wp` and
    /// $|\cos\psi|$ (`cos_rel`) already computed.
    fn tick_inflation_of(
        &self,
        sample: &GeometrySample,
        wp: &WheelPath,
        cos_rel: f64,
        wheel_step: f64,
    ) -> TickInflation {
        let none = TickInflation {
            factor: 1.0,
            strain: 0.0,
        };
        if !(wheel_step > 0.0) {
            return none;
        }
        let r0 = wp.max_rate();
        if !(r0 > 0.0) {
            return none;
        }
        let c = self.rows;
        let (se, ce) = self.eta_sin_cos;
        let swing = if sample.sliding {
            se * cos_rel * c.inv_axle
        } else {
            0.0
        };
        let inv_r0 = 1.0 / r0;
        let tick = wheel_step * inv_r0;
        let eps = tick * (swing + 0.5 * sample.heading_rate.abs());
        let stiffness = cos_rel * if sample.sliding { ce } else { 1.0 } * c.inv_axle;
        let strain = (eps / MAX_TICK_SWING).max(tick * stiffness / MAX_TICK_RELAXATION);
        let slope = wp.turning[..wp.count]
            .iter()
            .map(WheelSpeeds::max_abs)
            .fold(0.0, f64::max);
        TickInflation {
            factor: 1.0 + (eps * slope + 0.5 * eps * eps * c.amplitude) * inv_r0,
            strain,
        }
    }

    /// An upper bound of [`tick_inflation`](Self::tick_inflation)'s $F - 1$ at any sample of
    /// any loop of this robot and steering, from the robot alone: $R_0 \ge \min(1, k)/r$,
    /// $\max|f^\prime| \le \sqrt2 \max(1, k)/r$ and $A = \sqrt{1 + k^2}/r$ with
    /// $k = 1/\tan\phi$, $D \le \sin\eta/(L\sin\phi)$, $|\beta^\prime| \le 1/(L\sin\phi)$.
    /// What a re-time to a raised limit scales its bounds by, since its samples were taken
    /// for the original limit.
    pub fn tick_inflation_bound(&self, wheel_step: f64) -> f64 {
        if !(wheel_step > 0.0) {
            return 0.0;
        }
        let r = self.robot.wheel_radius();
        let k = self.robot.lateral_cost();
        let r0 = k.min(1.0) / r;
        let slope = std::f64::consts::SQRT_2 * k.max(1.0) / r;
        let amplitude = (1.0 + k * k).sqrt() / r;
        let eps = wheel_step / r0 * (self.eta_sin_cos.0 + 0.5) / self.robot.axle_offset();
        (eps * slope + 0.5 * eps * eps * amplitude) / r0
    }

    /// The wheel path $q^\prime(\sigma)$, $q^{\prime\prime}(\sigma)$ at a sample, evaluated analytically:
    /// $q^\prime = M^{-1}(\cos(\theta_c-\beta), \sin(\theta_c-\beta))$ and
    /// $q^{\prime\prime} = M^{-1}(\theta_c^\prime - \beta^\prime)(-\sin(\theta_c-\beta), \cos(\theta_c-\beta))$.
    pub fn wheel_path(&self, sample: &GeometrySample) -> WheelPath {
        self.wheel_path_at(sample, (sample.direction - sample.heading).sin_cos())
    }

    /// [`wheel_path`](Self::wheel_path) given $(\sin\psi, \cos\psi)$.
    fn wheel_path_at(&self, sample: &GeometrySample, (s0, c0): (f64, f64)) -> WheelPath {
        let count = if sample.sliding { 2 } else { 1 };
        let rate = sample.direction_rate - sample.heading_rate;
        // No division per sample: the refiner calls this at every dense sample.
        let (inv_r, k) = (self.rows.inv_r, self.rows.k);
        let mut first = [WheelSpeeds::default(); 2];
        let mut second = [WheelSpeeds::default(); 2];
        let mut turning = [WheelSpeeds::default(); 2];
        for j in 0..count {
            // Body-frame components of the unit direction and of its sigma-derivative:
            // (cos psi, sin psi) and rate (-sin psi, cos psi), psi = theta_c - beta; then M^-1.
            // While sliding the two directions are psi +- eta: rotations of psi's.
            let (s, c) = if sample.sliding {
                let (se, ce) = self.eta_sin_cos;
                let se = if j == 0 { se } else { -se };
                (s0 * ce + c0 * se, c0 * ce - s0 * se)
            } else {
                (s0, c0)
            };
            first[j] = WheelSpeeds {
                left: (c + s * k) * inv_r,
                right: (c - s * k) * inv_r,
            };
            turning[j] = WheelSpeeds {
                left: (-s + c * k) * inv_r,
                right: (-s - c * k) * inv_r,
            };
            second[j] = WheelSpeeds {
                left: rate * (-s + c * k) * inv_r,
                right: rate * (-s - c * k) * inv_r,
            };
        }
        if count == 1 {
            first[1] = first[0];
            second[1] = second[0];
            turning[1] = turning[0];
        }
        WheelPath {
            first,
            second,
            turning,
            count,
        }
    }
}

/// The closed-loop curve a law by distance travelled is indexed by, which corrects the
/// follower's odometer from its projection ([`crate::controller::PathFollower::set_progress`], the
/// `controller` module docs).
#[derive(Debug, Clone)]
pub struct Progress {
    geometry: Arc<ClosedLoopGeometry>,
    /// The law's distance minus the curve's (a splice moves the stored loop after it).
    shift: f64,
    /// No correction below this law distance (the spliced piece before it is not the curve).
    from: f64,
    cursor: usize,
}

impl Progress {
    /// Progress along `geometry`, whose travelled distance is the law's.
    pub fn new(geometry: Arc<ClosedLoopGeometry>) -> Self {
        Progress {
            geometry,
            shift: 0.0,
            from: f64::NEG_INFINITY,
            cursor: 0,
        }
    }

    /// After a splice: the law's distance is the curve's plus `shift` from `from` on, and the
    /// law before `from` follows a piece that is not the curve (no correction there).
    pub fn spliced(mut self, shift: f64, from: f64) -> Self {
        self.shift = shift;
        self.from = from;
        self
    }

    /// The odometer `travel` corrected from the projection `pr` of a robot commanded at
    /// `speed` for `dt`.
    /// Forgets the lookup cursor (a new run).
    pub(crate) fn rewind(&mut self) {
        self.cursor = 0;
    }

    pub(crate) fn correct(&mut self, travel: f64, pr: &Projection, speed: f64, dt: f64) -> f64 {
        if travel < self.from {
            return travel;
        }
        let m = self
            .geometry
            .sample_near(travel - self.shift, &mut self.cursor);
        let step = speed * dt;
        let tol = 0.25 * self.geometry.robot().axle_offset() + 2.0 * step;
        if !(m.s_rate > 0.5) || (pr.offset - m.offset).abs() > tol {
            return travel;
        }
        let cap = 0.05 * step;
        travel + ((pr.s - m.s) / m.s_rate).clamp(-cap, cap)
    }
}
