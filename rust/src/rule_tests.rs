//! The road rules driven: scripted cars on a hand-made corridor commit each infraction
//! exactly when the rules say, pedestrians are seen and hit where their closed form puts
//! them, and a car's rule world is the same alone, in a crowd and after a snapshot.

use std::sync::Arc;

use crate::car::CarConfig;
use crate::geometry::Vec2;
use crate::rules::{Control, LightTiming, LimitSign, Rules, Signal, StopLine, Walker};
use crate::sensors::{Channel, SensorConfig};
use crate::shard::{Pose, Shard, Status, DT, SNAPSHOT_VALUES};
use crate::track::tests::corridor;

/// The corridor is 10 m wide: lines across it span y = -5 to 5.
fn across(x: f32) -> (Vec2, Vec2) {
    (Vec2::new(x, -5.0), Vec2::new(x, 5.0))
}

fn light(x: f32, green: f64, yellow: f64, red: f64) -> StopLine {
    let (a, b) = across(x);
    StopLine {
        a,
        b,
        control: Control::Light(LightTiming {
            green,
            yellow,
            red,
            offset: 0.0,
        }),
    }
}

fn stop_sign(x: f32) -> StopLine {
    let (a, b) = across(x);
    StopLine {
        a,
        b,
        control: Control::StopSign,
    }
}

fn limit(x: f32, limit: f32) -> LimitSign {
    let (a, b) = across(x);
    LimitSign { a, b, limit }
}

/// A pedestrian standing at `at` for ever (a walk whose waits never end in a run).
fn standing(at: Vec2, radius: f32) -> Walker {
    Walker {
        from: at,
        to: at + Vec2::new(0.0, 1.0),
        speed: 1.0,
        wait: 1e9,
        offset: 0.0,
        radius,
    }
}

fn ruled(rules: Rules, sensors: SensorConfig, starts: &[Pose], steps: u32) -> Shard {
    let track = corridor(200.0).with_rules(rules).unwrap();
    Shard::new(
        Arc::new(track),
        CarConfig::default(),
        sensors,
        starts,
        &vec![steps; starts.len()],
    )
}

fn east(x: f32) -> Pose {
    Pose {
        x,
        y: 0.0,
        heading: 0.0,
    }
}

/// Drives every car with `(throttle, steer)` from `script(step)` until all have stopped
/// or `steps` steps have passed.
fn drive(shard: &mut Shard, steps: usize, script: impl Fn(usize) -> (f32, f32)) {
    for k in 0..steps {
        let (throttle, steer) = script(k);
        let actions: Vec<f32> = (0..shard.len()).flat_map(|_| [throttle, steer]).collect();
        shard.step(&actions);
    }
}

const HALF_LENGTH: f32 = 2.2;

#[test]
fn running_a_red_light_is_one_infraction_and_yellow_none() {
    let red = Rules::new(vec![], vec![light(60.0, 0.0, 0.0, 10.0)], vec![], 0.0).unwrap();
    let mut f = ruled(red, SensorConfig::default(), &[east(5.0)], 50 * 20);
    drive(&mut f, 50 * 20, |_| (1.0, 0.0));
    let m = f.measurement(0);
    assert_eq!(f.status(0), Status::Finished);
    assert_eq!(m.infractions.red_lights, 1, "{m:?}");

    let yellow = Rules::new(vec![], vec![light(60.0, 0.0, 10.0, 0.0)], vec![], 0.0).unwrap();
    let mut f = ruled(yellow, SensorConfig::default(), &[east(5.0)], 50 * 20);
    drive(&mut f, 50 * 20, |_| (1.0, 0.0));
    assert_eq!(f.measurement(0).infractions.red_lights, 0);
}

#[test]
fn a_light_counts_by_its_colour_when_the_front_crosses() {
    // Green for the first 3 s, then red: a car at full throttle from x = 5 crosses x = 20
    // within 3 s (green), one crossing x = 150 later (red) runs it.
    let cycle = |x: f32| Rules::new(vec![], vec![light(x, 3.0, 0.0, 100.0)], vec![], 0.0);
    for (x, runs) in [(20.0, 0), (150.0, 1)] {
        let mut f = ruled(
            cycle(x).unwrap(),
            SensorConfig::default(),
            &[east(5.0)],
            50 * 30,
        );
        drive(&mut f, 50 * 30, |_| (1.0, 0.0));
        assert_eq!(f.measurement(0).infractions.red_lights, runs, "line at {x}");
    }
}

/// A car at rest whose front is `gap` metres before a stop sign, waiting 20 steps, then
/// driving on at full throttle: the infractions it commits.
fn stop_then_go(gap: f32) -> u32 {
    let line = 100.0;
    let start = east(line - gap - HALF_LENGTH);
    let rules = Rules::new(vec![], vec![stop_sign(line)], vec![], 0.0).unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[start], 50 * 20);
    drive(&mut f, 50 * 20, |k| (if k < 20 { 0.0 } else { 1.0 }, 0.0));
    assert!(f.pose(0).x > line, "the car must pass the line");
    f.measurement(0).infractions.stop_signs
}

#[test]
fn a_stop_within_4_m_of_the_line_counts_and_one_further_does_not() {
    assert_eq!(stop_then_go(3.9), 0);
    assert_eq!(stop_then_go(4.1), 1);
    // Never stopping at all runs it too.
    let rules = Rules::new(vec![], vec![stop_sign(100.0)], vec![], 0.0).unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[east(5.0)], 50 * 20);
    drive(&mut f, 50 * 20, |_| (1.0, 0.0));
    assert_eq!(f.measurement(0).infractions.stop_signs, 1);
}

#[test]
fn speeding_time_distance_and_excess_are_those_of_the_steps_over_the_limit() {
    let (zone, tolerance) = (12.0f32, 0.5f32);
    let sign = 30.0f32;
    let rules = Rules::new(vec![limit(sign, zone)], vec![], vec![], tolerance).unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[east(5.0)], 50 * 20);
    // The same car without rules, stepped beside it: its speed and front after each step
    // say which steps are over the limit.
    let mut twin = Shard::new(
        Arc::new(corridor(200.0)),
        CarConfig::default(),
        SensorConfig::default(),
        &[east(5.0)],
        &[50 * 20],
    );
    let (mut steps, mut distance, mut excess) = (0u32, 0.0f64, 0.0f64);
    let mut in_zone = false;
    let mut inputs = vec![0.0; 6];
    for _ in 0..50 * 20 {
        if twin.status(0) != Status::Running {
            break;
        }
        let before = twin.pose(0);
        twin.step(&[1.0, 0.0]);
        f.step(&[1.0, 0.0]);
        let after = twin.pose(0);
        twin.observe(0, &mut inputs);
        let speed = inputs[5] * CarConfig::default().top_speed;
        in_zone |= after.x + HALF_LENGTH >= sign;
        if in_zone && speed > zone + tolerance {
            steps += 1;
            distance += ((after.x - before.x) as f64).hypot((after.y - before.y) as f64);
            excess = excess.max(speed as f64 - zone as f64);
        }
    }
    let m = f.measurement(0).infractions;
    assert!(steps > 50, "the car must speed for a while: {steps} steps");
    assert!(
        m.speeding_steps.abs_diff(steps) <= 1,
        "{} vs {steps}",
        m.speeding_steps
    );
    assert!((m.speeding_distance - distance).abs() <= 25.0 * DT as f64 + 1e-6);
    assert!(
        (m.speeding_excess - excess).abs() < 0.05,
        "{} vs {excess}",
        m.speeding_excess
    );
}

#[test]
fn a_pedestrian_in_the_rays_path_reads_its_analytic_distance() {
    let radius = 0.4;
    let ahead = standing(Vec2::new(35.0, 0.0), radius);
    let rules = Rules::new(vec![], vec![], vec![ahead], 0.0).unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[east(10.0)], 100);
    let mut rays = [0.0; 5];
    f.ray_lengths(0, &mut rays);
    // Right, right-front, front, left-front, left: the front ray meets the disc 25 m
    // ahead less its radius; the others still see the walls.
    assert_eq!(rays[2], 25.0 - radius);
    let diag = 5.0 * 2f32.sqrt();
    for (got, want) in [rays[0], rays[1], rays[3], rays[4]]
        .iter()
        .zip([5.0, diag, diag, 5.0])
    {
        assert!((got - want).abs() < 1e-4, "{rays:?}");
    }
    // Without the pedestrian the front ray sees to the range.
    let empty = Rules::new(vec![], vec![], vec![], 0.0).unwrap();
    let mut f = ruled(empty, SensorConfig::default(), &[east(10.0)], 100);
    f.ray_lengths(0, &mut rays);
    assert_eq!(rays[2], 40.0);
}

#[test]
fn a_walking_pedestrian_is_seen_where_its_closed_form_puts_it() {
    // Walks from y = -4 to y = 4 across x = 40 at 1 m/s after 1 s of waiting; a car at
    // rest at x = 10 sees it with its front ray only while it is on the car's line.
    let walker = Walker {
        from: Vec2::new(40.0, -4.0),
        to: Vec2::new(40.0, 4.0),
        speed: 1.0,
        wait: 1.0,
        offset: 0.0,
        radius: 0.3,
    };
    let rules = Rules::new(vec![], vec![], vec![walker], 0.0).unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[east(10.0)], 50 * 20);
    let mut rays = [0.0; 5];
    for step in 0..50 * 12 {
        let t = step as f64 / 50.0;
        let at = walker.position(t);
        f.ray_lengths(0, &mut rays);
        let expected = crate::rules::ray_disc(Vec2::new(10.0, 0.0), Vec2::new(1.0, 0.0), at, 0.3);
        assert_eq!(rays[2], expected.map_or(40.0, |d| d.min(40.0)), "t = {t}");
        f.step(&[0.0, 0.0]);
    }
}

#[test]
fn hitting_a_pedestrian_ends_the_run_as_a_crash() {
    let rules = Rules::new(
        vec![],
        vec![],
        vec![standing(Vec2::new(60.0, 0.0), 0.3)],
        0.0,
    )
    .unwrap();
    let mut f = ruled(rules, SensorConfig::default(), &[east(5.0)], 50 * 20);
    drive(&mut f, 50 * 20, |_| (1.0, 0.0));
    let m = f.measurement(0);
    assert_eq!(f.status(0), Status::Crashed);
    assert!(m.crashed && !m.completed);
    assert_eq!(m.infractions.pedestrians_hit, 1);
    // It stopped where its front reached the disc: checkpoints at 10, 20, … 50 passed.
    assert_eq!(m.checkpoints_passed, 5);
}

#[test]
fn the_rule_channels_read_the_zone_and_the_next_stop_line() {
    let sensors = SensorConfig {
        channels: vec![Channel::SpeedLimit, Channel::StopLine],
        ..SensorConfig::default()
    };
    assert_eq!(sensors.inputs(), 6 + 1 + 6);
    let rules = Rules::new(
        vec![limit(20.0, 10.0)],
        vec![light(40.0, 0.0, 0.0, 5.0), stop_sign(120.0)],
        vec![],
        0.0,
    )
    .unwrap();
    let mut f = ruled(rules, sensors.clone(), &[east(5.0)], 50 * 30);
    let mut inputs = vec![0.0; 13];
    f.observe(0, &mut inputs);
    // No zone yet (1), the light 40 - 7.2 m ahead of the front, red.
    assert_eq!(inputs[6], 1.0);
    assert!((inputs[7] - (40.0 - 5.0 - HALF_LENGTH) / 40.0).abs() < 1e-6);
    assert_eq!(&inputs[8..], &[1.0, 0.0, 0.0, 0.0, 0.0]);
    // Past the sign and the light: a 10 m/s zone, the stop sign within range.
    while f.pose(0).x + HALF_LENGTH < 90.0 {
        f.step(&[1.0, 0.0]);
    }
    f.observe(0, &mut inputs);
    assert_eq!(inputs[6], 10.0 / 25.0);
    assert!(inputs[7] < 1.0);
    assert_eq!(&inputs[8..], &[0.0, 0.0, 0.0, 1.0, 0.0]);
    // A road without rules: no limit, no line ("none" is never green).
    let mut plain = Shard::new(
        Arc::new(corridor(200.0)),
        CarConfig::default(),
        sensors,
        &[east(5.0)],
        &[10],
    );
    plain.observe(0, &mut inputs);
    assert_eq!(&inputs[6..], &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

fn every_rule() -> Rules {
    let walker = Walker {
        from: Vec2::new(140.0, -4.5),
        to: Vec2::new(140.0, 4.5),
        speed: 1.3,
        wait: 2.0,
        offset: 0.7,
        radius: 0.3,
    };
    Rules::new(
        vec![limit(20.0, 9.0), limit(90.0, 20.0)],
        vec![light(50.0, 2.0, 1.0, 2.0), stop_sign(110.0)],
        vec![walker],
        0.5,
    )
    .unwrap()
}

#[test]
fn a_cars_rule_world_is_the_same_alone_and_in_a_crowd() {
    let script = |k: usize| (if k % 97 < 60 { 1.0 } else { -0.5 }, 0.0);
    let mut alone = ruled(every_rule(), SensorConfig::default(), &[east(5.0)], 50 * 40);
    drive(&mut alone, 50 * 40, script);
    let starts: Vec<Pose> = (0..9).map(|k| east(5.0 + k as f32 * 0.5)).collect();
    let mut crowd = ruled(every_rule(), SensorConfig::default(), &starts, 50 * 40);
    drive(&mut crowd, 50 * 40, script);
    assert!(alone.measurement(0).same_bits(&crowd.measurement(0)));
    let m = alone.measurement(0).infractions;
    assert!(m.speeding_steps > 0, "{m:?}");
}

#[test]
fn a_snapshot_keeps_the_rule_state() {
    let script = |k: usize| (if k % 53 < 40 { 1.0 } else { -1.0 }, 0.0);
    let mut original = ruled(every_rule(), SensorConfig::default(), &[east(5.0)], 50 * 40);
    drive(&mut original, 300, script);
    let mut values = vec![0.0; SNAPSHOT_VALUES];
    original.snapshot(0, &mut values);
    let mut copy = ruled(every_rule(), SensorConfig::default(), &[east(5.0)], 50 * 40);
    copy.restore(0, &values).unwrap();
    for k in 300..50 * 40 {
        let (throttle, steer) = script(k);
        original.step(&[throttle, steer]);
        copy.step(&[throttle, steer]);
    }
    assert!(original.measurement(0).same_bits(&copy.measurement(0)));
    let mut bad = values.clone();
    bad[20] = 7.0; // a sign index past the road's two signs
    assert!(copy.restore(0, &bad).is_err());
}

#[test]
fn a_stop_sign_stood_still_at_reads_cleared() {
    let sensors = SensorConfig {
        channels: vec![Channel::StopLine],
        ..SensorConfig::default()
    };
    let start = east(100.0 - 3.0 - HALF_LENGTH);
    let rules = Rules::new(vec![], vec![stop_sign(100.0)], vec![], 0.0).unwrap();
    let mut f = ruled(rules, sensors, &[start], 100);
    let mut inputs = vec![0.0; 12];
    f.observe(0, &mut inputs);
    assert_eq!(
        &inputs[7..],
        &[0.0, 0.0, 0.0, 1.0, 0.0],
        "a stop sign ahead"
    );
    f.step(&[0.0, 0.0]); // standing still 3 m before the line
    f.observe(0, &mut inputs);
    assert!((inputs[6] - 3.0 / 40.0).abs() < 1e-6);
    assert_eq!(&inputs[7..], &[0.0; 5], "cleared: it may go");
}

#[test]
fn a_crossing_reads_occupied_while_a_pedestrian_walks_on_it() {
    // Waits 2 s at y = -6, walks 12 m to y = 6 at 1.5 m/s (8 s), waits 2 s, walks back.
    let walker = Walker {
        from: Vec2::new(60.0, -6.0),
        to: Vec2::new(60.0, 6.0),
        speed: 1.5,
        wait: 2.0,
        offset: 0.0,
        radius: 0.3,
    };
    let (a, b) = across(60.0);
    let crossing = StopLine {
        a,
        b,
        control: Control::Crossing { first: 0, count: 1 },
    };
    let rules = Rules::new(vec![], vec![crossing], vec![walker], 0.0).unwrap();
    let sensors = SensorConfig {
        channels: vec![Channel::StopLine],
        ..SensorConfig::default()
    };
    let mut f = ruled(rules.clone(), sensors, &[east(30.0)], 50 * 30);
    let mut inputs = vec![0.0; 12];
    for step in 0..50 * 24 {
        let t = step as f64 / 50.0;
        let u = t % 20.0;
        let walking = (u > 2.0 && u < 10.0) || u > 12.0;
        f.observe(0, &mut inputs);
        assert_eq!(inputs[11], if walking { 1.0 } else { 0.0 }, "t = {t}");
        assert_eq!(&inputs[7..11], &[0.0; 4]);
        assert_eq!(
            rules.signal(&rules.stop_lines()[0], t) == Signal::Occupied,
            walking
        );
        f.step(&[0.0, 0.0]);
    }
    let bad = StopLine {
        control: Control::Crossing { first: 0, count: 2 },
        ..crossing
    };
    assert!(Rules::new(vec![], vec![bad], vec![walker], 0.0).is_err());
}
