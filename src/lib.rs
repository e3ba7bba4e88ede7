#![doc = include_str!("../README.md")]
//!
//! # Modules, in the order the data flows
//! [`robot`] (the robot of eq. 1 and its reachable set) -> [`path`] and [`timing`] (paths and
//! timing laws) -> [`compatibility`] (Theorems I and II, the rescaling of eq. 15) ->
//! [`steering`] and [`geometry`] (the closed loop's heading along the path) -> [`refine`]
//! (timing laws that keep the wheels within their limits) -> [`retime`] (the same for the rest
//! of the path while the robot runs) -> [`controller`] (the Theorem III follower) -> [`sim`]
//! (the sampled closed loop, with events). [`carry`] is the paper's two-robot load carrying;
//! [`error`] and [`warning`] are shared by all. The [`front`] end (problem files, the tool the
//! command line and Python share, plots, the paper's data) sits on top; [`prelude`] has the
//! names most programs need.
//!
//! # References
//! A. Zeiaee, R. Soltani-Zarrin, R. Langari, "A Novel Approach for Tracking Control of
//! Differential Drive Robots Subject to Hard Input Constraints". Equation numbers in the
//! docs are this paper's.
#![deny(missing_docs)]

pub mod carry;
pub mod compatibility;
pub mod controller;
pub mod error;
pub mod front;
pub mod geometry;
mod intervals;
pub mod path;
pub mod prelude;
pub mod refine;
pub mod retime;
pub mod robot;
pub mod sim;
pub mod steering;
pub mod timing;
pub mod warning;

pub use error::{Error, Result};
