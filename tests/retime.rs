//! Online re-timing: the re-timer against the refiner's own law and fresh solves, stops,
//! zones, limits the robot cannot meet at once, and bad input.

mod common;

use std::sync::Arc;

use common::rel;
use diffdrive_refine::prelude::*;
use diffdrive_refine::refine::{RefinedTiming, SolveStatus};
use diffdrive_refine::retime::{Goal, LimitChange, Retimed, SpeedZone};
use diffdrive_refine::timing::ConstantSpeed;
use nalgebra::Vector2;

fn spline(pts: &[[f64; 2]]) -> Arc<dyn Path> {
    Arc::new(Spline::new(pts).expect("distinct points"))
}

/// A line from a start facing across it, a spline from its steady heading, an arc from a
/// start off the path: the heading transients the pass solves windows in.
fn cases() -> Vec<ClosedLoopGeometry> {
    let line: Arc<dyn Path> =
        Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(4.0, 0.0)).expect("valid"));
    let curvy = spline(&[[0.0, 0.0], [1.0, 0.5], [2.0, -0.2], [3.0, 0.4], [4.0, 0.0]]);
    let arc: Arc<dyn Path> =
        Arc::new(CircularArc::new(Vector2::new(0.0, 0.0), 1.0, 0.0, 3.0).expect("valid"));
    let steering = SteeringSettings::default();
    let robot = Robot::table_i();
    vec![
        ClosedLoopGeometry::new(
            robot,
            line,
            Pose::new(0.0, 0.0, 1.5).expect("valid"),
            steering,
        ),
        ClosedLoopGeometry::new(
            robot,
            curvy,
            Pose::new(0.0, 0.0, 0.3).expect("valid"),
            steering,
        ),
        ClosedLoopGeometry::new(
            robot,
            arc,
            Pose::new(1.05, 0.0, 2.0).expect("valid"),
            steering,
        ),
    ]
    .into_iter()
    .map(|g| g.expect("reaches the end"))
    .collect()
}

fn limits() -> Limits {
    Limits::new(10.0).with_accel(40.0)
}

fn settings(n: usize) -> RefineSettings {
    RefineSettings {
        grid: Grid::Uniform(n),
        ..RefineSettings::default()
    }
}

/// Largest relative difference of two squared-speed sequences, against their peak.
fn gap(a: &[f64], b: &[f64]) -> f64 {
    let peak = a.iter().chain(b).fold(0.0f64, |m, &x| m.max(x));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / peak)
        .fold(0.0, f64::max)
}

#[test]
fn a_retime_with_no_change_is_the_original_remainder() {
    for geo in cases() {
        let refiner = Refiner::new(&geo, limits(), settings(400)).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("has an acceleration limit");
        let law = retimer.original().timing.clone();
        let (sigma, v) = (law.nodes().to_vec(), law.node_speeds());
        // Back and forth: a re-time leaves the grid as it found it.
        for j in [0, 1, 57, 200, 399, 58, 0, 200] {
            let state = RetimeState::new(sigma[j], v[j]);
            let r = retimer
                .retime(state, &Changes::default())
                .expect("feasible");
            let want: Vec<f64> = v[j..].iter().map(|x| x * x).collect();
            assert_eq!(r.nodes, &sigma[j..]);
            assert!(gap(r.squared_speeds, &want) < 1e-9, "node {j}");
            let remainder = law.duration() - law.node_times()[j];
            assert!(rel(r.duration(), remainder) < 1e-9, "node {j}");
        }
    }
}

#[test]
fn a_retime_between_nodes_is_the_remainder_up_to_its_first_segment() {
    for geo in cases() {
        let refiner = Refiner::new(&geo, limits(), settings(400)).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let law = retimer.original().timing.clone();
        for f in [0.013, 0.31, 0.5, 0.77, 0.3101, 0.012] {
            let travel = f * geo.travel();
            let state = RetimeState::new(travel, law.speed_at(travel));
            let r = retimer
                .retime(state, &Changes::default())
                .expect("feasible");
            // A state within rounding of a node (1e-9 of the segment or of 1 + the travel) is
            // taken at the node.
            assert!((r.nodes[0] - travel).abs() <= 1e-9 * (1.0 + geo.travel()));
            assert!(r.squared_speeds[0] == state.speed * state.speed);
            // The first segment runs from the state, with its rows at the state, the middle and
            // the next node; the original law's segment had them at its own nodes, so the two
            // differ by what the rows between nodes differ by (relative 2e-6 seen here).
            let remainder = law.duration() - law.time_at(travel);
            assert!(
                rel(r.duration(), remainder) < 1e-4,
                "{} vs {remainder}",
                r.duration()
            );
        }
    }
}

/// A robot at rest a rounding short of the node before the end (where a stop left it) leaves
/// as from the node: not crawling over the last segment from the speed a rounding-length
/// partial segment allows (found by the events proptest on a graded grid: 196 s for 4 mm).
#[test]
fn at_rest_a_rounding_short_of_a_node_is_at_the_node() {
    for geo in cases() {
        let refiner = Refiner::new(&geo, limits(), settings(400)).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let sigma = retimer.original().timing.nodes().to_vec();
        let node = sigma[sigma.len() - 2];
        let at = |travel: f64, retimer: &mut Retimer| {
            let state = RetimeState::new(travel, 0.0);
            retimer
                .retime(state, &Changes::default())
                .expect("feasible")
                .duration()
        };
        let from_node = at(node, &mut retimer);
        let short = at(node - 1e-10, &mut retimer);
        assert!(rel(short, from_node) < 1e-6, "{short} vs {from_node}");
    }
}

#[test]
fn lowered_limits_from_the_start_equal_a_fresh_solve() {
    for geo in cases() {
        for strict in [false, true] {
            let base = RefineSettings {
                strict,
                ..settings(300)
            };
            let refiner = Refiner::new(&geo, limits(), base.clone()).expect("valid");
            let mut retimer = Retimer::new(&refiner).expect("valid");
            for (um, am) in [(7.0, 40.0), (10.0, 25.0), (6.0, 18.0)] {
                let lowered = Limits::new(um).with_accel(am);
                let change = [LimitChange {
                    from: 0.0,
                    wheel_speed: um,
                    wheel_accel: Some(am),
                }];
                let changes = Changes::default().with_limits(&change);
                let state = RetimeState::new(0.0, 0.0);
                let r = retimer.retime(state, &changes).expect("feasible");
                // The re-timer keeps the rows sampled for the problem's limit: at a lowered
                // one, those of a controller with the same wheel step per period.
                let same_step = RefineSettings {
                    period: base.period * limits().wheel_speed / um,
                    ..base.clone()
                };
                let fresh = Refiner::new(&geo, lowered, same_step)
                    .expect("valid")
                    .solve(Objective::TimeOptimal)
                    .expect("feasible");
                if !strict {
                    let want: Vec<f64> = fresh.timing.node_speeds().iter().map(|v| v * v).collect();
                    assert!(gap(r.squared_speeds, &want) < 1e-9, "{um} {am}");
                    assert!(rel(r.duration(), fresh.report.duration) < 1e-9);
                }
                // With strict the re-time keeps the original's tightening and does not measure
                // the dense resampling again, where the lower limits' own solve tightens
                // elsewhere: the two differ at the level of the dense excess (up to 1.6e-4 seen).
                assert!(
                    rel(r.duration(), fresh.report.duration) < 1e-3,
                    "{strict} {um} {am}: {} vs {}",
                    r.duration(),
                    fresh.report.duration
                );
                assert!(r.limits_from.is_none() && r.stop.is_none());
            }
        }
    }
}

/// On a straight line in the steady heading the wheel path is constant, so no law stops from
/// speed v in less than v^2 |q'|_max / (2 A): the earliest stop is that far, within a segment.
#[test]
fn a_stop_is_honoured_where_it_can_be_and_is_the_earliest_where_not() {
    let line: Arc<dyn Path> =
        Arc::new(Line::new(Vector2::new(0.0, 0.0), Vector2::new(6.0, 0.0)).expect("valid"));
    let robot = Robot::table_i();
    let steering = SteeringSettings::default();
    let start = ClosedLoopGeometry::condition_start(
        &*line,
        Pose::new(0.0, 0.0, 0.0).expect("valid"),
        &steering,
    )
    .expect("a steady heading");
    let geo = ClosedLoopGeometry::new(robot, line, start, steering).expect("valid");
    let refiner = Refiner::new(&geo, limits(), settings(600)).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    let law = retimer.original().timing.clone();
    let here = 0.5 * geo.travel();
    let speed = law.speed_at(here);
    assert!(speed > 0.1);
    let rate = geo.wheel_path(&geo.sample(here)).max_rate();
    let am = 40.0 * (1.0 - limits().margin);
    let braking = speed * speed * rate / (2.0 * am);
    let segment = geo.travel() / 600.0;
    let state = RetimeState::new(here, speed);
    // Ahead of the braking distance: honoured, at the node at or before the request.
    let want = here + 3.0 * braking;
    let r = retimer
        .retime(state, &Changes::default().with_stop(want))
        .expect("feasible");
    let stop = r.stop.expect("asked");
    assert!(stop.honoured() && stop.at <= want && stop.at > want - segment * 1.000001);
    assert_eq!(*r.nodes.last().expect("nodes"), stop.at);
    assert_eq!(*r.squared_speeds.last().expect("speeds"), 0.0);
    // Within it, and at once: the earliest the wheels allow.
    for want in [here + 0.5 * braking, here, 0.0] {
        let r = retimer
            .retime(state, &Changes::default().with_stop(want))
            .expect("feasible");
        let stop = r.stop.expect("asked");
        assert!(!stop.honoured(), "{stop:?}");
        let distance = stop.at - here;
        assert!(distance >= braking * (1.0 - 1e-6), "{distance} < {braking}");
        assert!(
            distance <= braking + 2.0 * segment,
            "{distance} > {braking}"
        );
    }
}

#[test]
fn a_speed_zone_caps_the_law() {
    for geo in cases() {
        let refiner = Refiner::new(&geo, limits(), settings(400)).expect("valid");
        let mut retimer = Retimer::new(&refiner).expect("valid");
        let law = retimer.original().timing.clone();
        let (a, b) = (0.4 * geo.travel(), 0.6 * geo.travel());
        let cap = 0.5 * law.speed_at(0.5 * geo.travel());
        let zone = [SpeedZone {
            from: a,
            to: b,
            speed: cap,
        }];
        let state = RetimeState::new(0.1 * geo.travel(), law.speed_at(0.1 * geo.travel()));
        let r = retimer
            .retime(state, &Changes::default().with_zones(&zone))
            .expect("feasible");
        for k in 0..=1000 {
            let x = a + (b - a) * k as f64 / 1000.0;
            assert!(
                r.speed_at(x) <= cap * (1.0 + 1e-12),
                "{} > {cap}",
                r.speed_at(x)
            );
        }
        let remainder = law.duration() - law.time_at(state.travel);
        assert!(r.duration() > remainder);
    }
}

#[test]
fn a_limit_the_robot_cannot_meet_at_once_starts_where_it_can() {
    let geo = &cases()[1];
    let refiner = Refiner::new(geo, limits(), settings(400)).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    let law = retimer.original().timing.clone();
    let peak = law.max_speed();
    let state = RetimeState::new(peak.s, peak.speed);
    // The limit halves right here: the robot is over it and needs some way to slow down.
    let change = [LimitChange {
        from: peak.s,
        wheel_speed: 5.0,
        wheel_accel: None,
    }];
    let r = retimer
        .retime(state, &Changes::default().with_limits(&change))
        .expect("feasible");
    let moved = r.limits_from.expect("moved");
    assert_eq!(moved.requested, peak.s);
    assert!(moved.at > peak.s && !moved.honoured());
    // From there on the wheels are within the new limit (with the margin).
    let keep = 1.0 - limits().margin;
    for (k, &x) in r.nodes.iter().enumerate().filter(|(_, &x)| x > moved.at) {
        let rate = geo.wheel_path(&geo.sample(x)).max_rate();
        let u = r.squared_speeds[k].sqrt() * rate;
        assert!(u <= 5.0 * keep * (1.0 + 1e-6), "{u} at {x}");
    }
    // A node earlier the robot could not have met it.
    let earlier = r.nodes[r.nodes.iter().position(|&x| x == moved.at).expect("a node") - 1];
    let change = [LimitChange {
        from: earlier,
        ..change[0]
    }];
    let again = retimer
        .retime(state, &Changes::default().with_limits(&change))
        .expect("feasible");
    assert_eq!(again.limits_from.map(|p| p.at), Some(moved.at));
}

#[test]
fn bad_states_and_changes_name_their_field() {
    let geo = &cases()[0];
    let refiner = Refiner::new(geo, limits(), settings(100)).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    let ok = RetimeState::new(1.0, 0.2);
    let field = |r: Result<Retimed<'_>>| r.err().and_then(|e| e.field());
    let bad = |travel, speed| RetimeState::new(travel, speed);
    let none = Changes::default();
    assert_eq!(
        field(retimer.retime(bad(f64::NAN, 0.0), &none)),
        Some("state.travel")
    );
    assert_eq!(
        field(retimer.retime(bad(-1.0, 0.0), &none)),
        Some("state.travel")
    );
    assert_eq!(
        field(retimer.retime(bad(1e9, 0.0), &none)),
        Some("state.travel")
    );
    assert_eq!(
        field(retimer.retime(bad(1.0, -0.1), &none)),
        Some("state.speed")
    );
    // Faster than anything that can slow down before the end: not an error, a law that
    // brakes as hard as it can, said so.
    let r = retimer
        .retime(bad(geo.travel() - 0.01, 50.0), &none)
        .expect("brakes");
    let over = r.overspeed.expect("over the limits");
    assert_eq!(over.requested, geo.travel() - 0.01);
    assert_eq!(*r.squared_speeds.last().expect("nodes"), 0.0);
    let limit = |from, wheel_speed| LimitChange {
        from,
        wheel_speed,
        wheel_accel: None,
    };
    let unsorted = [limit(2.0, 8.0), limit(1.5, 9.0)];
    let c = none.with_limits(&unsorted);
    assert_eq!(field(retimer.retime(ok, &c)), Some("changes.limits.from"));
    let zero = [limit(2.0, 0.0)];
    let c = none.with_limits(&zero);
    assert_eq!(
        field(retimer.retime(ok, &c)),
        Some("changes.limits.wheel_speed")
    );
    let backwards = [SpeedZone {
        from: 2.0,
        to: 1.0,
        speed: 0.2,
    }];
    let c = none.with_zones(&backwards);
    assert_eq!(field(retimer.retime(ok, &c)), Some("changes.zones.to"));
    let c = none.with_stop(f64::INFINITY);
    assert_eq!(field(retimer.retime(ok, &c)), Some("changes.stop"));
    // No acceleration limit: nothing to re-time, said so.
    let speed_only = Refiner::new(geo, Limits::new(10.0), settings(100)).expect("valid");
    assert_eq!(
        Retimer::new(&speed_only).err().and_then(|e| e.field()),
        Some("limits.wheel_accel")
    );
}

/// A splice after a push is the closed loop from the pushed pose: against a loop integrated
/// from that pose over the whole path, the same point, heading and path arc length at the
/// same distance travelled from the push, on the piece and after it rejoins the stored loop.
#[test]
fn a_splice_is_the_loop_from_the_pushed_pose() {
    use diffdrive_refine::front::paper::{section_v_plan, SectionVPair};
    let plan = section_v_plan().expect("circles meet");
    let steering = SteeringSettings::default();
    let pair = SectionVPair::new(&plan, steering).expect("reaches");
    let (geo, path) = (&pair.geometries[0], pair.paths[0].clone());
    let refiner = Refiner::new(geo, limits(), settings(1000)).expect("valid");
    let mut retimer = Retimer::new(&refiner).expect("valid");
    for (f, push) in [
        (0.3, [0.0, 0.05]),
        (0.55, [-0.03, 0.02]),
        (0.8, [0.04, -0.04]),
    ] {
        let here = f * retimer.travel();
        let at = retimer.sample(here);
        let pushed =
            Pose::new(at.point.x + push[0], at.point.y + push[1], at.heading).expect("valid");
        let splice = retimer.splice(&path, here, pushed).expect("integrates");
        let rejoin = splice.rejoin.expect("rejoins before the end");
        assert!(rejoin > here && splice.nodes > 0, "{splice:?}");
        let fresh =
            ClosedLoopGeometry::new(*geo.robot(), path.clone(), pushed, steering).expect("ok");
        assert!((retimer.travel() - (here + fresh.travel())).abs() < 1e-6);
        for k in 0..=200 {
            let x = (rejoin - here) * 1.5 * k as f64 / 200.0;
            if here + x > retimer.travel() {
                break;
            }
            let (a, b) = (retimer.sample(here + x), fresh.sample(x));
            assert!((a.point - b.point).norm() < 1e-5, "{f} {x}: {a:?} vs {b:?}");
            assert!((a.heading - b.heading).abs() < 1e-5, "{f} {x}");
            assert!((a.s - b.s).abs() < 1e-5, "{f} {x}");
        }
        // The re-time after it runs on the spliced loop to its new end.
        let state = RetimeState::new(here, 0.1);
        let r = retimer
            .retime(state, &Changes::default())
            .expect("feasible");
        assert!((r.nodes[r.nodes.len() - 1] - retimer.travel()).abs() < 1e-12);
    }
}

/// A schedule seen from a later start: `law`'s time at path arc length `from + s`, less `now`
/// (the offline problem of the rest of the path, for a robot at `from` at time `now`).
#[derive(Debug)]
struct Later {
    law: Arc<dyn TimingLaw>,
    from: f64,
    now: f64,
}

impl TimingLaw for Later {
    fn duration(&self) -> f64 {
        self.law.duration() - self.now
    }
    fn arc_length(&self, t: f64) -> f64 {
        self.law.arc_length(t + self.now) - self.from
    }
    fn speed(&self, t: f64) -> f64 {
        self.law.speed(t + self.now)
    }
    fn time_at(&self, s: f64) -> f64 {
        self.law.time_at(s + self.from) - self.now
    }
    fn max_speed(&self) -> diffdrive_refine::timing::SpeedPeak {
        self.law.max_speed()
    }
}

/// The squared node speeds of a law.
fn squared(law: &RefinedTiming) -> Vec<f64> {
    law.node_speeds().iter().map(|v| v * v).collect()
}

/// A schedule the limits allow everywhere: the time-optimal law of `refiner` at `factor` of
/// its speed (the rows are homogeneous in the squared speeds with the ends at rest), by the
/// path arc length of its nodes (as a schedule is read).
fn slowed_fastest(refiner: &Refiner<'_>, factor: f64) -> Arc<dyn TimingLaw> {
    let fastest = refiner.solve(Objective::TimeOptimal).expect("solves");
    let law = &fastest.timing;
    let at: Vec<_> = law
        .nodes()
        .iter()
        .map(|&x| refiner.geometry().sample(x))
        .collect();
    let s: Vec<f64> = at.iter().map(|smp| smp.s).collect();
    let times: Vec<f64> = law.node_times().iter().map(|t| t / factor).collect();
    let speeds: Vec<f64> = law
        .node_speeds()
        .iter()
        .zip(&at)
        .map(|(v, smp)| v * factor * smp.s_rate)
        .collect();
    Arc::new(RefinedTiming::from_nodes(s, &times, &speeds).expect("valid"))
}

#[test]
fn a_schedule_retimer_from_the_start_gives_the_offline_minimal_warp() {
    // On each case (heading transients), a schedule faster than the wheels allow in places.
    for geo in cases() {
        let refiner = Refiner::new(&geo, limits(), settings(400)).expect("valid");
        let schedule: Arc<dyn TimingLaw> =
            Arc::new(ConstantSpeed::new(0.45, geo.sample(geo.travel()).s).expect("valid"));
        let mut retimer =
            Retimer::with_goal(&refiner, Goal::Schedule(schedule.clone())).expect("solves");
        let offline = refiner
            .solve(Objective::MinimalWarp(schedule.as_ref()))
            .expect("solves");
        let original = squared(&retimer.original().timing);
        assert_eq!(original, squared(&offline.timing));
        let law = retimer
            .retime(RetimeState::new(0.0, 0.0), &Changes::default())
            .expect("re-times");
        assert_eq!(law.solver.status, SolveStatus::Solved);
        let g = gap(law.squared_speeds, &original);
        assert!(
            g <= 1e-9,
            "from the start the re-time is off the offline warp by {g:.2e}"
        );
    }
}

#[test]
fn after_a_two_second_hold_the_warp_meets_the_schedule_again_as_offline() {
    // A 6 m line from its steady heading (the loop is the path, so the rest of the path is
    // the same problem offline), a schedule the limits allow at 0.6 of the fastest speed.
    let end = 6.0;
    let line = |from: f64| -> Arc<dyn Path> {
        Arc::new(Line::new(Vector2::new(from, 0.0), Vector2::new(end, 0.0)).expect("valid"))
    };
    let steering = SteeringSettings::default();
    let robot = Robot::table_i();
    let on = |path: &Arc<dyn Path>, x: f64| {
        let heading =
            ClosedLoopGeometry::steady_heading(path.as_ref(), Vector2::new(x, 0.0), &steering);
        Pose::new(x, 0.0, heading).expect("valid")
    };
    let path = line(0.0);
    let geo =
        ClosedLoopGeometry::new(robot, path.clone(), on(&path, 0.0), steering).expect("valid");
    let refiner = Refiner::new(&geo, limits(), settings(600)).expect("valid");
    let schedule = slowed_fastest(&refiner, 0.6);
    let mut retimer =
        Retimer::with_goal(&refiner, Goal::Schedule(schedule.clone())).expect("solves");
    // The schedule comes back unchanged offline.
    let kept = retimer.original().timing.node_times().to_vec();
    let wanted: Vec<f64> = refiner
        .nodes()
        .iter()
        .map(|&x| schedule.time_at(geo.sample(x).s))
        .collect();
    let off = kept
        .iter()
        .zip(&wanted)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        off <= 1e-9 * schedule.duration(),
        "a feasible schedule moved by {off:.2e} s"
    );
    // Held at rest at the middle node for 2 s.
    let k = 300;
    let here = refiner.nodes()[k];
    let s_here = geo.sample(here).s;
    let now = schedule.time_at(s_here) + 2.0;
    let state = RetimeState::new(here, 0.0).at_time(now);
    let law = retimer
        .retime(state, &Changes::default())
        .expect("re-times");
    assert_eq!(law.solver.status, SolveStatus::Solved);
    let (nodes, speeds, times) = (
        law.nodes.to_vec(),
        law.squared_speeds.to_vec(),
        law.times.to_vec(),
    );
    // It catches up, then keeps to the schedule before the end (within 0.1 ms: the least
    // squares trade the last microseconds of the tail against the nodes where it meets it).
    let behind: Vec<f64> = nodes
        .iter()
        .zip(&times)
        .map(|(&x, &t)| now + t - schedule.time_at(geo.sample(x).s))
        .collect();
    assert!((behind[0] - 2.0).abs() <= 1e-12);
    let met = behind
        .iter()
        .position(|d| d.abs() <= 1e-4)
        .expect("meets the schedule again");
    assert!(
        nodes[met] < end - 1.0,
        "meets the schedule only at {:.3} m",
        nodes[met]
    );
    let after = behind[met..].iter().fold(0.0f64, |m, d| m.max(d.abs()));
    assert!(after <= 1e-4, "after meeting it strays by {after:.2e} s");
    // The same law as the offline minimal warp of the rest of the path from that state.
    let rest = line(s_here);
    let sub =
        ClosedLoopGeometry::new(robot, rest.clone(), on(&rest, s_here), steering).expect("valid");
    let offline = Refiner::new(&sub, limits(), settings(600 - k)).expect("valid");
    let later = Later {
        law: schedule,
        from: s_here,
        now,
    };
    let refined = offline
        .solve(Objective::MinimalWarp(&later))
        .expect("solves");
    assert_eq!(refined.report.solver.status, SolveStatus::Solved);
    let g = gap(&speeds, &squared(&refined.timing));
    assert!(
        g <= 1e-9,
        "the re-time is off the offline warp from its state by {g:.2e}"
    );
}
