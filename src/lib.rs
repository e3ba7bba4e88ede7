#![doc = include_str!("../README.md")]
//!
//! # Modules, in the order the data flows
//! robot and reachable set ([`Robot`], [`ReachableSet`]) -> paths ([`Path`]) and timing laws
//! ([`TimingLaw`], [`Trajectory`]) -> compatibility ([`check_compatibility`]) and global
//! rescaling ([`rescale_to_bound`]) -> closed-loop geometry ([`ClosedLoopGeometry`], with the
//! steering law [`SteeringSettings`]) -> controller ([`PathFollower`]) -> simulation
//! ([`simulate`], [`simulate_fleet`]). The time-warp ([`Refiner`]) sits between the
//! geometry and the controller: it turns the closed loop and the wheel limits into a timing
//! law the controller follows without its wheels ever saturating, and the re-timer
//! ([`Retimer`]) gives the time-optimal law for the rest of the path when limits, stops or
//! speed zones change while the robot runs ([`simulate_events`] runs such scenarios).
//!
//! # References
//! A. Zeiaee, R. Soltani-Zarrin, R. Langari, "A Novel Approach for Tracking Control of
//! Differential Drive Robots Subject to Hard Input Constraints". Equation numbers in the
//! docs are this paper's.
#![deny(missing_docs)]

mod carry;
mod compatibility;
mod controller;
mod error;
mod events;
mod geometry;
pub mod paper;
mod path;
#[cfg(feature = "cli")]
pub mod plot;
mod problem;
mod reachable;
mod refine;
mod rescale;
mod robot;
mod simulation;
mod steering;
mod timing;
pub mod tool;
mod warning;

pub use carry::{
    max_rod_error, plan_paths, pole, rod_length_error, rotate_about, two_rotation_plans,
    velocity_ratio, PoleRotation, RodPose, TwoRotationPlan,
};
pub use compatibility::{check_compatibility, HeadingAwareVerdict, SufficientBound, Verdict};
pub use controller::{Command, PathFollower};
pub use error::{ConvexFailure, ConvexProblem, Error, Result, Why};
pub use events::{
    simulate_events, simulate_fleet_events, validate_events, Event, EventRun, EventSettings,
    FleetEventRun, LimitsInForce, RetimeRecord, MAX_EVENTS,
};
pub use geometry::{
    ClosedLoopGeometry, GeometryOptions, GeometrySample, Progress, TickInflation, WheelPath,
    CERTIFIED_MIN_PHI, CERTIFIED_MIN_RELAXATION, MAX_TICK_RELAXATION, MAX_TICK_SWING,
    TURN_ROUND_BAND, UNSTABLE_HEADING_BAND,
};
pub use path::{
    wrap_angle, CircularArc, Composite, Frame, GraphPath, Kink, Line, NativeParameter, Parametric,
    Path, Projection, Spline,
};
pub use problem::{Problem, ProblemError, MAX_POINTS};
pub use reachable::{ReachableSet, SpeedBound};
pub use refine::{
    shared_time_optimal, Boundary, Changes, Grid, LimitChange, Limits, Objective, ObjectiveKind,
    Placement, RefineSettings, Refined, RefinedTiming, Refiner, Report, RetimeState, Retimed,
    Retimer, ScheduleDeviation, SharedMember, SharedRefined, SharedRetimer, SharedSettings,
    SolveStatus, SolverInfo, Spacing, SpeedZone, Splice, TimeOptimalSolver, DEFAULT_MARGIN,
    MAX_GRID, MAX_SHARED_SEGMENTS, ROUNDING_EXCESS,
};
pub use rescale::{rescale_to_bound, ScaledTiming};
pub use robot::{rotation, Robot, RobotSpec, SingularDirections, SingularValues, WheelSpeeds};
pub use simulation::{
    hold, shared_gamma, simulate, simulate_fleet, simulate_stream, Record, SimLog, SimSettings,
    SimSummary, StopReason, MAX_TICKS,
};
pub use steering::{Pose, SteeringSettings, Switching};
pub use timing::{
    AnalyticTiming, ConstantSpeed, PiecewiseSpeed, SampledTiming, SpeedLaw, SpeedPeak, SpeedSource,
    TimingLaw, Trajectory,
};
pub use warning::{Uncertified, Warning};
