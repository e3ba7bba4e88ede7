//! Online re-timing at control rate: the time-optimal law for the rest of the 1001-point
//! S-curve of the `starts` group (12 m, the sign law, wheel speed and acceleration limits)
//! from a robot 30 % along it, at N = 1000 and 10000 grid segments, from the steady heading
//! and from a start facing along the path (a heading transient at the start, behind the
//! robot). Cases: nothing changed; new limits from here on (Um 10 -> 8 rad/s, Am 40 -> 30
//! rad/s^2); a stop request 1 m ahead; a stop the robot cannot make (0.5 cm ahead: the
//! earliest stop is found by bisection); a speed zone over 2 m.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use diffdrive_refine::{
    Changes, ClosedLoopGeometry, Grid, LimitChange, Limits, Path, RefineSettings, Refiner,
    RetimeState, Retimer, Robot, SpeedZone, Spline, SteeringSettings, TimingLaw,
};

#[path = "../examples/common/starts.rs"]
mod common_starts;

fn retime(c: &mut Criterion) {
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&common_starts::points_1001()).expect("distinct points"));
    let starts = common_starts::user_starts(path.as_ref());
    let robot = Robot::table_i();
    let steering = SteeringSettings::default();
    let limits = Limits::new(10.0).with_accel(40.0);
    let mut group = c.benchmark_group("retime");
    for (name, start) in starts
        .into_iter()
        .filter(|(n, _)| *n == "steady" || *n == "facing_along")
    {
        let geo =
            ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches the end");
        for n in [1000usize, 10_000] {
            let settings = RefineSettings {
                grid: Grid::Uniform(n),
                ..RefineSettings::default()
            };
            let refiner = Refiner::new(&geo, limits, settings).expect("valid");
            let mut retimer = Retimer::new(&refiner).expect("valid");
            let law = retimer.original().timing.clone();
            // Between grid nodes, as a control tick finds the robot.
            let here = 0.3 * geo.travel() + 0.37 * geo.travel() / n as f64;
            let state = RetimeState {
                travel: here,
                speed: law.speed_at(here),
            };
            let lowered = [LimitChange {
                from: here,
                wheel_speed: 8.0,
                wheel_accel: Some(30.0),
            }];
            let zone = [SpeedZone {
                from: here + 1.0,
                to: here + 3.0,
                speed: 0.2,
            }];
            let cases = [
                ("no_change", Changes::default()),
                ("new_limits", Changes::default().with_limits(&lowered)),
                ("stop_1m_ahead", Changes::default().with_stop(here + 1.0)),
                ("stop_too_close", Changes::default().with_stop(here + 0.005)),
                ("speed_zone", Changes::default().with_zones(&zone)),
            ];
            for (case, changes) in cases {
                group.bench_function(BenchmarkId::new(format!("{name}/{case}"), n), |b| {
                    b.iter(|| {
                        retimer
                            .retime(black_box(state), black_box(&changes))
                            .expect("feasible")
                            .duration()
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, retime);
criterion_main!(benches);
