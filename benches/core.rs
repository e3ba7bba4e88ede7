//! Core queries: wheel speeds, the rhombus bound, and path projection with a warm start.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use diffdrive_refine::{
    path::{Path, Spline},
    robot::{ReachableSet, Robot},
};
use nalgebra::Vector2;

fn core(c: &mut Criterion) {
    let robot = Robot::table_i();
    let set = ReachableSet::new(robot, 20.0).expect("valid limit");
    c.bench_function("wheel_speeds", |b| {
        b.iter(|| robot.wheel_speeds(black_box(0.3), black_box(Vector2::new(0.2, -0.1))))
    });
    c.bench_function("max_speed", |b| {
        b.iter(|| set.max_speed(black_box(0.3), black_box(1.1)))
    });
    let pts: Vec<[f64; 2]> = (0..50)
        .map(|k| {
            let x = 0.2 * k as f64;
            [x, (x * 0.7).sin()]
        })
        .collect();
    let spline = Spline::new(&pts).expect("distinct points");
    let s0 = 0.4 * spline.length();
    let f = spline.frame(s0);
    let p = f.point + f.normal() * 0.02;
    c.bench_function("spline_project_hinted", |b| {
        b.iter(|| spline.project(black_box(p), Some(black_box(s0 - 0.001))))
    });
    c.bench_function("spline_project_global", |b| {
        b.iter(|| spline.project(black_box(p), None))
    });
}

criterion_group!(benches, core);
criterion_main!(benches);
