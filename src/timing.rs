//! Timing laws and desired trajectories.
//!
//! A desired trajectory $\Sigma(t) = (x_d(t), y_d(t))$ is split, as the paper does in
//! Section IV, into its geometric path $c(s)$ and a monotone timing law $s = S(t)$ (eq. 18's
//! $S(t) = \int_0^t \Vert \dot\Sigma\Vert \thinspace d\tau$), so that $\Sigma(t) = c(S(t))$ and the speed is
//! $v(t) = \dot S(t) = \Vert \dot\Sigma(t)\Vert $. Every law starts at $t = 0$, $s = 0$.
//!
//! Kinds: [`ConstantSpeed`]; [`SampledTiming`] through samples $(t_i, s_i)$, interpolated by
//! the monotone piecewise-cubic Hermite scheme of Fritsch and Carlson (so $s(t)$ never runs
//! backwards and $v(t)$ is continuous); and [`AnalyticTiming`], the arc length of closures
//! $(x(t), y(t))$ (see [`Trajectory::analytic`]).

use std::fmt::Debug;
use std::sync::Arc;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, Error, Result};
use crate::path::{Parametric, Path};

/// The fastest point of a timing law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedPeak {
    /// The largest speed (m/s).
    pub speed: f64,
    /// The time at which it occurs (the first such time).
    pub t: f64,
    /// The arc length at which it occurs.
    pub s: f64,
}

/// A monotone map from time to arc length, $s = S(t)$, $t \in [0, T]$, with $S(0) = 0$.
///
/// Times outside $[0, T]$ and arc lengths outside $[0, S(T)]$ are clamped.
pub trait TimingLaw: Send + Sync + Debug {
    /// The duration $T$.
    fn duration(&self) -> f64;
    /// The arc length $S(t)$.
    fn arc_length(&self, t: f64) -> f64;
    /// The speed $v(t) = \dot S(t)$.
    fn speed(&self, t: f64) -> f64;
    /// The first time at which the arc length `s` is reached, $S^{-1}(s)$.
    fn time_at(&self, s: f64) -> f64;
    /// The largest speed and where it occurs.
    fn max_speed(&self) -> SpeedPeak;
    /// The arc length covered, $S(T)$.
    fn total_arc_length(&self) -> f64 {
        self.arc_length(self.duration())
    }
    /// The speed as a function of arc length, $v(S^{-1}(s))$.
    fn speed_at(&self, s: f64) -> f64 {
        self.speed(self.time_at(s))
    }
}

/// Motion at one speed over a given length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantSpeed {
    speed: f64,
    length: f64,
}

impl ConstantSpeed {
    /// Speed `speed` (m/s) over `length` (m).
    ///
    /// # Errors
    /// [`Error::NotFinite`] or [`Error::NotPositive`] for either.
    pub fn new(speed: f64, length: f64) -> Result<Self> {
        positive("speed", speed)?;
        positive("length", length)?;
        Ok(ConstantSpeed { speed, length })
    }
}

impl TimingLaw for ConstantSpeed {
    fn duration(&self) -> f64 {
        self.length / self.speed
    }
    fn arc_length(&self, t: f64) -> f64 {
        (self.speed * t).clamp(0.0, self.length)
    }
    fn speed(&self, _t: f64) -> f64 {
        self.speed
    }
    fn time_at(&self, s: f64) -> f64 {
        s.clamp(0.0, self.length) / self.speed
    }
    fn max_speed(&self) -> SpeedPeak {
        SpeedPeak {
            speed: self.speed,
            t: 0.0,
            s: 0.0,
        }
    }
    fn total_arc_length(&self) -> f64 {
        self.length
    }
}

/// A timing law through samples $(t_i, s_i)$, monotone cubic (PCHIP) in between.
///
/// # Examples
/// ```
/// use diffdrive_refine::timing::{SampledTiming, TimingLaw};
/// let law = SampledTiming::new(vec![0.0, 1.0, 2.0], vec![0.0, 0.5, 2.0])?;
/// assert_eq!(law.arc_length(1.0), 0.5);
/// assert!(law.max_speed().t > 1.0);
/// assert!(SampledTiming::new(vec![0.0, 1.0], vec![0.0, -1.0]).is_err()); // runs backwards
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SampledTiming {
    t: Vec<f64>,
    s: Vec<f64>,
    /// Slopes ds/dt at the samples.
    d: Vec<f64>,
}

impl SampledTiming {
    /// The law through `(t[i], s[i])`: at least two samples, `t` strictly increasing from 0,
    /// `s` non-decreasing from 0.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`], [`Error::LengthMismatch`], [`Error::NotFinite`],
    /// [`Error::OutOfRange`] when the first time or arc length is not 0,
    /// [`Error::NotIncreasing`] for times that do not increase or arc lengths that decrease,
    /// and [`Error::ZeroLength`] when `s` never moves.
    pub fn new(t: Vec<f64>, s: Vec<f64>) -> Result<Self> {
        if t.len() < 2 {
            return Err(Error::TooFewPoints {
                field: "times",
                required: 2,
                got: t.len(),
            });
        }
        if s.len() != t.len() {
            return Err(Error::LengthMismatch {
                field: "arc_lengths",
                expected: t.len(),
                got: s.len(),
            });
        }
        for (&ti, &si) in t.iter().zip(&s) {
            finite("times", ti)?;
            finite("arc_lengths", si)?;
        }
        for (field, first) in [("times", t[0]), ("arc_lengths", s[0])] {
            if first != 0.0 {
                return Err(Error::OutOfRange {
                    field,
                    range: "{0} at the first sample",
                    value: first,
                    note: " (timing laws start at t = 0, s = 0)",
                });
            }
        }
        for i in 1..t.len() {
            if !(t[i] > t[i - 1]) {
                return Err(Error::NotIncreasing {
                    field: "times",
                    index: i,
                    previous: t[i - 1],
                    value: t[i],
                });
            }
            if s[i] < s[i - 1] {
                return Err(Error::NotIncreasing {
                    field: "arc_lengths",
                    index: i,
                    previous: s[i - 1],
                    value: s[i],
                });
            }
        }
        if !(s[s.len() - 1] > 0.0) {
            return Err(Error::ZeroLength {
                field: "arc_lengths",
            });
        }
        let d = pchip_slopes(&t, &s);
        Ok(SampledTiming { t, s, d })
    }

    fn interval(&self, t: f64) -> usize {
        crate::intervals::interval(&self.t, |&b| b <= t)
    }

    /// Arc length and speed at local position `tau` in [0, 1] of interval `k`.
    fn hermite(&self, k: usize, tau: f64) -> (f64, f64) {
        let h = self.t[k + 1] - self.t[k];
        let (s0, s1, d0, d1) = (self.s[k], self.s[k + 1], self.d[k], self.d[k + 1]);
        let t2 = tau * tau;
        let t3 = t2 * tau;
        let s = (2.0 * t3 - 3.0 * t2 + 1.0) * s0
            + (t3 - 2.0 * t2 + tau) * h * d0
            + (-2.0 * t3 + 3.0 * t2) * s1
            + (t3 - t2) * h * d1;
        let v = (6.0 * t2 - 6.0 * tau) / h * (s0 - s1)
            + (3.0 * t2 - 4.0 * tau + 1.0) * d0
            + (3.0 * t2 - 2.0 * tau) * d1;
        (s, v)
    }
}

/// Fritsch-Carlson slopes with the shape-preserving end conditions (as in SciPy's PCHIP).
fn pchip_slopes(t: &[f64], s: &[f64]) -> Vec<f64> {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|k| (s[k + 1] - s[k]) / h[k]).collect();
    let mut d = vec![0.0; n];
    if n == 2 {
        d[0] = delta[0];
        d[1] = delta[0];
        return d;
    }
    for k in 1..n - 1 {
        if delta[k - 1] * delta[k] > 0.0 {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            d[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
        }
    }
    let end = |h0: f64, h1: f64, m0: f64, m1: f64| {
        let e = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
        if e * m0 <= 0.0 {
            0.0
        } else if m0 * m1 <= 0.0 && e.abs() > 3.0 * m0.abs() {
            3.0 * m0
        } else {
            e
        }
    };
    d[0] = end(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = end(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

impl TimingLaw for SampledTiming {
    fn duration(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    fn arc_length(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        let k = self.interval(t);
        let tau = (t - self.t[k]) / (self.t[k + 1] - self.t[k]);
        self.hermite(k, tau).0
    }

    fn speed(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        let k = self.interval(t);
        let tau = (t - self.t[k]) / (self.t[k + 1] - self.t[k]);
        self.hermite(k, tau).1.max(0.0)
    }

    fn time_at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.total_arc_length());
        // First interval whose end reaches s.
        let k = crate::intervals::interval(&self.s, |&b| b < s);
        let (mut lo, mut hi) = (0.0, 1.0);
        let mut tau = if self.s[k + 1] > self.s[k] {
            (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        } else {
            0.0
        };
        let h = self.t[k + 1] - self.t[k];
        for _ in 0..100 {
            let (sv, v) = self.hermite(k, tau);
            let err = sv - s;
            if err < 0.0 {
                lo = tau;
            } else {
                hi = tau;
            }
            if err.abs() <= 1e-15 * (1.0 + s.abs()) || hi - lo < 1e-16 {
                break;
            }
            let newton = tau - err / (v * h);
            tau = if v > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        self.t[k] + tau * h
    }

    fn max_speed(&self) -> SpeedPeak {
        let mut best = SpeedPeak {
            speed: f64::NEG_INFINITY,
            t: 0.0,
            s: 0.0,
        };
        for k in 0..self.t.len() - 1 {
            // On each interval v is a quadratic in tau: the maximum is at an end or the vertex.
            let h = self.t[k + 1] - self.t[k];
            let (s0, s1, d0, d1) = (self.s[k], self.s[k + 1], self.d[k], self.d[k + 1]);
            let a = 6.0 * (s0 - s1) / h + 3.0 * d0 + 3.0 * d1;
            let b = -6.0 * (s0 - s1) / h - 4.0 * d0 - 2.0 * d1;
            let mut candidates = [0.0, 1.0, 0.0];
            let mut n = 2;
            if a < 0.0 {
                let v = -b / (2.0 * a);
                if v > 0.0 && v < 1.0 {
                    candidates[2] = v;
                    n = 3;
                }
            }
            for &tau in &candidates[..n] {
                let (s, v) = self.hermite(k, tau);
                if v > best.speed {
                    best = SpeedPeak {
                        speed: v,
                        t: self.t[k] + tau * h,
                        s,
                    };
                }
            }
        }
        best
    }

    fn total_arc_length(&self) -> f64 {
        self.s[self.s.len() - 1]
    }
}

/// Piecewise-constant speed: speed `speeds[k]` from arc length `breaks[k]` to `breaks[k+1]`.
///
/// # Examples
/// ```
/// use diffdrive_refine::timing::{PiecewiseSpeed, TimingLaw};
/// let law = PiecewiseSpeed::new(vec![0.0, 1.0, 3.0], vec![0.5, 1.0])?;
/// assert_eq!(law.duration(), 4.0);
/// assert_eq!(law.speed_at(2.0), 1.0);
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PiecewiseSpeed {
    breaks: Vec<f64>,
    speeds: Vec<f64>,
    /// Time at each break.
    times: Vec<f64>,
}

impl PiecewiseSpeed {
    /// Speeds `speeds` (one fewer than `breaks`) between arc lengths `breaks`, which start at
    /// 0 and increase strictly.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`], [`Error::LengthMismatch`], [`Error::OutOfRange`] for a first
    /// break other than 0, [`Error::NotIncreasing`], and [`Error::NotPositive`] for a speed.
    pub fn new(breaks: Vec<f64>, speeds: Vec<f64>) -> Result<Self> {
        if breaks.len() < 2 {
            return Err(Error::TooFewPoints {
                field: "breaks",
                required: 2,
                got: breaks.len(),
            });
        }
        if speeds.len() + 1 != breaks.len() {
            return Err(Error::LengthMismatch {
                field: "speeds",
                expected: breaks.len() - 1,
                got: speeds.len(),
            });
        }
        finite("breaks", breaks[0])?;
        if breaks[0] != 0.0 {
            return Err(Error::OutOfRange {
                field: "breaks",
                range: "{0} at the first break",
                value: breaks[0],
                note: "",
            });
        }
        let mut times = vec![0.0];
        for k in 1..breaks.len() {
            finite("breaks", breaks[k])?;
            if !(breaks[k] > breaks[k - 1]) {
                return Err(Error::NotIncreasing {
                    field: "breaks",
                    index: k,
                    previous: breaks[k - 1],
                    value: breaks[k],
                });
            }
            let v = positive("speeds", speeds[k - 1])?;
            times.push(times[k - 1] + (breaks[k] - breaks[k - 1]) / v);
        }
        Ok(PiecewiseSpeed {
            breaks,
            speeds,
            times,
        })
    }

    fn piece_by_time(&self, t: f64) -> usize {
        crate::intervals::interval(&self.times, |&b| b <= t)
    }
}

impl TimingLaw for PiecewiseSpeed {
    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }
    fn arc_length(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        let k = self.piece_by_time(t);
        self.breaks[k] + self.speeds[k] * (t - self.times[k])
    }
    fn speed(&self, t: f64) -> f64 {
        self.speeds[self.piece_by_time(t)]
    }
    fn time_at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.total_arc_length());
        let k = crate::intervals::interval(&self.breaks, |&b| b <= s);
        self.times[k] + (s - self.breaks[k]) / self.speeds[k]
    }
    fn speed_at(&self, s: f64) -> f64 {
        let k = crate::intervals::interval(&self.breaks, |&b| b <= s);
        self.speeds[k]
    }
    fn max_speed(&self) -> SpeedPeak {
        let mut k = 0;
        for j in 1..self.speeds.len() {
            if self.speeds[j] > self.speeds[k] {
                k = j;
            }
        }
        SpeedPeak {
            speed: self.speeds[k],
            t: self.times[k],
            s: self.breaks[k],
        }
    }
    fn total_arc_length(&self) -> f64 {
        self.breaks[self.breaks.len() - 1]
    }
}

/// The timing of an analytic trajectory $(x(t), y(t))$: $S(t)$ is its arc length,
/// $v = \Vert \dot\Sigma\Vert $.
#[derive(Debug, Clone)]
pub struct AnalyticTiming {
    curve: Arc<Parametric>,
}

/// Samples used to locate the peak speed of an analytic law before refining it.
const PEAK_SAMPLES: usize = 4096;

impl TimingLaw for AnalyticTiming {
    fn duration(&self) -> f64 {
        self.curve.domain().1
    }
    fn arc_length(&self, t: f64) -> f64 {
        self.curve.arc_length_at(t)
    }
    fn speed(&self, t: f64) -> f64 {
        self.curve.parameter_speed(t)
    }
    fn time_at(&self, s: f64) -> f64 {
        self.curve.parameter_at(s)
    }
    fn max_speed(&self) -> SpeedPeak {
        let t_end = self.duration();
        let dt = t_end / PEAK_SAMPLES as f64;
        let mut best = (0.0, f64::NEG_INFINITY);
        for k in 0..=PEAK_SAMPLES {
            let t = k as f64 * dt;
            let v = self.speed(t);
            if v > best.1 {
                best = (t, v);
            }
        }
        // Golden-section search on the bracket around the best sample.
        let (mut a, mut b) = ((best.0 - dt).max(0.0), (best.0 + dt).min(t_end));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if self.speed(c) >= self.speed(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let t = 0.5 * (a + b);
        let (t, v) = if self.speed(t) > best.1 {
            (t, self.speed(t))
        } else {
            best
        };
        SpeedPeak {
            speed: v,
            t,
            s: self.arc_length(t),
        }
    }
}

/// A desired trajectory: a path and a timing law along it.
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use diffdrive_refine::{path::Line, timing::Trajectory};
/// use nalgebra::Vector2;
/// let path = Line::new(Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0))?;
/// let traj = Trajectory::constant_speed(Arc::new(path), 0.5)?;
/// assert_eq!(traj.timing().duration(), 4.0);
/// assert_eq!(traj.position(2.0), Vector2::new(1.0, 0.0));
/// # Ok::<(), diffdrive_refine::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Trajectory {
    path: Arc<dyn Path>,
    timing: Arc<dyn TimingLaw>,
}

/// Relative mismatch allowed between a timing law's final arc length and the path length.
const LENGTH_MATCH: f64 = 1e-6;

impl Trajectory {
    /// `path` travelled with `timing`, which must end at the path's length.
    ///
    /// # Errors
    /// [`Error::TimingPathMismatch`] when the timing law stops short of, or runs past, the end
    /// of the path (relative tolerance 1e-6).
    pub fn new(path: Arc<dyn Path>, timing: Arc<dyn TimingLaw>) -> Result<Self> {
        let end = timing.total_arc_length();
        let len = path.length();
        if !((end - len).abs() <= LENGTH_MATCH * len) {
            return Err(Error::TimingPathMismatch {
                field: "timing",
                timing_end: end,
                path_length: len,
            });
        }
        Ok(Trajectory { path, timing })
    }

    /// `path` at the constant speed `speed`.
    ///
    /// # Errors
    /// As [`ConstantSpeed::new`].
    pub fn constant_speed(path: Arc<dyn Path>, speed: f64) -> Result<Self> {
        let timing = ConstantSpeed::new(speed, path.length())?;
        Ok(Trajectory {
            path,
            timing: Arc::new(timing),
        })
    }

    /// The analytic trajectory $\Sigma(t) = (x(t), y(t))$, $t \in [0, T]$: its path is the
    /// curve's trace, its timing the arc length $S(t)$.
    ///
    /// # Errors
    /// As [`Parametric::new`] on $[0, T]$.
    pub fn analytic<X, Y>(x: X, y: Y, duration: f64) -> Result<Self>
    where
        X: Fn(f64) -> f64 + Send + Sync + 'static,
        Y: Fn(f64) -> f64 + Send + Sync + 'static,
    {
        positive("duration", duration)?;
        let curve = Arc::new(Parametric::new(x, y, 0.0, duration)?);
        Ok(Trajectory {
            path: curve.clone(),
            timing: Arc::new(AnalyticTiming { curve }),
        })
    }

    /// The path.
    pub fn path(&self) -> &Arc<dyn Path> {
        &self.path
    }

    /// The timing law.
    pub fn timing(&self) -> &Arc<dyn TimingLaw> {
        &self.timing
    }

    /// The same path with another timing law (which must cover it).
    ///
    /// # Errors
    /// As [`Trajectory::new`].
    pub fn with_timing(&self, timing: Arc<dyn TimingLaw>) -> Result<Self> {
        Trajectory::new(self.path.clone(), timing)
    }

    /// Desired position $\Sigma(t)$.
    pub fn position(&self, t: f64) -> Vector2<f64> {
        self.path.point(self.timing.arc_length(t))
    }

    /// Desired velocity $\dot\Sigma(t) = v(t)\thinspace  t(S(t))$.
    pub fn velocity(&self, t: f64) -> Vector2<f64> {
        self.path.tangent(self.timing.arc_length(t)) * self.timing.speed(t)
    }
}

/// What the speed of a [`SpeedLaw`] is looked up by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedSource {
    /// By time, $v = \Vert \dot\Sigma(t)\Vert $: eq. (17).
    Time,
    /// By the arc length $s$ of the robot's projection onto the path, $v = v_d(S^{-1}(s))$:
    /// eq. (18), the paper's choice for incompatible trajectories.
    PathArcLength,
    /// By the distance $\sigma$ the robot has travelled: the parameter of the closed-loop
    /// geometry, and so of the refined timing laws.
    Travel,
}

/// A speed law for the controller: a timing law and what its speed is looked up by.
#[derive(Debug, Clone)]
pub struct SpeedLaw {
    /// The timing law.
    pub timing: Arc<dyn TimingLaw>,
    /// The lookup variable.
    pub source: SpeedSource,
}

impl SpeedLaw {
    /// The law `timing` looked up by `source`.
    pub fn new(timing: Arc<dyn TimingLaw>, source: SpeedSource) -> Self {
        SpeedLaw { timing, source }
    }

    /// The commanded speed at time `t`, projection arc length `s` and travelled distance
    /// `sigma`, for a command held over the next `dt`.
    ///
    /// By [`SpeedSource::Travel`] the speed is the law's mean over the coming period from
    /// where the robot is: the distance the law covers in `dt` from $\sigma$, over `dt`. The
    /// odometer then advances exactly as the law does, the commands change by the law's
    /// acceleration (the law's speed at the current distance would fall up to twice as fast
    /// in the last periods before a stop, where the remaining distance shrinks by the held
    /// speed), and a law that starts at rest gets the robot moving. A robot a little short
    /// of the law's start (a fleet's robot, whose law starts where another's odometer puts
    /// the fleet) runs the law from its start, rather than closing the gap in one period.
    pub fn speed(&self, t: f64, s: f64, sigma: f64, dt: f64) -> f64 {
        match self.source {
            SpeedSource::Time => self.timing.speed(t),
            SpeedSource::PathArcLength => self.timing.speed_at(s),
            SpeedSource::Travel if dt > 0.0 => {
                let sigma = sigma.max(self.timing.arc_length(0.0));
                let ahead = self.timing.arc_length(self.timing.time_at(sigma) + dt);
                ((ahead - sigma) / dt).max(0.0)
            }
            SpeedSource::Travel => self.timing.speed_at(sigma),
        }
    }

    /// Whether the law has run out for a command held over `dt`: it has nothing more to
    /// give, so the motion it commands is over. A law by time or by path arc length is over
    /// when it has ended at rest (one that ends moving keeps its final speed); a law by
    /// distance travelled is over when less than half a period of it remains.
    pub fn is_over(&self, t: f64, s: f64, sigma: f64, dt: f64) -> bool {
        // The cheap test first: this runs every control tick.
        let at_rest = || self.timing.speed(self.timing.duration()) == 0.0;
        let end = || self.timing.total_arc_length();
        match self.source {
            SpeedSource::Time => t >= self.timing.duration() && at_rest(),
            SpeedSource::PathArcLength => s >= end() - 1e-9 * (1.0 + end()) && at_rest(),
            SpeedSource::Travel => self.timing.time_at(sigma) + 0.5 * dt >= self.timing.duration(),
        }
    }

    /// The speed on the closed loop when no scaling acts: then the robot has travelled
    /// $\sigma = S(t)$ at time $t$, so a law by time gives $v_d(S^{-1}(\sigma))$.
    pub fn open_loop_speed(&self, s: f64, sigma: f64) -> f64 {
        match self.source {
            SpeedSource::Time | SpeedSource::Travel => self.timing.speed_at(sigma),
            SpeedSource::PathArcLength => self.timing.speed_at(s),
        }
    }
}
