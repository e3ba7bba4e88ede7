//! Scenarios with re-timing in the loop: after every re-time the simulated wheel speeds and
//! accelerations stay within the limits in force with gamma = 1, and stops are honoured.

mod common;

use std::sync::Arc;

use common::{heading_amplification, practical_robot, smooth_points};
use diffdrive_refine::prelude::*;
use diffdrive_refine::{
    refine::SolveStatus,
    retime::{Goal, SharedRetimer},
    sim::{
        simulate_events, simulate_fleet_events, validate_events, Event, EventRun, EventSettings,
        RetimeRecord,
    },
    steering::Switching,
    timing::{SpeedLaw, SpeedSource},
};
use proptest::prelude::*;

fn spline(pts: &[[f64; 2]]) -> Arc<dyn Path> {
    Arc::new(Spline::new(pts).expect("distinct points"))
}

/// A robot on a spline through `pts`, starting at its first point with `heading`, with the
/// boundary layer or the sign law; `None` for a start balanced on the heading's unstable
/// equilibrium (see `heading_amplification`).
fn case(
    robot: Robot,
    pts: &[[f64; 2]],
    heading: f64,
    layer: bool,
) -> Option<(Arc<dyn Path>, Pose, SteeringSettings, ClosedLoopGeometry)> {
    let path = spline(pts);
    let f0 = path.frame(0.0);
    let start = Pose::new(f0.point.x, f0.point.y, heading).expect("finite");
    let switching = if layer {
        Switching::BoundaryLayer(0.01)
    } else {
        Switching::Sign
    };
    let steering = SteeringSettings {
        eta: 0.3,
        switching,
    };
    let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches");
    (heading_amplification(&geo, path.clone(), start) <= 100.0)
        .then_some((path, start, steering, geo))
}

/// The wheel limits in force at a record: those of the last re-time before it from where
/// its law meets them; before that point, at most the highest of any (a later re-time may
/// move a change the robot could not meet together with a new one).
fn limits_at(base: (f64, f64), retimes: &[RetimeRecord], t: f64, travel: f64) -> (f64, f64) {
    let before: Vec<&RetimeRecord> = retimes.iter().filter(|r| r.t <= t).collect();
    match before.last() {
        Some(r) if travel >= r.limits.from => (
            r.limits.wheel_speed,
            r.limits.wheel_accel.unwrap_or(f64::INFINITY),
        ),
        _ => before.iter().fold(base, |m, r| {
            let a = r.limits.wheel_accel.unwrap_or(f64::INFINITY);
            (m.0.max(r.limits.wheel_speed), m.1.max(a))
        }),
    }
}

/// The refiner of `settings`, at the longest period that works (90 % of it) where the
/// settings' 1 ms is too long for a fast robot: its law is certified, and run, there.
fn refiner_at_a_working_period<'g>(
    geo: &'g ClosedLoopGeometry,
    limits: Limits,
    settings: RefineSettings,
) -> Refiner<'g> {
    match Refiner::new(geo, limits, settings.clone()) {
        Err(diffdrive_refine::Error::PeriodTooLong { longest, .. }) => Refiner::new(
            geo,
            limits,
            RefineSettings {
                period: 0.9 * longest,
                ..settings
            },
        )
        .expect("valid at the period that works"),
        other => other.expect("valid"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random robots, spline paths and start headings; a limit change (each limit up or
    /// down), a speed zone and a stop with a wait at random times; both switching laws. With
    /// the boundary layer tick-to-tick wheel-speed changes measure the acceleration (the sign
    /// law chatters between two directions, so there only speeds and gamma are checked).
    #[test]
    fn retimed_scenarios_keep_the_limits_with_gamma_one(
        robot in practical_robot(), pts in smooth_points(3..5), heading in -3.2f64..3.2,
        um in 5.0f64..30.0, am in 20.0f64..200.0, layer in any::<bool>(),
        (t_limits, k_speed, k_accel) in (0.05f64..0.9, 0.5f64..1.5, prop::option::of(0.5f64..1.5)),
        (t_zone, zone_at, zone_len, zone_k) in (0.0f64..0.9, 0.0f64..0.8, 0.05f64..0.3, 0.2f64..0.9),
        (t_stop, stop_ahead, wait) in (0.05f64..0.9, prop::option::of(0.0f64..0.5), 0.0f64..1.0),
    ) {
        let case = case(robot, &pts, heading, layer);
        prop_assume!(case.is_some());
        let Some((path, start, steering, geo)) = case else { return Ok(()) };
        let limits = Limits::new(um).with_accel(am);
        // Strict, so that the law keeps the limits between the nodes of a heading transient
        // too (without it the dense resampling may exceed them by up to about 1 %, which the
        // tick-to-tick check below would see).
        let strict = RefineSettings { strict: true, ..RefineSettings::default() };
        let refiner = refiner_at_a_working_period(&geo, limits, strict);
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let original = retimer.original().report.duration;
        let travel = geo.travel();
        let peak = retimer.original().timing.max_speed().speed;
        let mut events = vec![
            Event::Limits {
                time: t_limits * original,
                wheel_speed: k_speed * um,
                wheel_accel: k_accel.map(|k| k * am),
            },
            Event::Zone {
                time: t_zone * original,
                from: zone_at * travel,
                to: (zone_at + zone_len) * travel,
                speed: zone_k * peak,
            },
            Event::Stop {
                time: t_stop * original,
                at: stop_ahead.map(|f| f * travel),
                wait: Some(wait),
            },
        ];
        events.sort_by(|a, b| a.time().total_cmp(&b.time()));
        let mut f = PathFollower::new(robot, path, steering, retimer.original().speed_law(), Some(um))
            .expect("valid");
        let period = (5e-4 * robot.axle_offset() / peak).min(refiner.settings().period);
        let settings = EventSettings {
            sim: SimSettings {
                period,
                max_time: (8.0 * original + wait + 1.0).min(1.9e7 * period),
                ..SimSettings::default()
            },
            ..EventSettings::default()
        };
        let mut log = Vec::new();
        let run = simulate_events(&mut retimer, &mut f, start, &events, &settings, |r| log.push(*r))
            .expect("valid");
        prop_assert_eq!(run.reason, StopReason::Arrived, "{:?} {:?}", run.summary, run.retimes);
        prop_assert!(run.summary.min_gamma == 1.0, "gamma {}", run.summary.min_gamma);
        // One per tick with events (two may fall in one tick, and raised limits may bring the
        // robot in before the later ones) and the start after the wait.
        prop_assert!((1..=4).contains(&run.retimes.len()), "{:?}", run.retimes);
        for pair in log.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            let (u_max, a_new) = limits_at((um, am), &run.retimes, b.t, b.travel);
            // At the tick of a change the command moves by the mean of the two laws'
            // accelerations (see simulate_events): within the higher of the two limits.
            let a_max = a_new.max(limits_at((um, am), &run.retimes, a.t, a.travel).1);
            let u = b.command.u.max_abs();
            prop_assert!(u <= u_max * (1.0 + 1e-9), "|u| {u} > {u_max} at t {}", b.t);
            let du = (b.command.u.left - a.command.u.left).abs()
                .max((b.command.u.right - a.command.u.right).abs()) / period;
            prop_assert!(!layer || du <= a_max * (1.0 + 0.01), "du/dt {du} > {a_max} at t {} travel {} {:?}", b.t, b.travel, run.retimes);
        }
        // The stop: where it was honoured, the robot stood at or before the requested point.
        // The last re-time with the stop in force placed it (a later limit change may move it).
        let Some(stop) = run.retimes.iter().rev().find_map(|r| r.stop) else {
            // Raised limits can bring the robot in before the stop is asked.
            prop_assert!(run.summary.duration <= t_stop * original + period, "{:?}", run.retimes);
            return Ok(());
        };
        let stood = log.iter().find(|r| r.command.speed == 0.0 && r.t > t_stop * original);
        let Some(stood) = stood else {
            // Only a stop at the path's end (asked within the braking distance of it) is the
            // run's end rather than a stand.
            prop_assert!(stop.at >= travel * (1.0 - 1e-12), "no stand for {:?}: {:?}", stop, run.retimes);
            return Ok(());
        };
        if stop.honoured() {
            prop_assert!(stood.travel <= stop.requested + 1e-9, "{} > {:?}", stood.travel, stop);
        }
        prop_assert!(stood.travel <= stop.at + 1e-9 && stood.travel >= stop.at - 0.01 * travel,
                     "{} vs {:?}", stood.travel, stop);
    }
}

/// The scenario several tests share: the robot of Table I on a 4-point spline, started at
/// its first point facing 1 rad, the default steering, its law for Um = 10, Am = 40.
struct SCurve {
    path: Arc<dyn Path>,
    start: Pose,
    steering: SteeringSettings,
    robot: Robot,
    geo: ClosedLoopGeometry,
}

impl SCurve {
    fn new() -> Self {
        let path = spline(&[[0.0, 0.0], [1.0, 0.4], [2.0, 0.0], [3.0, -0.3]]);
        let start = Pose::new(0.0, 0.0, 1.0).expect("valid");
        let steering = SteeringSettings::default();
        let robot = Robot::table_i();
        let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches");
        SCurve {
            path,
            start,
            steering,
            robot,
            geo,
        }
    }

    fn retimer(&self) -> Retimer<'_> {
        let limits = Limits::new(10.0).with_accel(40.0);
        let refiner = Refiner::new(&self.geo, limits, RefineSettings::default()).expect("valid");
        Retimer::new(&refiner).expect("valid")
    }

    /// The follower of `law` with the online gamma at `limit`.
    fn follower(&self, law: SpeedLaw, limit: f64) -> PathFollower {
        PathFollower::new(
            self.robot,
            self.path.clone(),
            self.steering,
            law,
            Some(limit),
        )
        .expect("valid")
    }

    /// `events` from the start on the re-timer's original law, the online gamma at `limit`.
    fn run(
        &self,
        retimer: &mut Retimer<'_>,
        events: &[Event],
        settings: &EventSettings,
        limit: f64,
    ) -> Result<EventRun> {
        let mut f = self.follower(retimer.original().speed_law(), limit);
        simulate_events(retimer, &mut f, self.start, events, settings, |_| {})
    }
}

#[test]
fn a_hold_waits_and_a_stop_for_good_does_not_arrive() {
    let sc = SCurve::new();
    let mut retimer = sc.retimer();
    let law = retimer.original().speed_law();
    let original = retimer.original().report.duration;
    let mut f = sc.follower(law, 10.0);
    let settings = EventSettings::default();
    // A hold of 2 s: the run is about 2 s longer (and the stop and start cost a little).
    let hold = [Event::Stop {
        time: 0.5 * original,
        at: None,
        wait: Some(2.0),
    }];
    let run =
        simulate_events(&mut retimer, &mut f, sc.start, &hold, &settings, |_| {}).expect("valid");
    assert_eq!(run.reason, StopReason::Arrived);
    let extra = run.summary.duration - original;
    assert!(extra > 2.0 && extra < 2.0 + 0.2 * original, "{extra}");
    // A stop for good at 60 % of the way: the robot stops there, not at the end.
    let stop = [Event::Stop {
        time: 0.1 * original,
        at: Some(0.6 * sc.geo.travel()),
        wait: None,
    }];
    let run =
        simulate_events(&mut retimer, &mut f, sc.start, &stop, &settings, |_| {}).expect("valid");
    assert_eq!(run.reason, StopReason::StoppedAway);
    assert!(run.retimes[0].stop.is_some_and(|s| s.honoured()));
    // Without re-timing a stop cannot be honoured: said so.
    let off = EventSettings {
        retime: false,
        ..settings
    };
    let err = simulate_events(&mut retimer, &mut f, sc.start, &stop, &off, |_| {}).err();
    assert_eq!(err.and_then(|e| e.field()), Some("events"));
}

#[test]
fn without_retiming_gamma_acts_and_with_it_the_law_is_met() {
    let sc = SCurve::new();
    let mut retimer = sc.retimer();
    let original = retimer.original().report.duration;
    let drop = [Event::Limits {
        time: 0.3 * original,
        wheel_speed: 6.0,
        wheel_accel: None,
    }];
    let law = retimer.original().speed_law();
    let mut f = sc.follower(law, 10.0);
    let mut runs = vec![];
    for retime in [true, false] {
        let settings = EventSettings {
            retime,
            ..EventSettings::default()
        };
        let run = simulate_events(&mut retimer, &mut f, sc.start, &drop, &settings, |_| {})
            .expect("valid");
        assert_eq!(run.reason, StopReason::Arrived);
        runs.push(run);
    }
    assert_eq!(runs[0].summary.min_gamma, 1.0);
    assert!(
        runs[1].summary.min_gamma < 0.9,
        "{}",
        runs[1].summary.min_gamma
    );
    assert!(runs[0].summary.max_wheel_speed <= 10.0);
    assert_eq!(runs[0].retimes.len(), 1);
    assert!(runs[1].retimes.is_empty());
}

/// Limit changes in quick succession, before the robot has slowed down for the first, are a
/// valid scenario: the later supersedes what is not yet in force (a drop to 3 then a rise to
/// 9 a tenth of a second later), and so is a long run of them. Every re-time keeps gamma at
/// 1 and the robot arrives.
#[test]
fn limit_changes_in_quick_succession_are_a_valid_scenario() {
    let sc = SCurve::new();
    let mut retimer = sc.retimer();
    let original = retimer.original().report.duration;
    let limits = |time: f64, wheel_speed: f64| Event::Limits {
        time,
        wheel_speed,
        wheel_accel: None,
    };
    let pair = vec![
        limits(0.3 * original, 3.0),
        limits(0.3 * original + 0.1, 9.0),
    ];
    let many: Vec<Event> = (0..400)
        .map(|i| {
            limits(
                0.1 * original + 0.05 * i as f64,
                if i % 2 == 0 { 3.0 } else { 9.0 },
            )
        })
        .collect();
    for events in [pair, many] {
        let run = sc
            .run(&mut retimer, &events, &EventSettings::default(), 10.0)
            .expect("a valid scenario");
        assert_eq!(run.reason, StopReason::Arrived, "{:?}", run.summary);
        assert_eq!(run.summary.min_gamma, 1.0, "{:?}", run.summary);
        assert!(run.retimes.len() >= 2);
    }
}

/// Raising the limits never slows the law, however far: the re-time's bound for a raised
/// limit is the best the sampled loop's certificate allows for any limit up to it, however
/// far past the problem's the limit is raised. The run ends no later than the original law,
/// with gamma 1.
#[test]
fn a_raised_limit_never_slows_the_law() {
    let sc = SCurve::new();
    let mut retimer = sc.retimer();
    let original = retimer.original().report.duration;
    for raised in [12.0, 100.0, 1e4, 1e6] {
        let events = [Event::Limits {
            time: 0.3 * original,
            wheel_speed: raised,
            wheel_accel: Some(4.0 * raised),
        }];
        let run = sc
            .run(&mut retimer, &events, &EventSettings::default(), raised)
            .expect("a valid scenario");
        assert_eq!(
            run.reason,
            StopReason::Arrived,
            "{raised}: {:?}",
            run.summary
        );
        assert_eq!(run.summary.min_gamma, 1.0, "{raised}: {:?}", run.summary);
        assert!(
            run.summary.duration <= original + 2e-3,
            "{raised}: {} against {original}",
            run.summary.duration
        );
    }
}

/// What one events file may cost is bounded: pushes that carry the robot farther from the
/// path than the path is long end the run by name (each splice integrates back from where
/// the robot is, so ten thousand of them would integrate ever farther), while many small
/// pushes are followed.
#[test]
fn pushes_far_from_the_path_are_refused_by_name() {
    let sc = SCurve::new();
    let mut retimer = sc.retimer();
    let push = |i: usize, dx: f64, dy: f64| Event::Push {
        time: 1.0 + 0.01 * i as f64,
        dx,
        dy,
        robot: 0,
    };
    let far: Vec<Event> = (0..10_000).map(|i| push(i, 10.0, 0.0)).collect();
    let small: Vec<Event> = (0..200)
        .map(|i| push(i, 0.0, if i % 2 == 0 { 0.005 } else { -0.005 }))
        .collect();
    for (events, refused) in [(far, true), (small, false)] {
        let run = sc.run(&mut retimer, &events, &EventSettings::default(), 10.0);
        match run {
            Err(e) if refused => {
                assert_eq!(e.field(), Some("events"), "{e}");
                // The first push carries the robot 10 m off a 3.4 m path: it is named.
                assert!(matches!(e, Error::PushTooFar { event: 0, .. }), "{e}");
            }
            Ok(run) if !refused => assert_eq!(run.reason, StopReason::Arrived),
            other => panic!("{refused}: {other:?}"),
        }
    }
}

#[test]
fn bad_events_name_their_field() {
    let field = |events: &[Event]| validate_events(events).err().and_then(|e| e.field());
    let limits = |time, wheel_speed| Event::Limits {
        time,
        wheel_speed,
        wheel_accel: None,
    };
    assert_eq!(field(&[limits(f64::NAN, 5.0)]), Some("events.time"));
    assert_eq!(field(&[limits(-1.0, 5.0)]), Some("events.time"));
    // Any order: a scenario takes them by time.
    assert!(validate_events(&[limits(2.0, 5.0), limits(1.0, 5.0)]).is_ok());
    assert_eq!(field(&[limits(1.0, 0.0)]), Some("events.wheel_speed"));
    let zone = Event::Zone {
        time: 1.0,
        from: 2.0,
        to: 1.0,
        speed: 0.1,
    };
    assert_eq!(field(&[zone]), Some("events.to"));
    let stop = Event::Stop {
        time: 1.0,
        at: None,
        wait: Some(-1.0),
    };
    assert_eq!(field(&[stop]), Some("events.wait"));
    assert!(validate_events(&[limits(1.0, 5.0), limits(1.0, 6.0)]).is_ok());
    // Files: tagged by kind, unknown fields refused.
    let parsed: Vec<Event> = serde_json::from_str(
        r#"[{"kind": "limits", "time": 1, "wheel_speed": 8},
            {"kind": "stop", "time": 2, "wait": 1.5}]"#,
    )
    .expect("valid");
    assert_eq!(parsed[0], limits(1.0, 8.0));
    assert!(
        serde_json::from_str::<Vec<Event>>(r#"[{"kind": "stop", "time": 1, "when": 2}]"#).is_err()
    );
}

/// Section V's pair of robots carrying a rod, on its plan's paths.
fn section_v_pair() -> diffdrive_refine::front::paper::SectionVPair {
    use diffdrive_refine::front::paper::{section_v_plan, SectionVPair};
    let plan = section_v_plan().expect("circles meet");
    SectionVPair::new(&plan, SteeringSettings::default()).expect("reaches")
}

/// The time-optimal re-timer of the pair's `members` at wheel-speed limit `um` (Am = 40),
/// with Section V's shared settings.
fn pair_retimer<'m, 'g>(
    members: &'m [diffdrive_refine::refine::SharedMember<'g>],
    pair: &diffdrive_refine::front::paper::SectionVPair,
    um: f64,
) -> SharedRetimer<'m, 'g> {
    use diffdrive_refine::front::paper::SectionVPair;
    let limits = Limits::new(um).with_accel(40.0);
    let settings = SectionVPair::shared_settings();
    SharedRetimer::new(members, pair.plan.total_angle(), limits, settings).expect("valid")
}

/// The pair through `events` on `retimer`'s original laws, each record to `sink`.
fn pair_run<S: FnMut(usize, &diffdrive_refine::sim::Record)>(
    retimer: &mut SharedRetimer<'_, '_>,
    pair: &diffdrive_refine::front::paper::SectionVPair,
    events: &[Event],
    settings: &EventSettings,
    sink: S,
) -> diffdrive_refine::Result<diffdrive_refine::sim::FleetEventRun> {
    let mut followers = pair_followers(retimer, pair);
    simulate_fleet_events(
        retimer,
        &mut followers,
        &pair.starts,
        events,
        settings,
        sink,
    )
}

/// The pair's followers on `retimer`'s original member laws.
fn pair_followers(
    retimer: &SharedRetimer<'_, '_>,
    pair: &diffdrive_refine::front::paper::SectionVPair,
) -> Vec<PathFollower> {
    let (robot, steering) = (Robot::table_i(), SteeringSettings::default());
    let um = retimer.limits().wheel_speed;
    pair.paths
        .iter()
        .zip(&retimer.original().members)
        .map(|(path, m)| {
            let law = SpeedLaw::new(m.clone(), SpeedSource::Travel);
            PathFollower::new(robot, path.clone(), steering, law, Some(um)).expect("valid")
        })
        .collect()
}

/// Runs Section V's pair on `retimer`'s member laws through `events`: the run, which
/// arrives, and the rod's largest length error.
fn run_pair(
    retimer: &mut SharedRetimer<'_, '_>,
    pair: &diffdrive_refine::front::paper::SectionVPair,
    events: &[Event],
    settings: &EventSettings,
) -> (diffdrive_refine::sim::FleetEventRun, f64) {
    let (run, rods) = run_pair_rods(retimer, pair, events, settings);
    (run, rods.iter().map(|r| r.1).fold(0.0, f64::max))
}

/// [`run_pair`] with the rod's length error at every tick (time, error).
fn run_pair_rods(
    retimer: &mut SharedRetimer<'_, '_>,
    pair: &diffdrive_refine::front::paper::SectionVPair,
    events: &[Event],
    settings: &EventSettings,
) -> (diffdrive_refine::sim::FleetEventRun, Vec<(f64, f64)>) {
    let mut poses = [vec![], vec![]];
    let run = pair_run(retimer, pair, events, settings, |i, r| {
        poses[i].push((r.t, r.pose.position()))
    })
    .expect("valid");
    assert_eq!(
        run.reason,
        StopReason::Arrived,
        "{:?} {:?}",
        run.summaries,
        run.retimes
    );
    let rods = poses[0]
        .iter()
        .zip(&poses[1])
        .map(|(a, b)| (a.0, ((a.1 - b.1).norm() - 1.0).abs()))
        .collect();
    (run, rods)
}

/// Section V's pair at Um = 10, Am = 40, robot 1 pushed 3 cm off its path at a node of the
/// common law: the spliced robot's law is the closed loop integrated from the pushed pose
/// (its travelled distance at each node, against a loop integrated here from that pose on
/// the whole path, with the fade of its lead written out), and the other robot's is
/// unchanged. Then in closed loop, pushed at the time of that node: both robots keep their
/// wheel limits (gamma acts, a little, only while the pushed robot brakes back within
/// them), arrive, and the rod is back within 0.2 mm of its unpushed error once the pushed
/// robot has rejoined; a push on a robot the fleet does not have is refused by name, and
/// one behind a path's start as one the common parameter cannot follow.
#[test]
fn a_pushed_robot_of_a_carrying_pair_is_spliced_and_both_are_retimed() {
    let pair = section_v_pair();
    let plan = pair.plan;
    let members = pair.members();
    let mut retimer = pair_retimer(&members, &pair, 10.0);
    let law = retimer.original().parameter.clone();
    let unpushed = retimer.original().members.clone();
    let k = 400;
    let (p, v) = (law.nodes()[k], law.node_speeds()[k]);
    let travel = unpushed[1].nodes()[k];
    let on = retimer.sample(1, p).expect("moves");
    let pose = Pose::new(on.point.x, on.point.y + 0.03, on.heading).expect("finite");
    let done = retimer
        .splice(1, &pair.paths[1], (p, travel), pose)
        .expect("splices");
    let rejoin = done.rejoin.expect("rejoins before the end");
    assert!(rejoin > p && done.nodes > 0, "{done:?}");
    let (r_nodes, r_times) = {
        let r = retimer
            .retime(RetimeState::new(p, v), &Changes::default())
            .expect("feasible");
        assert_ne!(r.solver.status, SolveStatus::AlmostSolved);
        (r.nodes.to_vec(), r.times.to_vec())
    };
    let laws = retimer.member_laws().expect("re-timed");
    // The loop from the pushed pose, and the fade of the lead its projection starts with.
    let path = &pair.paths[1];
    let piece = ClosedLoopGeometry::new(
        Robot::table_i(),
        path.clone(),
        pose,
        SteeringSettings::default(),
    )
    .expect("reaches");
    let here = path.project(pose.position(), Some(on.s)).s;
    let s_at = |q: f64| plan.arc_length_at_angle(1, q).0;
    let lead = here - s_at(p);
    let fade = |q: f64| {
        let t = ((q - p) / (rejoin - p)).clamp(0.0, 1.0);
        1.0 - t * t * (3.0 - 2.0 * t)
    };
    let nodes = laws[1].nodes();
    let mut checked = 0;
    for (i, &q) in r_nodes.iter().enumerate() {
        let s = s_at(q) + lead * fade(q);
        let Some((x, _)) = piece.travel_at(s) else {
            continue;
        };
        let err = (nodes[i] - travel - x).abs();
        assert!(
            err < 1e-4,
            "node {i} at p = {q}: {} against {}",
            nodes[i] - travel,
            x
        );
        checked += 1;
    }
    assert!(
        checked > r_nodes.len() / 2,
        "{checked} of {}",
        r_nodes.len()
    );
    // The other robot's distances are those of its own closed loop at the same parameters.
    let own = &pair.geometries[0];
    for (i, &q) in r_nodes.iter().enumerate().skip(1) {
        let (x, _) = own
            .travel_at(plan.arc_length_at_angle(0, q).0)
            .expect("moves");
        assert!(
            (laws[0].nodes()[i] - x).abs() < 1e-9,
            "{} against {x}",
            laws[0].nodes()[i]
        );
    }
    // How long after the push the re-timed law reaches the rejoin.
    let j = r_nodes.partition_point(|&q| q < rejoin);
    let to_rejoin = r_times[j] - r_times[0];
    // In closed loop, pushed when the common law is at node k.
    let mut retimer = pair_retimer(&members, &pair, 10.0);
    let (_, quiet) = run_pair_rods(&mut retimer, &pair, &[], &EventSettings::default());
    let when = law.node_times()[k];
    let push = [Event::Push {
        time: when,
        dx: 0.0,
        dy: 0.03,
        robot: 1,
    }];
    let (run, rods) = run_pair_rods(&mut retimer, &pair, &push, &EventSettings::default());
    assert!(
        run.retimes.iter().any(|r| r.spliced.is_some()),
        "{:?}",
        run.retimes
    );
    // Pushed onto a loop whose wheels turn faster than the speed allows, the common law
    // brakes as hard as it may and gamma acts until the robot is back within the limits;
    // otherwise the law keeps them and gamma stays 1.
    let overspeed = run.retimes.iter().any(|r| r.overspeed.is_some());
    for s in &run.summaries {
        assert!(overspeed || s.min_gamma == 1.0, "{s:?} {:?}", run.retimes);
        assert!(s.min_gamma > 0.99, "{s:?}");
        assert!(s.max_wheel_speed <= 10.0 * (1.0 + 1e-9), "{s:?}");
    }
    // Once the pushed robot is back in its place, the rod is as long as without the push,
    // to a millimetre.
    let quiet_max = quiet.iter().map(|r| r.1).fold(0.0, f64::max);
    let back = when + to_rejoin + 0.1;
    let late: Vec<f64> = rods.iter().filter(|r| r.0 > back).map(|r| r.1).collect();
    assert!(late.len() > 1000, "{} ticks after {back} s", late.len());
    let late_max = late.iter().copied().fold(0.0, f64::max);
    let pushed_max = rods.iter().map(|r| r.1).fold(0.0, f64::max);
    println!("rod: quiet {quiet_max:.2e}, pushed {pushed_max:.2e}, after {back:.3} s {late_max:.2e}; rejoin {to_rejoin:.3} s after the push");
    assert!(
        late_max < quiet_max + 2e-4,
        "rod {late_max} against {quiet_max}"
    );
    // A push names one of the robots.
    let beyond = [Event::Push {
        time: when,
        dx: 0.0,
        dy: 0.03,
        robot: 2,
    }];
    let refused = pair_run(
        &mut retimer,
        &pair,
        &beyond,
        &EventSettings::default(),
        |_, _| {},
    );
    assert!(
        matches!(
            refused,
            Err(diffdrive_refine::Error::OutOfRange {
                field: "events.robot",
                ..
            })
        ),
        "{refused:?}"
    );
    // Pushed back behind its path's start, a robot's projection stands there while it moves:
    // no law of the common parameter expresses that, and the splice says so (instead of a
    // law whose start the robot would creep towards).
    let f = pair.paths[0].frame(0.0);
    let behind = Pose::new(
        pair.starts[0].x - 0.02 * f.tangent().x,
        pair.starts[0].y - 0.02 * f.tangent().y,
        pair.starts[0].heading,
    )
    .expect("finite");
    let refused = retimer.splice(0, &pair.paths[0], (0.0, 0.0), behind);
    assert!(
        matches!(refused, Err(diffdrive_refine::Error::Infeasible { .. })),
        "{refused:?}"
    );
}

/// Pushed 2.4 cm beside the pole switch (a corner of its path, where the common law stops),
/// robot 0's projection runs back and jumps while it turns towards its path: no law of the
/// common parameter follows that, and the scenario ends with the error that says so rather
/// than with laws the robots cannot keep.
#[test]
fn a_push_beside_the_pole_switch_is_refused_by_name() {
    let pair = section_v_pair();
    let members = pair.members();
    let mut retimer = pair_retimer(&members, &pair, 10.0);
    let duration = retimer.original().duration;
    let (dx, dy) = (0.024 * 3.02f64.cos(), 0.024 * 3.02f64.sin());
    let push = [Event::Push {
        time: 0.2079 * duration,
        dx,
        dy,
        robot: 0,
    }];
    let run = pair_run(
        &mut retimer,
        &pair,
        &push,
        &EventSettings::default(),
        |_, _| {},
    );
    assert!(
        matches!(&run, Err(diffdrive_refine::Error::Infeasible { reason, .. }) if reason.contains("beside a corner")),
        "{run:?}"
    );
}

/// Section V's pair with the shared warp at Um = 20, Am = 40; at 10 s the limit drops to 10:
/// one re-time of the common law for both robots keeps gamma at 1 and the rod within a
/// millimetre, where the shared gamma alone scales the commands down. Undisturbed, both
/// robots arrive at their paths' ends.
#[test]
fn a_fleet_is_retimed_at_once_and_keeps_its_rod() {
    let pair = section_v_pair();
    let members = pair.members();
    let mut retimer = pair_retimer(&members, &pair, 20.0);
    // No change from a node of the common law: its remainder.
    let law = retimer.original().parameter.clone();
    let (p, v) = (law.nodes().to_vec(), law.node_speeds());
    let r = retimer
        .retime(RetimeState::new(p[700], v[700]), &Changes::default())
        .expect("feasible");
    let remainder = law.duration() - law.node_times()[700];
    assert!((r.duration() - remainder).abs() < 1e-9 * remainder);
    let drop = [Event::Limits {
        time: 10.0,
        wheel_speed: 10.0,
        wheel_accel: None,
    }];
    let mut runs = vec![];
    for retime in [true, false] {
        let settings = EventSettings {
            retime,
            ..EventSettings::default()
        };
        let (run, rod) = run_pair(&mut retimer, &pair, &drop, &settings);
        runs.push((run, rod));
    }
    let (with, rod) = &runs[0];
    assert_eq!(with.retimes.len(), 1);
    assert!(with.summaries.iter().all(|s| s.min_gamma == 1.0));
    assert!(*rod < 1e-3, "rod error {rod}");
    let (without, _) = &runs[1];
    assert!(without.summaries.iter().all(|s| s.min_gamma < 0.99));
    // Undisturbed, each robot's odometer is corrected onto its own loop, so both arrive at
    // their paths' ends (uncorrected, the sampled loop's chattering left one 10.5 mm short,
    // beyond the 1 cm of arrival).
    let (quiet, rod) = run_pair(&mut retimer, &pair, &[], &EventSettings::default());
    for s in &quiet.summaries {
        assert!(s.distance_to_end < 1e-4 && s.min_gamma == 1.0, "{s:?}");
    }
    assert!(rod < 1e-3, "rod error {rod}");
}

/// A robot placed facing along a curvy spline keeps a schedule the wheels allow at 0.6 of
/// the fastest law's mean speed; held for 2 s halfway, the minimal-warp re-timer brings it
/// back to its schedule (it arrives within 10 ms of the schedule's law), where the
/// time-optimal one runs ahead; both keep gamma at 1 and the wheel limits.
#[test]
fn a_held_robot_rejoins_its_schedule() {
    let pts = [
        [0.0, 0.0],
        [1.0, 0.5],
        [2.0, -0.2],
        [3.0, 0.4],
        [4.0, 0.0],
        [5.0, 0.3],
    ];
    let path = spline(&pts);
    let f0 = path.frame(0.0);
    let start = Pose::new(f0.point.x, f0.point.y, f0.tangent_angle).expect("finite");
    let steering = SteeringSettings::default();
    let robot = Robot::table_i();
    let geo = ClosedLoopGeometry::new(robot, path.clone(), start, steering).expect("reaches");
    let limits = Limits::new(10.0).with_accel(40.0);
    let refiner = refiner_at_a_working_period(&geo, limits, RefineSettings::default());
    let fastest = refiner.solve(Objective::TimeOptimal).expect("solves");
    let speed = 0.6 * path.length() / fastest.report.duration;
    let schedule: Arc<dyn TimingLaw> = Arc::new(
        diffdrive_refine::timing::ConstantSpeed::new(speed, path.length()).expect("valid"),
    );
    let mut arrivals = vec![];
    for goal in [Goal::Schedule(schedule.clone()), Goal::Fastest] {
        let mut retimer = Retimer::with_goal(&refiner, goal).expect("solves");
        let planned = retimer.original().report.duration;
        let events = [Event::Stop {
            time: 0.5 * planned,
            at: None,
            wait: Some(2.0),
        }];
        let mut follower = PathFollower::new(
            robot,
            path.clone(),
            steering,
            retimer.original().speed_law(),
            Some(10.0),
        )
        .expect("valid");
        let run = simulate_events(
            &mut retimer,
            &mut follower,
            start,
            &events,
            &EventSettings::default(),
            |_| {},
        )
        .expect("valid");
        assert_eq!(run.reason, StopReason::Arrived);
        assert_eq!(run.summary.min_gamma, 1.0);
        assert!(
            run.summary.max_wheel_speed <= 10.0,
            "{}",
            run.summary.max_wheel_speed
        );
        assert!(
            run.retimes
                .iter()
                .all(|r| r.status != SolveStatus::AlmostSolved),
            "{:?}",
            run.retimes
        );
        arrivals.push((planned, run.summary.duration));
    }
    let ((kept, warped), (fastest, rushed)) = (arrivals[0], arrivals[1]);
    assert!(
        (warped - kept).abs() <= 0.01,
        "arrives at {warped:.4} s for the schedule's {kept:.4} s"
    );
    assert!(
        rushed < fastest + 2.5 && rushed < warped - 1.0,
        "the fastest re-time arrives at {rushed:.3} s"
    );
}

/// Section V's pair keeping a schedule of the common parameter the wheels allow (the fastest
/// shared law at 0.6 of its rate): from the start the shared re-timer gives its original law,
/// and held for 2 s halfway the pair rejoins the schedule (arrives within 10 ms of it) with the
/// rod within a millimetre, every re-time solved.
#[test]
fn a_held_fleet_rejoins_its_schedule() {
    use diffdrive_refine::front::paper::SectionVPair;
    let pair = section_v_pair();
    let plan = pair.plan;
    let members = pair.members();
    let settings = SectionVPair::shared_settings();
    let limits = Limits::new(20.0).with_accel(40.0);
    let total = plan.total_angle();
    let fastest = SharedRetimer::new(&members, total, limits, settings).expect("valid");
    // The fastest shared law at 0.6 of its rate: a schedule the wheels allow everywhere.
    let quick = &fastest.original().parameter;
    let times: Vec<f64> = quick.node_times().iter().map(|t| t / 0.6).collect();
    let rates: Vec<f64> = quick.node_speeds().iter().map(|v| v * 0.6).collect();
    let schedule: Arc<dyn TimingLaw> = Arc::new(
        diffdrive_refine::refine::RefinedTiming::from_nodes(quick.nodes().to_vec(), &times, &rates)
            .expect("valid"),
    );
    let mut retimer = SharedRetimer::with_goal(
        &members,
        total,
        limits,
        settings,
        Goal::Schedule(schedule.clone()),
    )
    .expect("valid");
    // From the start, the original law to the solver's tolerance: the same objective (the
    // squared deviations from the schedule at the nodes) to 1e-8 of it, the same duration to
    // 1e-6 s (the stopping rule leaves the law free along the objective's flat directions).
    let law = retimer.original().parameter.clone();
    let deviations = |nodes: &[f64], times: &[f64]| -> f64 {
        nodes
            .iter()
            .zip(times)
            .map(|(&p, &t)| (t - schedule.time_at(p)).powi(2))
            .sum()
    };
    let offline = deviations(law.nodes(), law.node_times());
    let r = retimer
        .retime(RetimeState::new(0.0, 0.0), &Changes::default())
        .expect("feasible");
    let online = deviations(r.nodes, r.times);
    assert_ne!(r.solver.status, SolveStatus::AlmostSolved);
    assert!(
        (online - offline).abs() <= 1e-8 * offline,
        "objective {online} against {offline}"
    );
    assert!(
        (r.duration() - law.duration()).abs() <= 1e-6,
        "{} against {}",
        r.duration(),
        law.duration()
    );
    let planned = law.duration();
    let hold = [Event::Stop {
        time: 0.5 * planned,
        at: None,
        wait: Some(2.0),
    }];
    let (run, rod) = run_pair(&mut retimer, &pair, &hold, &EventSettings::default());
    assert!(rod < 1e-3, "rod error {rod}");
    assert!(
        run.retimes
            .iter()
            .all(|r| r.status != SolveStatus::AlmostSolved),
        "{:?}",
        run.retimes
    );
    for s in &run.summaries {
        assert!(
            (s.duration - planned).abs() <= 0.01,
            "arrives at {:.4} s for {planned:.4} s",
            s.duration
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// A push of 1.5 to 5 cm on either robot of Section V's pair (Um = 10, Am = 40) at a
    /// random time: that robot's loop is spliced and the common law re-timed for both, so
    /// both arrive within their wheel limits, gamma acts only while a robot pushed onto a
    /// loop whose wheels turn faster brakes back within them, and by the end the rod is as
    /// long as without the push (to 0.5 mm).
    #[test]
    fn a_push_on_either_robot_of_a_pair_is_spliced_for_both(
        robot in 0usize..2, when in 0.1f64..0.8, size in 0.015f64..0.05, angle in -3.2f64..3.2,
    ) {
        let pair = section_v_pair();
        let members = pair.members();
        let mut retimer = pair_retimer(&members, &pair, 10.0);
        let duration = retimer.original().duration;
        // Away from the pole switch, a corner of both paths where the common law stops:
        // pushed beside it a robot's projection jumps or runs back, which no law of the
        // common parameter follows (`a_push_beside_the_pole_switch_is_refused_by_name`).
        let law = retimer.original().parameter.clone();
        let speeds = law.node_speeds();
        let n = speeds.len() - 1;
        let switch = (1..n).find(|&i| speeds[i] == 0.0).map(|i| law.node_times()[i]);
        prop_assume!(switch.is_none_or(|t| (when * duration - t).abs() > 1.5));
        let (_, quiet) = run_pair_rods(&mut retimer, &pair, &[], &EventSettings::default());
        let push = [Event::Push {
            time: when * duration,
            dx: size * angle.cos(),
            dy: size * angle.sin(),
            robot,
        }];
        let (run, rods) = run_pair_rods(&mut retimer, &pair, &push, &EventSettings::default());
        prop_assert!(run.retimes.iter().any(|r| r.spliced.is_some()), "{:?}", run.retimes);
        let overspeed = run.retimes.iter().any(|r| r.overspeed.is_some());
        for s in &run.summaries {
            prop_assert!(overspeed || s.min_gamma == 1.0, "{:?} {:?}", s, run.retimes);
            prop_assert!(s.max_wheel_speed <= 10.0 * (1.0 + 1e-9), "{:?}", s);
        }
        let quiet_max = quiet.iter().map(|r| r.1).fold(0.0, f64::max);
        let end = rods.last().map_or(0.0, |r| r.0);
        let late = rods.iter().filter(|r| r.0 > end - 2.0).map(|r| r.1).fold(0.0, f64::max);
        prop_assert!(late < quiet_max + 5e-4, "rod {} against {}", late, quiet_max);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// A push of up to 5 cm at a random time: the loop is spliced from where the robot is
    /// and the law re-timed, so gamma stays 1 and the robot arrives; the wheel speeds stay
    /// within the limit.
    #[test]
    fn a_pushed_robot_is_spliced_and_keeps_gamma_one(
        robot in practical_robot(), pts in smooth_points(3..5), heading in -3.2f64..3.2,
        um in 5.0f64..30.0, am in 20.0f64..200.0, layer in any::<bool>(),
        when in 0.1f64..0.8, (dx, dy) in (-0.05f64..0.05, -0.05f64..0.05),
    ) {
        let case = case(robot, &pts, heading, layer);
        prop_assume!(case.is_some());
        let Some((path, start, steering, geo)) = case else { return Ok(()) };
        prop_assume!((dx * dx + dy * dy).sqrt() > 0.015);
        let limits = Limits::new(um).with_accel(am);
        let refiner = refiner_at_a_working_period(&geo, limits, RefineSettings::default());
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let original = retimer.original().report.duration;
        let peak = retimer.original().timing.max_speed().speed;
        let period = (5e-4 * robot.axle_offset() / peak).min(refiner.settings().period);
        let settings = EventSettings {
            sim: SimSettings {
                period,
                max_time: (8.0 * original + 1.0).min(1.9e7 * period),
                ..SimSettings::default()
            },
            ..EventSettings::default()
        };
        let events = [Event::Push { time: when * original, dx, dy, robot: 0 }];
        let mut f = PathFollower::new(robot, path, steering, retimer.original().speed_law(), Some(um))
            .expect("valid");
        let run = simulate_events(&mut retimer, &mut f, start, &events, &settings, |_| {})
            .expect("valid");
        prop_assert_eq!(run.reason, StopReason::Arrived, "{:?} {:?}", run.summary, run.retimes);
        prop_assert!(run.retimes.iter().any(|r| r.spliced.is_some()), "{:?}", run.retimes);
        // Pushed onto a loop whose wheels turn faster than the speed allows, the law brakes
        // as hard as it may and gamma acts until it is back within the limits; otherwise the
        // law keeps them and gamma stays 1.
        let overspeed = run.retimes.iter().any(|r| r.overspeed.is_some());
        prop_assert!(overspeed || run.summary.min_gamma == 1.0,
                     "gamma {} {:?}", run.summary.min_gamma, run.retimes);
        prop_assert!(run.summary.max_wheel_speed <= um * (1.0 + 1e-9));
    }
}
