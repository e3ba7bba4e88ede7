//! The front end: what reads a user's files and answers them, built on the core modules and
//! used by the command-line tool, the Python package and `paper-check`.
//!
//! - [`problem`]: the JSON problem file ([`Problem`]) and its translation into the library's
//!   objects, every error naming its field ([`ProblemError`]);
//! - [`path_files`]: paths from CSV files and ROS `nav_msgs/Path` messages;
//! - [`tool`]: what the command-line tool does with a problem (refine, check, simulate, run
//!   a scenario of events), as library functions, so that every front end runs one code;
//! - [`trajectory`]: a refined law sampled in time for a wheel controller (CSV, ROS
//!   `JointTrajectory`);
//! - [`plot`] (feature `cli`): the line charts the tool, `paper-check` and the examples draw;
//! - [`paper`]: the data of the paper's Section V scenario.

pub mod paper;
pub mod path_files;
#[cfg(feature = "cli")]
pub mod plot;
pub mod problem;
pub mod tool;
pub mod trajectory;

pub use problem::{schema, ClosedTrack, Problem, ProblemError, MAX_POINTS};
