//! The names most programs need, for `use diffdrive_refine::prelude::*`: a robot and a path,
//! the closed loop, the refiner and its limits, the re-timer, the follower and the simulation.
//! Everything else is in the module of its concept.

pub use crate::controller::{Command, PathFollower};
pub use crate::error::{Error, Result};
pub use crate::geometry::ClosedLoopGeometry;
pub use crate::path::{CircularArc, Composite, Line, Path, Spline};
pub use crate::refine::{Grid, Limits, Objective, RefineSettings, Refined, Refiner};
pub use crate::retime::{Changes, RetimeState, Retimer};
pub use crate::robot::{ReachableSet, Robot, WheelSpeeds};
pub use crate::sim::{simulate, SimLog, SimSettings, StopReason};
pub use crate::steering::{Pose, SteeringSettings};
pub use crate::timing::{TimingLaw, Trajectory};
pub use crate::warning::Warning;
