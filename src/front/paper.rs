//! The scenario of the paper's Section V: two robots carrying a 1 m rod from robot 1 at
//! (2, 1) and robot 2 at (3, 1) to the rod centre $C_f = (-7.4, 2.9)$ by two rotations about
//! the poles $P_{12} = (1, -2)$ and $P_{23} = (-3.5, 3)$ (eqs. 24-28). The paper does not say
//! which of the two switch points its plan uses; [`section_v_plans`] gives both and
//! [`section_v_plan`] the one with the smaller total rotation. Data for `paper-check`, the
//! examples and the tests, kept out of the crate root.

use std::sync::Arc;

use nalgebra::Vector2;

use crate::carry::{plan_paths, two_rotation_plans, RodPose, TwoRotationPlan};
use crate::error::Result;
use crate::geometry::ClosedLoopGeometry;
use crate::path::Path;
use crate::refine::{SharedMember, SharedSettings};
use crate::robot::Robot;
use crate::steering::{Pose, SteeringSettings};

/// The start: rod 1 m, robot 1 at (2, 1), robot 2 at (3, 1).
pub fn section_v_start() -> RodPose {
    RodPose {
        first: Vector2::new(2.0, 1.0),
        second: Vector2::new(3.0, 1.0),
    }
}

/// Where Section V takes the rod centre, $C_f$.
pub const SECTION_V_END_CENTRE: [f64; 2] = [-7.4, 2.9];
/// The two poles of Section V, $P_{12}$ and $P_{23}$.
pub const SECTION_V_POLES: [[f64; 2]; 2] = [[1.0, -2.0], [-3.5, 3.0]];

/// Both two-rotation plans of Section V (the two switch points).
///
/// # Errors
/// None in practice: the scenario's circles meet.
pub fn section_v_plans() -> Result<[TwoRotationPlan; 2]> {
    let v = |p: [f64; 2]| Vector2::new(p[0], p[1]);
    two_rotation_plans(
        section_v_start(),
        v(SECTION_V_END_CENTRE),
        v(SECTION_V_POLES[0]),
        v(SECTION_V_POLES[1]),
    )
}

/// The Section V plan this library uses: of the two, the one with the smaller total rotation.
///
/// # Errors
/// As [`section_v_plans`].
pub fn section_v_plan() -> Result<TwoRotationPlan> {
    let [a, b] = section_v_plans()?;
    Ok(if a.total_angle() <= b.total_angle() {
        a
    } else {
        b
    })
}

/// The two robots of Section V on the paths of `plan`, for the shared warp: the paper's robot
/// (`Robot::table_i`), robot 1 starting along x, robot 2 along y, each closed loop with
/// `steering`.
pub struct SectionVPair {
    /// The plan.
    pub plan: TwoRotationPlan,
    /// Each robot's path.
    pub paths: [Arc<dyn Path>; 2],
    /// Each robot's start pose.
    pub starts: [Pose; 2],
    /// Each robot's closed loop.
    pub geometries: [ClosedLoopGeometry; 2],
}

impl SectionVPair {
    /// The pair on `plan`'s paths.
    ///
    /// # Errors
    /// As [`ClosedLoopGeometry::new`] (none in practice).
    pub fn new(plan: &TwoRotationPlan, steering: SteeringSettings) -> Result<Self> {
        let robot = Robot::table_i();
        let paths = plan_paths(plan)?;
        let start = section_v_start();
        let starts = [
            Pose::new(start.first.x, start.first.y, 0.0)?,
            Pose::new(start.second.x, start.second.y, std::f64::consts::FRAC_PI_2)?,
        ];
        let geometries = [
            ClosedLoopGeometry::new(robot, paths[0].clone(), starts[0], steering)?,
            ClosedLoopGeometry::new(robot, paths[1].clone(), starts[1], steering)?,
        ];
        Ok(SectionVPair {
            plan: *plan,
            paths,
            starts,
            geometries,
        })
    }

    /// The shared warp's settings for the pair: 2000 segments of the rotation angle (the
    /// tests, benches and paper-check's Section V rows all use these).
    pub fn shared_settings() -> SharedSettings {
        SharedSettings {
            segments: 2000,
            ..SharedSettings::default()
        }
    }

    /// The members of the shared warp: the common parameter is the angle turned so far,
    /// about the first pole and then the second.
    pub fn members(&self) -> Vec<SharedMember<'_>> {
        let plan = self.plan;
        (0..2)
            .map(|i| SharedMember {
                geometry: &self.geometries[i],
                path_arc_length: Box::new(move |p: f64| plan.arc_length_at_angle(i, p)),
            })
            .collect()
    }
}
