//! Against copp, the Rust TOPP crate that is our peer (TOPP2-RA, a reachability analysis):
//! both given the same wheel path q'(sigma), q''(sigma) at our nodes (four joints: left and
//! right for each direction the sign law may command) and the same speed and acceleration
//! limits. Per case: copp's solve alone, copp building its constraints from the wheel path
//! and solving, ours given the problem (the default graded grid, the limits kept between
//! the nodes and for the sampled loop), and ours end to end (heading profile, wheel path,
//! solve, dense report). Cases: the 12 m, 1001-point S-curve and the 50 m kinked track of
//! 1001 points, each from the steady heading and facing along the path, at N = 1000 and
//! 10000.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::{Limits, Objective, RefineSettings, Refiner, Spacing},
    robot::Robot,
    steering::SteeringSettings,
};

#[path = "../tests/common/peer.rs"]
mod peer;

#[path = "../examples/common/starts.rs"]
mod starts;

fn peer(c: &mut Criterion) {
    let (um, am) = (10.0, 40.0);
    let limits = Limits::new(um).with_accel(am);
    let robot = Robot::table_i();
    let steering = SteeringSettings::default();
    let paths: [(&str, Arc<dyn Path>); 2] = [
        (
            "s_curve_12m",
            Arc::new(Spline::new(&starts::points_1001()).expect("a path")),
        ),
        (
            "track_50m",
            Arc::new(Spline::new(&starts::track_50m()).expect("a track")),
        ),
    ];
    let mut group = c.benchmark_group("peer");
    group.sample_size(10);
    for (path_name, path) in &paths {
        for (start_name, start) in starts::user_starts(path.as_ref()) {
            if start_name != "steady" && start_name != "facing_along" {
                continue;
            }
            let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering)
                .expect("reaches the end");
            for n in [1000usize, 10_000] {
                let settings = RefineSettings {
                    grid: Spacing::Graded.grid(n),
                    ..RefineSettings::default()
                };
                let refiner = Refiner::new(&geo, limits, settings.clone()).expect("valid");
                let nodes = refiner.nodes().to_vec();
                let (d1, d2) = peer::wheel_path(&geo, &nodes);
                let (um_m, am_m) = (um * (1.0 - limits.margin), am * (1.0 - limits.margin));
                let id = |what: &str| format!("{path_name}/{start_name}/{what}/{n}");
                let built = peer::robot(&nodes, &d1, &d2, um_m, am_m);
                group.bench_function(id("copp_solve"), |b| {
                    b.iter(|| peer::solve(black_box(&built), &nodes).2)
                });
                group.bench_function(id("copp_build_and_solve"), |b| {
                    b.iter(|| {
                        let robot = peer::robot(black_box(&nodes), &d1, &d2, um_m, am_m);
                        peer::solve(&robot, &nodes).2
                    })
                });
                group.bench_function(id("ours_given_problem"), |b| {
                    b.iter(|| {
                        refiner
                            .solve(black_box(Objective::TimeOptimal))
                            .expect("a law")
                            .report
                            .duration
                    })
                });
                group.bench_function(id("ours_end_to_end"), |b| {
                    b.iter(|| {
                        let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering)
                            .expect("reaches the end");
                        Refiner::new(&geo, limits, settings.clone())
                            .expect("valid")
                            .solve(Objective::TimeOptimal)
                            .expect("a law")
                            .report
                            .duration
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, peer);
criterion_main!(benches);
