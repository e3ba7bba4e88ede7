//! Trajectories out: a refined law sampled in time, as a wheel controller consumes it.
//!
//! At each sample time $t_k = k / \text{rate}$ (and the law's end) the law gives the travelled
//! distance $\sigma(t)$, the CoM speed $\dot\sigma$ and path acceleration $\ddot\sigma$; the closed
//! loop gives the CoM position, the heading $\beta$ and the commanded direction $\theta$ at
//! $\sigma$. The wheel speeds are those that move the CoM along $\theta$ at $\dot\sigma$ (eq. 1
//! inverted): $u = \dot\sigma\, q^\prime(\sigma)$ with $q^\prime = B_V(\beta)^{-1} e(\theta)$ (the
//! closed loop's wheel path), and $\dot u = \ddot\sigma\, q^\prime + \dot\sigma^2 q^{\prime\prime}$. While
//! the sign law slides, the wheel speeds are its equivalent control, the mean of the two
//! directions $\theta_t \pm \eta$ it chatters between: the CoM then moves along the path at
//! $\dot\sigma \cos\eta$. The wheel angles are $\int_0^\sigma q^\prime\, d\sigma$ (Simpson's rule
//! between samples), and $\beta - \beta_0 = \tfrac{r}{2b}(\vartheta_R - \vartheta_L)$ follows from
//! them.
//!
//! Two formats: a CSV of `t, s, x, y, heading, v, omega, u_left, u_right` and a ROS
//! `trajectory_msgs/JointTrajectory` in YAML for the two wheel joints (positions, velocities,
//! accelerations), which a ROS wheel controller can play.
//!
//! # Examples
//! ```
//! use diffdrive_refine::front::{tool, trajectory, Problem};
//! let text = r#"{
//!   "robot": {"wheel_radius": 0.0346, "track_width": 0.1, "point_ahead": 0.05},
//!   "limits": {"wheel_speed": 10.0, "wheel_accel": 40.0},
//!   "path": {"arc": {"centre": [0.0, 1.0], "radius": 1.0, "start_angle": -1.5707963267948966, "sweep": 1.5}},
//!   "grid": 300
//! }"#;
//! let p = Problem::from_json(text)?;
//! let done = tool::refine(&p)?;
//! let traj = trajectory::sample(&p, &done.refined.timing, 100.0)?;
//! assert_eq!(traj.t[0], 0.0);
//! assert_eq!(*traj.t.last().expect("samples"), done.file.duration);
//! assert!(traj.u_left.iter().chain(&traj.u_right).all(|u| u.abs() <= 10.0));
//! let yaml = trajectory::joint_trajectory_yaml(&traj, ["left_wheel_joint", "right_wheel_joint"])?;
//! assert!(yaml.contains("joint_names"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::Serialize;

use super::problem::{Problem, ProblemError};
use crate::geometry::{ClosedLoopGeometry, GeometryOptions, GeometrySample};
use crate::refine::RefinedTiming;
use crate::robot::WheelSpeeds;
use crate::timing::TimingLaw;

/// The closed loop's local error per step for trajectories (m, rad).
pub const TRAJECTORY_TOLERANCE: f64 = 1e-10;

/// Most samples one trajectory may have (a 10^4 s law at 1 kHz).
pub const MAX_SAMPLES: usize = 10_000_000;

/// A law sampled in time: one entry per sample in each column.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Time (s).
    pub t: Vec<f64>,
    /// Path arc length of the robot's projection (m).
    pub s: Vec<f64>,
    /// CoM position (m).
    pub x: Vec<f64>,
    /// CoM position (m).
    pub y: Vec<f64>,
    /// Heading $\beta$ (rad, continuous).
    pub heading: Vec<f64>,
    /// CoM speed $\dot\sigma$ (m/s).
    pub v: Vec<f64>,
    /// Heading rate $\dot\beta$ (rad/s).
    pub omega: Vec<f64>,
    /// Wheel speeds (rad/s).
    pub u_left: Vec<f64>,
    /// Wheel speeds (rad/s).
    pub u_right: Vec<f64>,
    /// Wheel accelerations (rad/s^2).
    pub a_left: Vec<f64>,
    /// Wheel accelerations (rad/s^2).
    pub a_right: Vec<f64>,
    /// Wheel angles from the start (rad).
    pub theta_left: Vec<f64>,
    /// Wheel angles from the start (rad).
    pub theta_right: Vec<f64>,
}

/// $q^\prime$ and $q^{\prime\prime}$ at a sample of the closed loop: while the sign law
/// chatters, the mean of the two directions' (its equivalent control, with which the loop
/// moves as the geometry has it, at $\cos\eta$ along the path per metre travelled).
fn wheel_rates(geo: &ClosedLoopGeometry, smp: &GeometrySample) -> (WheelSpeeds, WheelSpeeds) {
    let wp = geo.wheel_path(smp);
    let n = wp.count.clamp(1, 2);
    let mean = |w: &[WheelSpeeds; 2]| {
        let (l, r) = w[..n]
            .iter()
            .fold((0.0, 0.0), |(l, r), q| (l + q.left, r + q.right));
        WheelSpeeds {
            left: l / n as f64,
            right: r / n as f64,
        }
    };
    (mean(&wp.first), mean(&wp.second))
}

/// The law `law` (refined for `p`) sampled at `rate` samples per second from 0, and at its end.
///
/// # Errors
/// `--rate` not positive and finite, or giving more than [`MAX_SAMPLES`] samples.
pub fn sample(p: &Problem, law: &RefinedTiming, rate: f64) -> Result<Trajectory, ProblemError> {
    // The refiner's closed loop holds the heading to its tolerance, enough for the limits;
    // a trajectory played open loop integrates it, so it is sampled from a loop integrated
    // to a far finer one (the law's parameter, the travelled distance, is the same).
    let fine = GeometryOptions {
        tolerance: TRAJECTORY_TOLERANCE,
        ..GeometryOptions::default()
    };
    let geo = &ClosedLoopGeometry::compute(p.robot, p.path.clone(), p.start, p.steering, fine)
        .map_err(ProblemError::from)?;
    let duration = law.duration();
    if !(rate > 0.0 && rate.is_finite()) {
        return Err(ProblemError::new(
            "--rate",
            format!("must be a positive number of samples per second, got {rate}"),
        ));
    }
    let steps = (duration * rate).ceil();
    if !(steps < MAX_SAMPLES as f64) {
        return Err(ProblemError::new(
            "--rate",
            format!("{rate} samples per second over the law's {duration} s make more than {MAX_SAMPLES} samples"),
        ));
    }
    let steps = steps as usize;
    let mut out = Trajectory::default();
    let (mut wl, mut wr) = (0.0, 0.0);
    let mut previous: Option<(f64, WheelSpeeds)> = None;
    for k in 0..=steps {
        let t = (k as f64 / rate).min(duration);
        if k > 0 && t <= out.t[out.t.len() - 1] {
            break;
        }
        let sigma = law.arc_length(t);
        let v = law.speed(t);
        let a = law.acceleration(t);
        let smp = geo.sample(sigma);
        let (q1, q2) = wheel_rates(geo, &smp);
        if let Some((s0, q0)) = previous {
            // Simpson's rule for the wheel angles, the integral of q' over sigma.
            let qm = wheel_rates(geo, &geo.sample(0.5 * (s0 + sigma))).0;
            let h = (sigma - s0) / 6.0;
            wl += h * (q0.left + 4.0 * qm.left + q1.left);
            wr += h * (q0.right + 4.0 * qm.right + q1.right);
        }
        previous = Some((sigma, q1));
        out.t.push(t);
        out.s.push(smp.s);
        out.x.push(smp.point.x);
        out.y.push(smp.point.y);
        out.heading.push(smp.heading);
        out.v.push(v);
        out.omega.push(v * smp.heading_rate);
        out.u_left.push(v * q1.left);
        out.u_right.push(v * q1.right);
        out.a_left.push(a * q1.left + v * v * q2.left);
        out.a_right.push(a * q1.right + v * v * q2.right);
        out.theta_left.push(wl);
        out.theta_right.push(wr);
    }
    Ok(out)
}

impl Trajectory {
    /// Every column by name, in order; the CSV holds the first [`CSV_COLUMNS`].
    pub fn columns(&self) -> [(&'static str, &[f64]); 13] {
        [
            ("t", &self.t),
            ("s", &self.s),
            ("x", &self.x),
            ("y", &self.y),
            ("heading", &self.heading),
            ("v", &self.v),
            ("omega", &self.omega),
            ("u_left", &self.u_left),
            ("u_right", &self.u_right),
            ("a_left", &self.a_left),
            ("a_right", &self.a_right),
            ("theta_left", &self.theta_left),
            ("theta_right", &self.theta_right),
        ]
    }
}

/// How many of [`Trajectory::columns`] the CSV holds: `t` to `u_right`.
pub const CSV_COLUMNS: usize = 9;

/// The trajectory as CSV: a header, then `t, s, x, y, heading, v, omega, u_left, u_right` per
/// sample, each number in the shortest form that reads back to the same value.
pub fn csv(traj: &Trajectory) -> String {
    use std::fmt::Write;
    let columns = traj.columns();
    let columns = &columns[..CSV_COLUMNS];
    let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
    let mut out = names.join(",");
    out.push('\n');
    for k in 0..traj.t.len() {
        for (i, (_, column)) in columns.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            let _ = write!(out, "{sep}{:?}", column[k]);
        }
        out.push('\n');
    }
    out
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct RosDuration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, below 10^9.
    pub nanosec: u32,
}

impl RosDuration {
    /// The duration of `t` seconds, rounded to the nanosecond.
    pub fn from_seconds(t: f64) -> Self {
        let ns = (t * 1e9).round() as i64;
        RosDuration {
            sec: (ns.div_euclid(1_000_000_000)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// In seconds.
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + 1e-9 * self.nanosec as f64
    }
}

/// `std_msgs/Header` with a zero stamp: the trajectory starts when the controller gets it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RosHeader {
    /// The stamp.
    pub stamp: RosStamp,
    /// The frame (empty: joint space).
    pub frame_id: String,
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct RosStamp {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// A list written in YAML's flow style, `[a, b]`: a point is then three short lines, not ten.
fn flow<S: serde::Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    serde_saphyr::FlowSeq(v).serialize(s)
}

/// A duration written in YAML's flow style, `{sec: 1, nanosec: 5}`.
fn flow_duration<S: serde::Serializer>(d: &RosDuration, s: S) -> Result<S::Ok, S::Error> {
    serde_saphyr::FlowMap(d).serialize(s)
}

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct JointTrajectoryPoint {
    /// Joint angles (rad), left then right.
    #[serde(serialize_with = "flow")]
    pub positions: Vec<f64>,
    /// Joint speeds (rad/s).
    #[serde(serialize_with = "flow")]
    pub velocities: Vec<f64>,
    /// Joint accelerations (rad/s^2).
    #[serde(serialize_with = "flow")]
    pub accelerations: Vec<f64>,
    /// Unused (empty).
    #[serde(serialize_with = "flow")]
    pub effort: Vec<f64>,
    /// When the point is reached.
    #[serde(serialize_with = "flow_duration")]
    pub time_from_start: RosDuration,
}

/// `trajectory_msgs/JointTrajectory`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct JointTrajectory {
    /// The header.
    pub header: RosHeader,
    /// The two wheel joints, left then right.
    pub joint_names: Vec<String>,
    /// One point per sample.
    pub points: Vec<JointTrajectoryPoint>,
}

/// The trajectory as a `trajectory_msgs/JointTrajectory` of the two wheel joints named
/// `joints` (left, right), in YAML as `ros2 topic pub` takes it.
///
/// # Errors
/// A joint name that is empty or the same for both wheels (`--joints`); the YAML writer's
/// failure.
pub fn joint_trajectory_yaml(traj: &Trajectory, joints: [&str; 2]) -> Result<String, ProblemError> {
    if joints.iter().any(|j| j.trim().is_empty()) || joints[0] == joints[1] {
        return Err(ProblemError::new(
            "--joints",
            format!("needs two different, non-empty joint names (left,right), got {joints:?}"),
        ));
    }
    let msg = JointTrajectory {
        header: RosHeader {
            stamp: RosStamp { sec: 0, nanosec: 0 },
            frame_id: String::new(),
        },
        joint_names: joints.iter().map(|j| j.to_string()).collect(),
        points: (0..traj.t.len())
            .map(|k| JointTrajectoryPoint {
                positions: vec![traj.theta_left[k], traj.theta_right[k]],
                velocities: vec![traj.u_left[k], traj.u_right[k]],
                accelerations: vec![traj.a_left[k], traj.a_right[k]],
                effort: vec![],
                time_from_start: RosDuration::from_seconds(traj.t[k]),
            })
            .collect(),
    };
    serde_saphyr::to_string(&msg)
        .map_err(|e| ProblemError::new("--trajectory", format!("cannot write the YAML: {e}")))
}
