#![doc = include_str!("../README.md")]
//!
//! # Modules, in the order the data flows
//! robot and reachable set ([`Robot`], [`ReachableSet`]) -> paths ([`Path`]) and timing laws
//! ([`TimingLaw`], [`Trajectory`]) -> compatibility ([`check_compatibility`]) and global
//! rescaling ([`rescale_to_bound`]).
//!
//! # References
//! A. Zeiaee, R. Soltani-Zarrin, R. Langari, "A Novel Approach for Tracking Control of
//! Differential Drive Robots Subject to Hard Input Constraints". Equation numbers in the
//! docs are this paper's.
#![deny(missing_docs)]

mod compatibility;
mod error;
mod path;
mod reachable;
mod rescale;
mod robot;
mod timing;

pub use compatibility::{check_compatibility, SufficientBound, Verdict};
pub use error::{Error, Result};
pub use path::{
    wrap_angle, CircularArc, Composite, Frame, GraphPath, Kink, Line, Parametric, Path, Projection,
    Spline,
};
pub use reachable::{ReachableSet, SpeedBound};
pub use rescale::{rescale_to_bound, ScaledTiming};
pub use robot::{rotation, Robot, RobotSpec, SingularDirections, SingularValues, WheelSpeeds};
pub use timing::{AnalyticTiming, ConstantSpeed, SampledTiming, SpeedPeak, TimingLaw, Trajectory};
