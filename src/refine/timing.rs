//! The refined timing law: travelled distance $\sigma$ against time, node by node.

use crate::timing::{SpeedPeak, TimingLaw};

/// A timing law over the travelled distance $\sigma$ given at grid nodes.
///
/// On segment $[\sigma_i, \sigma_{i+1}]$ the squared speed $b = \dot\sigma^2$ varies linearly
/// from $v_{i}^{+2}$ to $v_{i+1}^{-2}$, i.e. the path acceleration $\ddot\sigma$ is constant
/// there, which is exact for the discretisation of Verscheure et al. The time-optimal law is
/// continuous ($v_i^- = v_i^+$); the schedule-based laws hold one speed per segment.
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedTiming {
    sigma: Vec<f64>,
    /// Speed at the start and at the end of each segment.
    v_start: Vec<f64>,
    v_end: Vec<f64>,
    /// Node times.
    times: Vec<f64>,
}

impl RefinedTiming {
    /// From nodes and per-segment start and end speeds (all positive where the segment is
    /// crossed; a segment may start or end at rest, not both).
    pub(crate) fn new(sigma: Vec<f64>, v_start: Vec<f64>, v_end: Vec<f64>) -> Self {
        let mut times = Vec::with_capacity(sigma.len());
        times.push(0.0);
        for i in 0..v_start.len() {
            let d = sigma[i + 1] - sigma[i];
            times.push(times[i] + 2.0 * d / (v_start[i] + v_end[i]));
        }
        RefinedTiming {
            sigma,
            v_start,
            v_end,
            times,
        }
    }

    /// From nodes and the squared speeds $b_i$ at them (a continuous law).
    pub(crate) fn from_squared_speeds(sigma: Vec<f64>, b: &[f64]) -> Self {
        let v: Vec<f64> = b.iter().map(|x| x.max(0.0).sqrt()).collect();
        let n = v.len() - 1;
        RefinedTiming::new(sigma, v[..n].to_vec(), v[1..].to_vec())
    }

    /// From nodes and node times, one constant speed per segment.
    pub(crate) fn from_node_times(sigma: Vec<f64>, times: &[f64]) -> Self {
        let v: Vec<f64> = (0..sigma.len() - 1)
            .map(|i| (sigma[i + 1] - sigma[i]) / (times[i + 1] - times[i]))
            .collect();
        RefinedTiming::new(sigma, v.clone(), v)
    }

    /// A law from its nodes, node times and the speed leaving each node (the last entry: the
    /// speed arriving at the end), as [`RefinedTiming::nodes`], [`RefinedTiming::node_times`]
    /// and [`RefinedTiming::node_speeds`] give them: a stored law read back.
    ///
    /// # Errors
    /// [`crate::Error::TooFewPoints`], [`crate::Error::LengthMismatch`],
    /// [`crate::Error::NotFinite`], [`crate::Error::NotIncreasing`] for nodes or times that
    /// do not increase, and [`crate::Error::OutOfRange`] when the speeds and times disagree
    /// (a segment would need a negative end speed).
    pub fn from_nodes(sigma: Vec<f64>, times: &[f64], speeds: &[f64]) -> crate::Result<Self> {
        use crate::error::{finite, Error};
        if sigma.len() < 2 {
            return Err(Error::TooFewPoints {
                field: "sigma",
                required: 2,
                got: sigma.len(),
            });
        }
        for (field, v) in [("t", times), ("speed", speeds)] {
            if v.len() != sigma.len() {
                return Err(Error::LengthMismatch {
                    field,
                    expected: sigma.len(),
                    got: v.len(),
                });
            }
        }
        for i in 0..sigma.len() {
            finite("sigma", sigma[i])?;
            finite("t", times[i])?;
            finite("speed", speeds[i])?;
            if i > 0 && !(sigma[i] > sigma[i - 1]) {
                return Err(Error::NotIncreasing {
                    field: "sigma",
                    index: i,
                    previous: sigma[i - 1],
                    value: sigma[i],
                });
            }
            if i > 0 && !(times[i] > times[i - 1]) {
                return Err(Error::NotIncreasing {
                    field: "t",
                    index: i,
                    previous: times[i - 1],
                    value: times[i],
                });
            }
        }
        let n = sigma.len() - 1;
        let mut v_start = Vec::with_capacity(n);
        let mut v_end = Vec::with_capacity(n);
        for i in 0..n {
            let (d, dt) = (sigma[i + 1] - sigma[i], times[i + 1] - times[i]);
            let v0 = speeds[i].max(0.0);
            let v1 = 2.0 * d / dt - v0;
            if v1 < -1e-9 * (1.0 + v0) {
                return Err(Error::OutOfRange {
                    field: "speed",
                    range: "speeds consistent with the node times",
                    value: speeds[i],
                    note: " (the segment would have to end at a negative speed)",
                });
            }
            v_start.push(v0);
            v_end.push(v1.max(0.0));
        }
        Ok(RefinedTiming::new(sigma, v_start, v_end))
    }

    /// The grid $\sigma_i$.
    pub fn nodes(&self) -> &[f64] {
        &self.sigma
    }

    /// The node times $\tau_i$.
    pub fn node_times(&self) -> &[f64] {
        &self.times
    }

    /// The speed at each node (at a jump, the speed leaving it; at the last node, arriving).
    pub fn node_speeds(&self) -> Vec<f64> {
        let mut v = self.v_start.clone();
        v.push(self.v_end[self.v_end.len() - 1]);
        v
    }

    /// The path acceleration $\ddot\sigma$ on each segment.
    pub fn segment_accelerations(&self) -> Vec<f64> {
        (0..self.v_start.len()).map(|i| self.accel(i)).collect()
    }

    /// The path acceleration $\ddot\sigma$ at time `t` (that of the segment holding `t`; at a
    /// node, the segment it starts). `t` is clamped to the law's duration.
    pub fn acceleration(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        self.accel(self.segment_by_time(t))
    }

    /// Number of segments.
    pub fn segments(&self) -> usize {
        self.v_start.len()
    }

    fn accel(&self, i: usize) -> f64 {
        let d = self.sigma[i + 1] - self.sigma[i];
        (self.v_end[i] * self.v_end[i] - self.v_start[i] * self.v_start[i]) / (2.0 * d)
    }

    /// Squared speed at `sigma` inside segment `i`, and the segment's acceleration.
    pub(crate) fn on_segment(&self, i: usize, sigma: f64) -> (f64, f64) {
        let (b, a) = self.segment_law(i);
        (b(sigma), a)
    }

    /// The squared speed on segment `i` as a function of `sigma` (linear), and the segment's
    /// acceleration: for sweeps over many points of one segment.
    /// Speeds at the start and the end of segment `i`, which fix its law.
    pub(crate) fn segment_speeds(&self, i: usize) -> (f64, f64) {
        (self.v_start[i], self.v_end[i])
    }

    pub(crate) fn segment_law(&self, i: usize) -> (impl Fn(f64) -> f64, f64) {
        let a = self.accel(i);
        let (b0, s0) = (self.v_start[i] * self.v_start[i], self.sigma[i]);
        (move |sigma: f64| (b0 + 2.0 * a * (sigma - s0)).max(0.0), a)
    }

    fn segment_by_time(&self, t: f64) -> usize {
        crate::intervals::interval(&self.times, |&x| x <= t)
    }

    fn segment_by_sigma(&self, s: f64) -> usize {
        crate::intervals::interval(&self.sigma, |&x| x <= s)
    }
}

impl TimingLaw for RefinedTiming {
    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    fn arc_length(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        let i = self.segment_by_time(t);
        let tau = t - self.times[i];
        let s = self.sigma[i] + self.v_start[i] * tau + 0.5 * self.accel(i) * tau * tau;
        s.min(self.sigma[i + 1])
    }

    fn speed(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration());
        let i = self.segment_by_time(t);
        (self.v_start[i] + self.accel(i) * (t - self.times[i])).max(0.0)
    }

    fn time_at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.total_arc_length());
        let i = self.segment_by_sigma(s);
        let d = s - self.sigma[i];
        let (b, _) = self.on_segment(i, s);
        // Distance d at mean speed (v0 + v) / 2: no cancellation at small accelerations.
        let v0 = self.v_start[i];
        let denom = v0 + b.sqrt();
        if denom > 0.0 {
            self.times[i] + 2.0 * d / denom
        } else {
            self.times[i]
        }
    }

    fn speed_at(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.total_arc_length());
        let i = self.segment_by_sigma(s);
        self.on_segment(i, s).0.sqrt()
    }

    fn max_speed(&self) -> SpeedPeak {
        let mut best = SpeedPeak {
            speed: 0.0,
            t: 0.0,
            s: 0.0,
        };
        for i in 0..self.v_start.len() {
            for (v, t, s) in [
                (self.v_start[i], self.times[i], self.sigma[i]),
                (self.v_end[i], self.times[i + 1], self.sigma[i + 1]),
            ] {
                if v > best.speed {
                    best = SpeedPeak { speed: v, t, s };
                }
            }
        }
        best
    }

    fn total_arc_length(&self) -> f64 {
        self.sigma[self.sigma.len() - 1]
    }
}
