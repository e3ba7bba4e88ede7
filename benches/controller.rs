//! One controller tick, and the Section V simulation (two robots, 1 kHz control).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use diffdrive_refine::front::paper::section_v_plan;
use diffdrive_refine::{
    carry::plan_paths,
    controller::{Command, PathFollower},
    robot::Robot,
    sim::{shared_gamma, simulate_fleet, SimSettings},
    steering::{Pose, SteeringSettings},
    timing::{SpeedLaw, SpeedSource},
};

fn followers(um: f64) -> (Vec<PathFollower>, [Pose; 2]) {
    // The plan paper-check uses: the smaller total rotation.
    let plan = section_v_plan().expect("the circles meet");
    let paths = plan_paths(&plan).expect("valid plan");
    let laws = plan.speed_laws(0.35).expect("valid speed");
    let f = (0..2)
        .map(|i| {
            let law = SpeedLaw::new(Arc::new(laws[i].clone()), SpeedSource::PathArcLength);
            PathFollower::new(
                Robot::table_i(),
                paths[i].clone(),
                SteeringSettings::default(),
                law,
                Some(um),
            )
            .expect("valid settings")
        })
        .collect();
    let starts = [
        Pose {
            x: 2.0,
            y: 1.0,
            heading: 0.0,
        },
        Pose {
            x: 3.0,
            y: 1.0,
            heading: std::f64::consts::FRAC_PI_2,
        },
    ];
    (f, starts)
}

fn controller(c: &mut Criterion) {
    let (mut f, _) = followers(10.0);
    let mut follower = f.remove(0);
    // Warm start on the path, as in a running loop.
    let pose = Pose {
        x: 1.5,
        y: 1.1,
        heading: 0.2,
    };
    follower.tick(0.0, &pose, 1e-3);
    c.bench_function("controller_tick", |b| {
        b.iter(|| follower.command(black_box(1.0), black_box(&pose), 1e-3))
    });
    let mut group = c.benchmark_group("section_v_simulation");
    group.sample_size(20);
    for um in [20.0, 10.0] {
        group.bench_function(format!("um{um}_shared_gamma"), |b| {
            b.iter_batched(
                || followers(um),
                |(mut f, starts)| {
                    simulate_fleet(
                        &mut f,
                        &starts,
                        &SimSettings::default(),
                        |c: &mut [Command]| shared_gamma(c),
                    )
                    .expect("valid")
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, controller);
criterion_main!(benches);
