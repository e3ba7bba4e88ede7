//! Time-warp refinement: the time-optimal law end to end (heading profile, wheel path,
//! both passes, dense report) for N = 100 ... 100000, the same without the heading profile
//! and given the discretised problem, and the minimal warp at N = 1000 and 10000 beside the
//! time-optimal solve of the same problem (`Refiner::solve` given the refiner: the banded
//! interior point, with speed limits only and with an acceleration limit too). Group
//! `starts`: a 1001-point spline path (12 m) from the starts users have (steady heading,
//! facing along the path, facing across it, 0.3 m off the path), the sign law and a wheel
//! acceleration limit, at N = 1000 and 10000: the solve given the problem (where a heading
//! transient needs the exact windows) and end to end.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use diffdrive_refine::{
    geometry::{ClosedLoopGeometry, GeometryOptions},
    path::{Path, Spline},
    refine::{Grid, Limits, Objective, RefineSettings, Refiner, Spacing},
    robot::Robot,
    steering::{Pose, SteeringSettings, Switching},
    timing::ConstantSpeed,
};

fn setup() -> (Robot, Arc<dyn Path>, Pose, SteeringSettings) {
    // A 3.4 m S-curve, started on the path in the steady heading.
    let path: Arc<dyn Path> = Arc::new(
        Spline::new(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4]]).expect("distinct points"),
    );
    let f = path.frame(0.0);
    let start = Pose {
        x: f.point.x,
        y: f.point.y,
        heading: f.tangent_angle + std::f64::consts::PI,
    };
    let steering = SteeringSettings {
        eta: 0.3,
        switching: Switching::BoundaryLayer(0.01),
    };
    (Robot::table_i(), path, start, steering)
}

/// The time-optimal law from the robot and path on: heading profile, wheel path, solve,
/// report; its duration.
fn end_to_end(
    robot: Robot,
    path: &Arc<dyn Path>,
    start: Pose,
    steering: SteeringSettings,
    limits: Limits,
    settings: &RefineSettings,
) -> f64 {
    let geo =
        ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
    Refiner::new(&geo, limits, settings.clone())
        .expect("valid")
        .solve(Objective::TimeOptimal)
        .expect("feasible")
        .report
        .duration
}

fn refine(c: &mut Criterion) {
    let (robot, path, start, steering) = setup();
    let limits = Limits::new(10.0).with_accel(40.0);
    let geo =
        ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
    let mut group = c.benchmark_group("time_optimal");
    group.sample_size(10);
    for n in [100usize, 1000, 10_000, 100_000] {
        let settings = RefineSettings {
            grid: Grid::Uniform(n),
            ..RefineSettings::default()
        };
        group.bench_with_input(BenchmarkId::new("end_to_end", n), &n, |b, _| {
            b.iter(|| end_to_end(robot, &path, start, steering, limits, &settings))
        });
        // What toppra is handed: the discretised problem (both passes and the dense report).
        let refiner = Refiner::new(&geo, limits, settings.clone()).expect("valid");
        group.bench_with_input(BenchmarkId::new("given_problem", n), &n, |b, _| {
            b.iter(|| {
                black_box(&refiner)
                    .solve(Objective::TimeOptimal)
                    .expect("feasible")
                    .report
                    .duration
            })
        });
        group.bench_with_input(BenchmarkId::new("given_geometry", n), &n, |b, _| {
            b.iter(|| {
                Refiner::new(black_box(&geo), limits, settings.clone())
                    .expect("valid")
                    .solve(Objective::TimeOptimal)
                    .expect("feasible")
                    .report
                    .duration
            })
        });
    }
    group.bench_function("heading_profile_only", |b| {
        b.iter(|| {
            ClosedLoopGeometry::new(robot, path.clone(), start, steering)
                .expect("reaches the end")
                .travel()
        })
    });
    // What the looser default integration tolerance (1e-6) buys against the former 1e-8.
    let tight = GeometryOptions {
        tolerance: 1e-8,
        ..GeometryOptions::default()
    };
    group.bench_function("heading_profile_only_tolerance_1e-8", |b| {
        b.iter(|| {
            ClosedLoopGeometry::compute(robot, path.clone(), start, steering, tight)
                .expect("reaches the end")
                .travel()
        })
    });
    group.finish();

    // The minimal warp beside the time-optimal solve of the same problem (its baseline), with
    // speed limits only and with an acceleration limit, towards a schedule faster than the
    // wheels allow in the turns.
    let desired = ConstantSpeed::new(0.33, path.length()).expect("valid");
    let mut group = c.benchmark_group("minimal_warp");
    group.sample_size(10);
    for n in [1000usize, 10_000] {
        for (name, limits) in [
            ("speed_limits", Limits::new(10.0)),
            ("speed_and_accel_limits", Limits::new(10.0).with_accel(40.0)),
        ] {
            let settings = RefineSettings {
                grid: Grid::Graded(n),
                ..RefineSettings::default()
            };
            let refiner = Refiner::new(&geo, limits, settings).expect("valid");
            for (label, objective) in [
                ("time_optimal", Objective::TimeOptimal),
                ("warp", Objective::MinimalWarp(&desired)),
            ] {
                group.bench_function(format!("{label}/{name}/{n}"), |b| {
                    b.iter(|| {
                        black_box(&refiner)
                            .solve(objective)
                            .expect("feasible")
                            .report
                            .duration
                    })
                });
            }
        }
    }
    group.finish();
}

#[path = "../examples/common/starts.rs"]
mod common_starts;

/// The 1001-point S-curve of the `starts` group and its start poses by name.
fn user_starts() -> (Arc<dyn Path>, Vec<(&'static str, Pose)>) {
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&common_starts::points_1001()).expect("distinct points"));
    let starts = common_starts::user_starts(path.as_ref());
    (path, starts)
}

fn starts(c: &mut Criterion) {
    let (path, starts) = user_starts();
    let robot = Robot::table_i();
    let steering = SteeringSettings::default();
    let limits = Limits::new(10.0).with_accel(40.0);
    let mut group = c.benchmark_group("starts");
    group.sample_size(10);
    let tight = GeometryOptions {
        tolerance: 1e-8,
        ..GeometryOptions::default()
    };
    for (name, start) in starts {
        // The heading profile at the default tolerance (1e-6) and at the former 1e-8.
        for (label, options) in [("default", GeometryOptions::default()), ("1e-8", tight)] {
            group.bench_function(format!("{name}/heading_profile/{label}"), |b| {
                b.iter(|| {
                    ClosedLoopGeometry::compute(robot, path.clone(), start, steering, options)
                        .expect("reaches the end")
                        .travel()
                })
            });
        }
        let geo =
            ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
        // The default graded grid and a uniform one of the same N.
        for (spacing, label) in [(Spacing::Graded, "graded"), (Spacing::Uniform, "uniform")] {
            for n in [1000usize, 10_000] {
                let settings = RefineSettings {
                    grid: spacing.grid(n),
                    ..RefineSettings::default()
                };
                let refiner = Refiner::new(&geo, limits, settings.clone()).expect("valid");
                let id = |what: &str| BenchmarkId::new(format!("{name}/{what}/{label}"), n);
                group.bench_function(id("given_problem"), |b| {
                    b.iter(|| {
                        refiner
                            .solve(black_box(Objective::TimeOptimal))
                            .expect("feasible")
                            .report
                            .duration
                    })
                });
                group.bench_function(id("end_to_end"), |b| {
                    b.iter(|| end_to_end(robot, &path, start, steering, limits, &settings))
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, refine, starts);
criterion_main!(benches);
