//! Online re-timing at control rate: the time-optimal law for the rest of the 1001-point
//! S-curve of the `starts` group (12 m, the sign law, wheel speed and acceleration limits)
//! from a robot 30 % along it, at N = 1000 and 10000 grid segments, from the steady heading
//! and from a start facing along the path (a heading transient at the start, behind the
//! robot). Cases: nothing changed; new limits from here on (Um 10 -> 8 rad/s, Am 40 -> 30
//! rad/s^2); a stop request 1 m ahead; a stop the robot cannot make (0.5 cm ahead: the
//! earliest stop is found by galloping); a speed zone over 2 m. Group `disturbance`: the
//! Section V robot 1 path at N = 1000 and 10000, pushed 5 cm sideways 40 % along it: the
//! splice of the closed loop from the pushed pose, and with the re-time after it. Group
//! `fleet`: the Section V pair's shared warp at N = 2000, the limit dropping from 20 to 10
//! rad/s 30 % along, and robot 1 pushed 3 cm sideways there (the splice of its loop, then
//! the re-time of the common law and both robots' laws). Group
//! `retime_to_schedule`: the S-curve at N = 1000 and 10000 re-timed to the minimal warp of a
//! schedule at 0.6 of the time-optimal law's mean speed, from a robot 30 % along on its law
//! and from one held there at rest for 2 s.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use diffdrive_refine::front::paper::{section_v_plan, SectionVPair};
use diffdrive_refine::{
    geometry::ClosedLoopGeometry,
    path::{Path, Spline},
    refine::Objective,
    refine::{Grid, Limits, RefineSettings, Refiner},
    retime::{Changes, Goal, LimitChange, RetimeState, Retimer, SharedRetimer, SpeedZone},
    robot::Robot,
    steering::{Pose, SteeringSettings},
    timing::{ConstantSpeed, TimingLaw},
};

#[path = "../examples/common/starts.rs"]
mod common_starts;

/// Calls `case` with the S-curve's refiner (Um 10, Am 40, uniform grid) from the steady
/// heading and from facing along, at N = 1000 and 10000: the start's name, N, the refiner and
/// the path's length.
fn s_curve_cases(mut case: impl FnMut(&str, usize, &Refiner<'_>, f64)) {
    let path: Arc<dyn Path> =
        Arc::new(Spline::new(&common_starts::points_1001()).expect("distinct points"));
    let starts = common_starts::user_starts(path.as_ref());
    let (robot, steering) = (Robot::table_i(), SteeringSettings::default());
    let limits = Limits::new(10.0).with_accel(40.0);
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
            case(name, n, &refiner, path.length());
        }
    }
}

fn retime(c: &mut Criterion) {
    let mut group = c.benchmark_group("retime");
    s_curve_cases(|name, n, refiner, _| {
        let geo = refiner.geometry();
        let mut retimer = Retimer::new(refiner).expect("valid");
        let law = retimer.original().timing.clone();
        // Between grid nodes, as a control tick finds the robot.
        let here = 0.3 * geo.travel() + 0.37 * geo.travel() / n as f64;
        let state = RetimeState::new(here, law.speed_at(here));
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
    });
    group.finish();
}

fn retime_to_schedule(c: &mut Criterion) {
    let mut group = c.benchmark_group("retime_to_schedule");
    group.sample_size(10);
    s_curve_cases(|name, n, refiner, length| {
        let fastest = refiner.solve(Objective::TimeOptimal).expect("solves");
        let speed = 0.6 * length / fastest.report.duration;
        let schedule: Arc<dyn TimingLaw> =
            Arc::new(ConstantSpeed::new(speed, length).expect("valid"));
        let mut retimer = Retimer::with_goal(refiner, Goal::Schedule(schedule)).expect("valid");
        let law = retimer.original().timing.clone();
        let here = refiner.nodes()[3 * n / 10];
        let on = RetimeState::new(here, law.speed_at(here)).at_time(law.time_at(here));
        let held = RetimeState::new(here, 0.0).at_time(law.time_at(here) + 2.0);
        for (case, state) in [("on_schedule", on), ("after_hold_2s", held)] {
            group.bench_function(BenchmarkId::new(format!("{name}/{case}"), n), |b| {
                b.iter(|| {
                    retimer
                        .retime(black_box(state), &Changes::default())
                        .expect("feasible")
                        .duration()
                })
            });
        }
    });
    group.finish();
}

fn disturbance(c: &mut Criterion) {
    let plan = section_v_plan().expect("circles meet");
    let steering = SteeringSettings::default();
    let pair = SectionVPair::new(&plan, steering).expect("reaches");
    let (geo, path) = (&pair.geometries[0], pair.paths[0].clone());
    let mut group = c.benchmark_group("disturbance");
    for n in [1000usize, 10_000] {
        let settings = RefineSettings {
            grid: Grid::Uniform(n),
            ..RefineSettings::default()
        };
        let refiner = Refiner::new(geo, Limits::new(10.0).with_accel(40.0), settings).expect("ok");
        let retimer = Retimer::new(&refiner).expect("valid");
        let law = retimer.original().timing.clone();
        let here = 0.4 * geo.travel();
        let at = geo.sample(here);
        let normal = path.frame(at.s).normal();
        let pushed = Pose::new(
            at.point.x + 0.05 * normal.x,
            at.point.y + 0.05 * normal.y,
            at.heading,
        )
        .expect("valid");
        let state = RetimeState::new(here, law.speed_at(here));
        group.bench_function(BenchmarkId::new("section_v_push_5cm/splice", n), |b| {
            b.iter_batched(
                || retimer.clone(),
                // The re-timer is handed back, so that its drop (which frees the whole
                // problem) falls outside the timing: a robot keeps its re-timer.
                |mut r| {
                    r.splice(&path, here, pushed).expect("integrates");
                    r
                },
                BatchSize::LargeInput,
            )
        });
        group.bench_function(
            BenchmarkId::new("section_v_push_5cm/splice_and_retime", n),
            |b| {
                b.iter_batched(
                    || retimer.clone(),
                    |mut r| {
                        r.splice(&path, here, pushed).expect("integrates");
                        black_box(
                            r.retime(state, &Changes::default())
                                .expect("feasible")
                                .duration(),
                        );
                        r
                    },
                    BatchSize::LargeInput,
                )
            },
        );
    }
    group.finish();
}

fn fleet(c: &mut Criterion) {
    let plan = section_v_plan().expect("circles meet");
    let pair = SectionVPair::new(&plan, SteeringSettings::default()).expect("reaches");
    let members = pair.members();
    let settings = SectionVPair::shared_settings();
    let limits = Limits::new(20.0).with_accel(40.0);
    let mut retimer =
        SharedRetimer::new(&members, plan.total_angle(), limits, settings).expect("valid");
    let law = retimer.original().parameter.clone();
    let p = 0.3 * plan.total_angle();
    let state = RetimeState::new(p, law.speed_at(p));
    let drop = [LimitChange {
        from: p,
        wheel_speed: 10.0,
        wheel_accel: None,
    }];
    let changes = Changes::default().with_limits(&drop);
    let mut group = c.benchmark_group("fleet");
    group.bench_function("section_v_pair_n2000/limit_drop", |b| {
        b.iter(|| {
            retimer
                .retime(black_box(state), black_box(&changes))
                .expect("feasible")
                .duration()
        })
    });
    group.bench_function("section_v_pair_n2000/limit_drop_and_member_laws", |b| {
        b.iter(|| {
            retimer
                .retime(black_box(state), black_box(&changes))
                .expect("feasible");
            retimer.member_laws().expect("laws").len()
        })
    });
    let travel = retimer.original().members[1].arc_length(law.time_at(p));
    let at = retimer.sample(1, p).expect("moves");
    let normal = pair.paths[1].frame(at.s).normal();
    let pushed = Pose::new(
        at.point.x + 0.03 * normal.x,
        at.point.y + 0.03 * normal.y,
        at.heading,
    )
    .expect("valid");
    let path = pair.paths[1].clone();
    group.bench_function("section_v_pair_n2000/push_3cm_splice", |b| {
        b.iter_batched(
            || retimer.clone(),
            // Handed back, so that its drop falls outside the timing.
            |mut r| {
                r.splice(1, &path, (p, travel), pushed).expect("integrates");
                r
            },
            BatchSize::LargeInput,
        )
    });
    group.bench_function(
        "section_v_pair_n2000/push_3cm_splice_retime_and_member_laws",
        |b| {
            b.iter_batched(
                || retimer.clone(),
                |mut r| {
                    r.splice(1, &path, (p, travel), pushed).expect("integrates");
                    r.retime(state, &Changes::default()).expect("feasible");
                    black_box(r.member_laws().expect("laws").len());
                    r
                },
                BatchSize::LargeInput,
            )
        },
    );
    group.finish();
}

criterion_group!(benches, retime, retime_to_schedule, disturbance, fleet);
criterion_main!(benches);
