//! The same time-optimal problem given to `copp` (the Rust TOPP crate): the wheel path at our
//! nodes as four joints (left and right for each of the two directions the sign law may
//! command; the same twice where there is one), speed and acceleration limits on each.

use copp::robot::Robot as CoppRobot;
use copp::solver::topp2_ra::{
    s_to_t_topp2, topp2_ra, ReachSet2OptionsBuilder, Topp2ProblemBuilder,
};
use diffdrive_refine::geometry::ClosedLoopGeometry;
use nalgebra::DMatrix;

/// The wheel path at `nodes`: q' and q'' as 4 x n matrices.
pub fn wheel_path(geo: &ClosedLoopGeometry, nodes: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = nodes.len();
    let (mut d1, mut d2) = (DMatrix::zeros(4, n), DMatrix::zeros(4, n));
    for (k, &sigma) in nodes.iter().enumerate() {
        let wp = geo.wheel_path(&geo.sample(sigma));
        for (dir, side) in [(0, 0), (wp.count - 1, 1)] {
            d1[(2 * side, k)] = wp.first[dir].left;
            d1[(2 * side + 1, k)] = wp.first[dir].right;
            d2[(2 * side, k)] = wp.second[dir].left;
            d2[(2 * side + 1, k)] = wp.second[dir].right;
        }
    }
    (d1, d2)
}

/// copp's robot for the wheel path: stations `nodes`, limits `um` and `am` on each joint.
pub fn robot(
    nodes: &[f64],
    d1: &DMatrix<f64>,
    d2: &DMatrix<f64>,
    um: f64,
    am: f64,
) -> CoppRobot<usize> {
    let n = nodes.len();
    let mut robot = CoppRobot::with_capacity(4, n);
    let q = DMatrix::<f64>::zeros(4, n);
    let (vmax, vmin) = (vec![um; 4], vec![-um; 4]);
    let (amax, amin) = (vec![am; 4], vec![-am; 4]);
    robot
        .with_s(nodes)
        .expect("stations")
        .with_q(&q.as_view(), &d1.as_view(), &d2.as_view(), None, 0)
        .expect("the wheel path")
        .with_axial_velocity((vmax.as_slice(), n), (vmin.as_slice(), n), 0)
        .expect("speed limits")
        .with_axial_acceleration((amax.as_slice(), n), (amin.as_slice(), n), 0)
        .expect("acceleration limits");
    robot
}

/// copp's TOPP2-RA law on `robot` from rest to rest: the squared speeds and the times at the
/// stations, and the duration.
pub fn solve(robot: &CoppRobot<usize>, nodes: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
    let n = nodes.len();
    let problem = Topp2ProblemBuilder::new(robot, (0, n - 1), (0.0, 0.0))
        .build()
        .expect("a problem");
    let options = ReachSet2OptionsBuilder::new().build().expect("options");
    let a = topp2_ra(&problem, &options).expect("a law");
    let (t_final, times) = s_to_t_topp2(nodes, &a, 0.0).expect("times");
    (a, times, t_final)
}
