//! A shard: cars driving one track, stepped together.
//!
//! Each car is a kinematic, velocity-based body ([`Bodies`]: what a rapier rigid body holds
//! for it). Per step the shard turns every running car's (throttle, steer) into velocities
//! with the car model, integrates the poses with the arithmetic of rapier's physics
//! pipeline (eight cars at a time, without the pipeline's per-step fixed cost), then scores
//! checkpoint crossings, tests the car's box against the rails for a crash and checks the
//! time limit.
//!
//! Cars never interact: their boxes belong to the car interaction group, which only meets
//! the rails, and they are tested against the track's rails by shape queries rather than
//! inserted into a broad phase (a thousand boxes parked on the start line would otherwise
//! cost a million pair tests per step). A car's arithmetic therefore never reads another
//! car's state: its result is the same alone or among thousands, whatever the sharding.
//!
//! Each car carries its near rails ([`NearRails`]): the rails within reach of its rays and
//! box, gathered again whenever it has moved [`REGATHER_DISTANCE`] from where they were
//! gathered. Its sensors and crash test read only those, and give the bits the whole rail
//! map would.
//!
//! A car whose pose has not changed, bit for bit, reads its rays and crash test again
//! without casting (`Seen`), and a parked car, asleep on a road without rules and given
//! the commands it last acted on, only counts its step ([`Shard::step`]): in a generation
//! of random genomes more than half the agent-steps are cars at rest (BENCHMARKS.md).

use std::sync::Arc;

use rapier2d::math::Rotation;
use rapier2d::parry::query::{DefaultQueryDispatcher, QueryDispatcher};
use rapier2d::parry::shape::Cuboid;
use rapier2d::prelude::*;

use crate::body::{Bodies, Integration};
use crate::car::{CarConfig, CarModel};
use crate::crash_lanes;
use crate::error::{InputError, Result};
use crate::geometry::{segments_cross, Vec2};
use crate::near_rails::{lanes_of, NearRails};
use crate::rules::{stop_line_inputs, Infractions, RuleState};
use crate::sensors::{world_direction, Channel, SensorConfig};
use crate::track::{RailMap, Reach, Track};

/// Simulator steps per second.
pub const STEPS_PER_SECOND: u32 = 50;
/// The fixed time step (s).
pub const DT: f32 = 1.0 / STEPS_PER_SECOND as f32;

/// How far a car moves before its near rails are gathered again (m): a larger margin
/// gathers less often but keeps more rails to test at every step.
pub const REGATHER_DISTANCE: f32 = 10.0;

/// Seconds in `steps` steps, exact in f64.
pub fn seconds(steps: u32) -> f64 {
    steps as f64 / STEPS_PER_SECOND as f64
}

/// Number of whole steps in `seconds`, at least one.
pub fn steps_in(seconds: f64) -> Result<u32> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(InputError::new(format!(
            "max_time must be a finite number of seconds > 0, got {seconds:?}"
        )));
    }
    let steps = (seconds * STEPS_PER_SECOND as f64).round();
    if steps > u32::MAX as f64 / 2.0 {
        return Err(InputError::new(format!(
            "max_time must be below {} s, got {seconds:?}",
            u32::MAX as f64 / 2.0 / STEPS_PER_SECOND as f64
        )));
    }
    Ok((steps as u32).max(1))
}

/// Why a car is no longer driving, or that it still is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Still on the road.
    Running,
    /// Touched a rail.
    Crashed,
    /// Crossed the finish line (the finish checkpoint, or the last one when none is set).
    Finished,
    /// Ran out of time (or of recorded outputs).
    TimedOut,
}

/// What is known of one car at the end of its run (or now, while it runs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// Sum of the scores of the checkpoints passed.
    pub checkpoint_score: f64,
    /// Number of checkpoints passed.
    pub checkpoints_passed: u32,
    /// Touched a rail.
    pub crashed: bool,
    /// Seconds driven before the crash, finish or time-out.
    pub alive_time: f64,
    /// Passed the last checkpoint.
    pub completed: bool,
    /// Seconds to the finish line; NaN when not reached.
    pub finish_time: f64,
    /// Path length driven (m).
    pub distance: f64,
    /// Straight-line distance from the start to where the car is (m).
    pub displacement: f64,
    /// distance / alive_time (m/s), 0 before the first step.
    pub average_speed: f64,
    /// Steps simulated.
    pub steps: u32,
    /// The road rules the car broke (all zero on a road without rules).
    pub infractions: Infractions,
}

/// A car's pose: position and heading (rad, counter-clockwise from +x).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// Heading (rad).
    pub heading: f32,
}

struct CarState {
    status: Status,
    start: Vec2,
    next_checkpoint: usize,
    checkpoint_score: f64,
    steps: u32,
    step_limit: u32,
    finish_step: Option<u32>,
    distance: f64,
    /// The rails within reach of the car's rays and box.
    near: NearRails,
    /// The car's progress through the road's rules.
    rules: RuleState,
    /// What the car has found out at a pose, kept while it stands there.
    seen: Seen,
    /// The bits of the (throttle, steer) the car last acted on.
    acted: [u32; 2],
    /// Whether the car's last step changed nothing but its step count ([`Shard::step`]).
    parked: bool,
}

/// What a car's rays and crash test answered at a pose, for the steps it does not move.
/// Both answers are the whole rail map's ([`SensorConfig::read`], [`touches_rail`]), so a
/// function of the pose alone: a car at rest, bit for bit the same pose (more than half the
/// agent-steps of a generation of random genomes: cars that never start or stop short),
/// reads them again without a cast.
#[derive(Clone, Debug, Default)]
struct Seen {
    /// The rays' lengths on the rails (m), read at the pose `rays_at`.
    rays: Vec<f32>,
    /// The pose bits ([`pose_bits`]) the rays were read at; `None`: not read yet.
    rays_at: Option<[u32; 4]>,
    /// The pose bits at which the crash test last found the box clear of every rail.
    clear_at: Option<[u32; 4]>,
}

/// A pose's bits: position and rotation `(x, y, cos, sin)`, so that `-0` and `+0` (or two
/// NaNs) compare as what they are.
fn pose_bits(pose: &Pose2) -> [u32; 4] {
    [
        pose.translation.x.to_bits(),
        pose.translation.y.to_bits(),
        pose.rotation.re.to_bits(),
        pose.rotation.im.to_bits(),
    ]
}

/// Cars on one track, stepped together.
pub struct Shard {
    track: Arc<Track>,
    car: CarModel,
    sensors: SensorConfig,
    /// The rays' directions in the car's frame ([`SensorConfig::directions`]).
    directions: Vec<Vec2>,
    body_shape: Cuboid,
    reach: Reach,
    cars: Vec<CarState>,
    /// The running cars, in order: a step visits only them.
    live: Vec<usize>,
    /// Scratch: every running car's position before the current step.
    positions: Vec<Vec2>,
    /// Scratch: every running car's front before the current step (on a road with rules).
    fronts: Vec<Vec2>,
    /// Scratch: the running cars that take a full step ([`Self::step`]).
    moving: Vec<usize>,
    /// Scratch: whether each of `moving` slept before the step.
    slept: Vec<bool>,
    /// The cars' bodies, indexed like the cars.
    bodies: Bodies,
    /// The integration of rapier's physics pipeline with the simulator's time step.
    integration: Integration,
}

impl Measurement {
    /// Bitwise equality, NaN included: the determinism tests compare with this.
    pub fn same_bits(&self, other: &Self) -> bool {
        let bits = |m: &Self| {
            let i = &m.infractions;
            [
                m.checkpoint_score.to_bits(),
                m.checkpoints_passed as u64,
                m.crashed as u64,
                m.alive_time.to_bits(),
                m.completed as u64,
                m.finish_time.to_bits(),
                m.distance.to_bits(),
                m.displacement.to_bits(),
                m.average_speed.to_bits(),
                m.steps as u64,
                i.red_lights as u64,
                i.stop_signs as u64,
                i.pedestrians_hit as u64,
                i.speeding_steps as u64,
                i.speeding_distance.to_bits(),
                i.speeding_excess.to_bits(),
            ]
        };
        bits(self) == bits(other)
    }
}

impl Shard {
    /// A shard of cars at the given start poses, each allowed `step_limit[i]` steps.
    /// The configurations must have been validated.
    pub fn new(
        track: Arc<Track>,
        car: CarConfig,
        sensors: SensorConfig,
        starts: &[Pose],
        step_limits: &[u32],
    ) -> Self {
        let body_shape = Cuboid::new(Vec2::new(car.length / 2.0, car.width / 2.0));
        let reach = Reach::new(sensors.range, body_shape.half_extents, REGATHER_DISTANCE);
        let params = IntegrationParameters {
            dt: DT,
            ..IntegrationParameters::default()
        };
        let mut shard = Self {
            track,
            car: CarModel::new(car),
            directions: sensors.directions(),
            sensors,
            body_shape,
            reach,
            cars: Vec::with_capacity(starts.len()),
            live: Vec::with_capacity(starts.len()),
            positions: Vec::with_capacity(starts.len()),
            fronts: Vec::new(),
            moving: Vec::with_capacity(starts.len()),
            slept: Vec::with_capacity(starts.len()),
            bodies: Bodies::new(starts.len()),
            integration: Integration::new(&params),
        };
        for (start, &limit) in starts.iter().zip(step_limits) {
            shard.cars.push(CarState {
                status: Status::Running,
                start: Vec2::ZERO,
                next_checkpoint: 0,
                checkpoint_score: 0.0,
                steps: 0,
                step_limit: limit,
                finish_step: None,
                distance: 0.0,
                near: NearRails::default(),
                rules: RuleState::default(),
                seen: Seen::default(),
                acted: [0; 2],
                parked: false,
            });
            shard.place(shard.cars.len() - 1, *start, limit);
        }
        shard
    }

    /// Puts car `i` back at `start` with a fresh record and `step_limit` steps to live.
    pub fn place(&mut self, i: usize, start: Pose, step_limit: u32) {
        let state = &mut self.cars[i];
        let body = &mut self.bodies;
        let pose = Pose2::new(Vec2::new(start.x, start.y), start.heading);
        body.set_pose(i, pose, true);
        body.set_linvel(i, Vec2::ZERO, true);
        body.set_angvel(i, 0.0, true);
        // A car allowed no step at all has run out of time before it starts.
        let status = if step_limit == 0 {
            Status::TimedOut
        } else {
            Status::Running
        };
        let position = Vec2::new(start.x, start.y);
        let mut near = std::mem::take(&mut state.near);
        self.track
            .rail_map()
            .gather(position, self.reach.radius, &mut near);
        let mut seen = std::mem::take(&mut state.seen);
        (seen.rays_at, seen.clear_at) = (None, None);
        *state = CarState {
            status,
            start: position,
            next_checkpoint: 0,
            checkpoint_score: 0.0,
            steps: 0,
            step_limit,
            finish_step: None,
            distance: 0.0,
            near,
            rules: RuleState::default(),
            seen,
            acted: [0; 2],
            parked: false,
        };
        self.list(i);
    }

    /// Number of cars.
    pub fn len(&self) -> usize {
        self.cars.len()
    }

    /// Whether the shard has no cars.
    pub fn is_empty(&self) -> bool {
        self.cars.is_empty()
    }

    /// Status of car `i`.
    pub fn status(&self, i: usize) -> Status {
        self.cars[i].status
    }

    /// Indices of the cars still running, in order.
    pub fn running(&self, out: &mut Vec<usize>) {
        out.clear();
        out.extend_from_slice(&self.live);
    }

    /// Current pose of car `i`.
    pub fn pose(&self, i: usize) -> Pose {
        let pose = self.bodies.pose(i);
        Pose {
            x: pose.translation.x,
            y: pose.translation.y,
            heading: pose.rotation.angle(),
        }
    }

    /// Number of network inputs a car's sensors produce.
    pub fn inputs(&self) -> usize {
        self.sensors.inputs()
    }

    /// Number of sensor rays of a car (the inputs before the speed).
    pub fn rays(&self) -> usize {
        self.sensors.angles.len()
    }

    /// The sensor ray lengths of car `i` in metres (range when nothing is hit): the
    /// rails and, on a road with pedestrians, the pedestrians where they are at the car's
    /// time.
    pub fn ray_lengths(&mut self, i: usize, out: &mut [f32]) {
        let state = &mut self.cars[i];
        let pose = &self.bodies.pose(i);
        let seen = &mut state.seen;
        let at = Some(pose_bits(pose));
        if seen.rays_at != at {
            seen.rays.resize(self.directions.len(), 0.0);
            self.sensors.read(
                self.track.rail_map(),
                &state.near,
                pose,
                &self.directions,
                &mut seen.rays,
            );
            seen.rays_at = at;
        }
        out.copy_from_slice(&seen.rays);
        let range = self.sensors.range;
        let Some(rules) = self
            .track
            .rules()
            .filter(|r| r.any_walker_near(pose.translation, range))
        else {
            return;
        };
        let t = seconds(state.steps);
        for (&direction, slot) in self.directions.iter().zip(out.iter_mut()) {
            let world = world_direction(pose, direction);
            *slot = rules.cast_walkers(pose.translation, world, *slot, t);
        }
    }

    /// The network inputs of car `i`, all in [0, 1]: each ray's distance over the range,
    /// the speed over the top speed, then the sensors' rule channels
    /// ([`crate::sensors::Channel`]; a road without rules has no limit and no stop line).
    pub fn observe(&mut self, i: usize, out: &mut [f32]) {
        let rays = self.sensors.angles.len();
        self.ray_lengths(i, &mut out[..rays]);
        for d in &mut out[..rays] {
            *d /= self.sensors.range;
        }
        let state = &self.cars[i];
        let speed = self.bodies.linvel(i).length();
        out[rays] = (speed / self.car.config().top_speed).min(1.0);
        let mut at = rays + 1;
        for &channel in &self.sensors.channels {
            match channel {
                Channel::SpeedLimit => {
                    out[at] = (state.rules.limit / self.car.config().top_speed).min(1.0)
                }
                Channel::StopLine => {
                    let line = self.track.rules().and_then(|rules| {
                        let front = self.front(&self.bodies.pose(i));
                        rules.next_stop_line(
                            &state.rules,
                            front,
                            seconds(state.steps),
                            self.sensors.range,
                        )
                    });
                    stop_line_inputs(line, self.sensors.range, &mut out[at..]);
                }
            }
            at += channel.inputs();
        }
    }

    /// The middle of the front edge of a car at `pose`.
    fn front(&self, pose: &Pose2) -> Vec2 {
        let heading = Vec2::new(pose.rotation.re, pose.rotation.im);
        pose.translation + heading * (self.car.config().length / 2.0)
    }

    /// Advances every running car one step; `actions` holds (throttle, steer) per car,
    /// indexed like the cars (entries of stopped cars are ignored).
    ///
    /// A parked car ([`Self::parked`]) given the bits it acted on last time only counts
    /// the step (and may time out): its full step would change nothing else. Why: on a
    /// road without rules a car parks after a step that began and ended with its body
    /// asleep, so neither its pose nor its velocities changed (the car model's velocities
    /// equalled the stored ones, or storing them would have woken the body), the crash
    /// test found it clear and the checkpoint test of its next checkpoint, from the pose
    /// to itself, failed. The next step with the same commands repeats the same
    /// arithmetic on the same state: the car model gives the same velocities, the body
    /// sleeps on, the distance grows by zero, and the same tests fail again.
    pub fn step(&mut self, actions: &[f32]) {
        let mut live = std::mem::take(&mut self.live);
        let (mut moving, mut slept) = (
            std::mem::take(&mut self.moving),
            std::mem::take(&mut self.slept),
        );
        moving.clear();
        slept.clear();
        for &i in &live {
            let acted = [actions[2 * i].to_bits(), actions[2 * i + 1].to_bits()];
            let state = &mut self.cars[i];
            if state.parked && state.acted == acted {
                state.steps += 1;
                self.end_step(i);
            } else {
                state.acted = acted;
                moving.push(i);
                slept.push(self.bodies.is_sleeping(i));
            }
        }
        for &i in &moving {
            let pose = self.bodies.pose(i);
            let (velocity, yaw_rate) = self.car.drive(
                Vec2::new(pose.rotation.re, pose.rotation.im),
                self.bodies.linvel(i),
                actions[2 * i],
                actions[2 * i + 1],
                DT,
            );
            self.bodies.set_linvel(i, velocity, true);
            self.bodies.set_angvel(i, yaw_rate, true);
        }
        let mut before = std::mem::take(&mut self.positions);
        before.clear();
        before.extend(moving.iter().map(|&i| self.bodies.translation(i)));
        let mut fronts = std::mem::take(&mut self.fronts);
        fronts.clear();
        let ruled = self.track.rules().is_some();
        if ruled {
            fronts.extend(moving.iter().map(|&i| self.front(&self.bodies.pose(i))));
        }
        self.bodies.integrate(&self.integration, &moving);
        for (k, ((&i, &slept), &from)) in moving.iter().zip(&slept).zip(&before).enumerate() {
            self.after_move(i, from, fronts.get(k).copied());
            let state = &mut self.cars[i];
            state.parked =
                !ruled && slept && self.bodies.is_sleeping(i) && state.status == Status::Running;
        }
        live.retain(|&i| self.cars[i].status == Status::Running);
        self.live = live;
        (self.moving, self.slept) = (moving, slept);
        self.positions = before;
        self.fronts = fronts;
    }

    /// Whether car `i` is parked: running, on a road without rules, after a step that
    /// changed nothing but its step count. Given the same commands again, its next step
    /// changes nothing else either ([`Self::step`]), so a driver whose commands depend
    /// only on what the car senses need not be asked again.
    pub fn parked(&self, i: usize) -> bool {
        self.cars[i].parked
    }

    /// Keeps car `i` in the list of running cars, or out of it, as its status says.
    fn list(&mut self, i: usize) {
        let running = self.cars[i].status == Status::Running;
        match self.live.binary_search(&i) {
            Ok(k) if !running => {
                self.live.remove(k);
            }
            Err(k) if running => self.live.insert(k, i),
            _ => {}
        }
    }

    /// Scores the checkpoints car `i` crossed moving from `from` (its front from
    /// `front_from`, on a road with rules), then tests for a crash, the road's rules and
    /// the time limit; a car that stops is taken out of the simulation.
    fn after_move(&mut self, i: usize, from: Vec2, front_from: Option<Vec2>) {
        let track = &self.track;
        let pose = self.bodies.pose(i);
        let to = pose.translation;
        // On a road with rules: where the front went, and the speed it ended at.
        let speed = self.bodies.linvel(i).length();
        let ruled = front_from.map(|from| (from, self.front(&pose), speed));
        let state = &mut self.cars[i];
        state.steps += 1;
        let moved = (to - from).length() as f64;
        state.distance += moved;
        state.near.follow(track.rail_map(), to, self.reach);

        let checkpoints = track.checkpoints();
        let finish = track.finish().unwrap_or(checkpoints.len() - 1);
        while let Some(cp) = checkpoints.get(state.next_checkpoint) {
            if !segments_cross(from, to, cp.a, cp.b) {
                break;
            }
            state.checkpoint_score += cp.score;
            state.next_checkpoint += 1;
            if state.next_checkpoint - 1 == finish {
                state.finish_step = Some(state.steps);
                state.status = Status::Finished;
                break;
            }
        }
        let at = Some(pose_bits(&pose));
        if state.status == Status::Running && state.seen.clear_at != at {
            if touches_rail(track.rail_map(), &state.near, pose, &self.body_shape) {
                state.status = Status::Crashed;
            } else {
                state.seen.clear_at = at;
            }
        }
        if let (Some(rules), Some((front_from, front_to, speed))) = (track.rules(), ruled) {
            let rotation = Vec2::new(pose.rotation.re, pose.rotation.im);
            let hit = rules.after_move(
                &mut state.rules,
                front_from,
                front_to,
                speed,
                moved,
                seconds(state.steps),
                to,
                rotation,
                self.body_shape.half_extents,
            );
            if hit && state.status == Status::Running {
                state.status = Status::Crashed;
            }
        }
        self.end_step(i);
    }

    /// The end of car `i`'s step: the time limit, and a car that stopped is taken out of
    /// the simulation (its velocities zeroed without waking its body).
    fn end_step(&mut self, i: usize) {
        let state = &mut self.cars[i];
        if state.status == Status::Running && state.steps >= state.step_limit {
            state.status = Status::TimedOut;
        }
        if state.status != Status::Running {
            self.bodies.set_linvel(i, Vec2::ZERO, false);
            self.bodies.set_angvel(i, 0.0, false);
        }
    }

    /// What is known of car `i` now.
    pub fn measurement(&self, i: usize) -> Measurement {
        let state = &self.cars[i];
        let alive_time = seconds(state.steps);
        let position = self.bodies.translation(i);
        Measurement {
            checkpoint_score: state.checkpoint_score,
            checkpoints_passed: state.next_checkpoint as u32,
            crashed: state.status == Status::Crashed,
            alive_time,
            completed: state.next_checkpoint == self.track.checkpoints().len(),
            finish_time: state.finish_step.map_or(f64::NAN, seconds),
            distance: state.distance,
            displacement: (position - state.start).length() as f64,
            average_speed: if state.steps == 0 {
                0.0
            } else {
                state.distance / alive_time
            },
            steps: state.steps,
            infractions: state.rules.infractions,
        }
    }
}

/// Values in a car's snapshot ([`Shard::snapshot`]).
pub const SNAPSHOT_VALUES: usize = 30;

/// The status codes of a snapshot, in [`Status`] order.
const STATUSES: [Status; 4] = [
    Status::Running,
    Status::Crashed,
    Status::Finished,
    Status::TimedOut,
];

impl Shard {
    /// Everything that decides car `i`'s future, as [`SNAPSHOT_VALUES`] f64 values that
    /// hold every f32, u32 and f64 of the state exactly: its pose `(x, y, cos, sin)`,
    /// velocities `(vx, vy, yaw rate)`, rapier's sleep state (seconds still, asleep),
    /// status code, start `(x, y)`, next checkpoint, checkpoint score, steps, step limit,
    /// finish step (-1: none), distance, the centre its near rails were gathered at, and
    /// its rule state: next sign, zone limit (infinite: none), next stop line, stood
    /// still (0 or 1), red lights, stop signs, pedestrians hit, speeding steps, speeding
    /// distance and worst excess.
    pub fn snapshot(&self, i: usize, out: &mut [f64]) {
        let state = &self.cars[i];
        let body = &self.bodies;
        let (p, v) = (body.pose(i), body.linvel(i));
        let status = STATUSES
            .iter()
            .position(|&s| s == state.status)
            .unwrap_or(0);
        let centre = state.near.centre();
        let rules = &state.rules;
        let values = [
            p.translation.x as f64,
            p.translation.y as f64,
            p.rotation.re as f64,
            p.rotation.im as f64,
            v.x as f64,
            v.y as f64,
            body.angvel(i) as f64,
            body.still(i) as f64,
            body.is_sleeping(i) as u8 as f64,
            status as f64,
            state.start.x as f64,
            state.start.y as f64,
            state.next_checkpoint as f64,
            state.checkpoint_score,
            state.steps as f64,
            state.step_limit as f64,
            state.finish_step.map_or(-1.0, |s| s as f64),
            state.distance,
            centre.x as f64,
            centre.y as f64,
            rules.next_limit as f64,
            rules.limit as f64,
            rules.next_stop as f64,
            rules.stopped as u8 as f64,
            rules.infractions.red_lights as f64,
            rules.infractions.stop_signs as f64,
            rules.infractions.pedestrians_hit as f64,
            rules.infractions.speeding_steps as f64,
            rules.infractions.speeding_distance,
            rules.infractions.speeding_excess,
        ];
        out.copy_from_slice(&values);
    }

    /// Puts car `i` in the state `values` of a [`Self::snapshot`] (of a car of a shard on
    /// the same track with the same settings); refuses values no snapshot holds.
    pub fn restore(&mut self, i: usize, values: &[f64]) -> Result<()> {
        let whole = |k: usize, top: f64| {
            let v = values[k];
            (v.fract() == 0.0 && (0.0..=top).contains(&v)).then_some(v)
        };
        let checkpoints = self.track.checkpoints().len() as f64;
        let fields = (
            whole(9, 3.0),
            whole(12, checkpoints),
            whole(14, u32::MAX as f64),
            whole(15, u32::MAX as f64),
            (values[16] == -1.0)
                .then_some(None)
                .or(whole(16, u32::MAX as f64).map(Some)),
            whole(8, 1.0),
        );
        let rules = self.track.rules();
        let signs = rules.map_or(0, |r| r.limits().len()) as f64;
        let lines = rules.map_or(0, |r| r.stop_lines().len()) as f64;
        let counts = |k: usize| whole(k, u32::MAX as f64).map(|v| v as u32);
        let rule_fields = (
            whole(20, signs),
            whole(22, lines),
            whole(23, 1.0),
            (counts(24), counts(25), counts(26), counts(27)),
            (values[21] > 0.0 && !values[21].is_nan()).then_some(values[21] as f32),
            (values[28] >= 0.0 && values[29] >= 0.0).then_some((values[28], values[29])),
        );
        let (Some(status), Some(next), Some(steps), Some(limit), Some(finish), Some(asleep)) =
            fields
        else {
            return Err(snapshot_refused(values));
        };
        let (
            Some(next_limit),
            Some(next_stop),
            Some(stopped),
            (Some(red_lights), Some(stop_signs), Some(pedestrians_hit), Some(speeding_steps)),
            Some(zone),
            Some((speeding_distance, speeding_excess)),
        ) = rule_fields
        else {
            return Err(snapshot_refused(values));
        };
        let f = |k: usize| values[k] as f32;
        let pose = Pose2::from_parts(
            Vec2::new(f(0), f(1)),
            Rotation::from_cos_sin_unchecked(f(2), f(3)),
        );
        let state = &mut self.cars[i];
        let body = &mut self.bodies;
        if asleep == 1.0 {
            body.sleep(i);
        } else {
            body.wake_up(i, true);
        }
        body.restore(i, pose, Vec2::new(f(4), f(5)), f(6), f(7));
        state.status = STATUSES[status as usize];
        state.start = Vec2::new(f(10), f(11));
        state.next_checkpoint = next as usize;
        state.checkpoint_score = values[13];
        state.steps = steps as u32;
        state.step_limit = limit as u32;
        state.finish_step = finish.map(|s| s as u32);
        state.distance = values[17];
        (state.seen.rays_at, state.seen.clear_at) = (None, None);
        state.parked = false;
        self.track
            .rail_map()
            .gather(Vec2::new(f(18), f(19)), self.reach.radius, &mut state.near);
        state.rules = RuleState {
            next_limit: next_limit as u32,
            limit: zone,
            next_stop: next_stop as u32,
            stopped: stopped == 1.0,
            infractions: Infractions {
                red_lights,
                stop_signs,
                pedestrians_hit,
                speeding_steps,
                speeding_distance,
                speeding_excess,
            },
        };
        self.list(i);
        Ok(())
    }
}

/// The refusal of values that no snapshot of this track holds.
fn snapshot_refused(values: &[f64]) -> InputError {
    InputError::new(format!(
        "a car's state must come from a snapshot of this track, got {values:?}"
    ))
}

/// Whether the car box `shape` at `pose` touches a rail: the answer of the rail map's
/// `intersect_shape` (the same leaf-box filter, then the same intersection test on the
/// same relative pose), from the rails of `near`, which must have been gathered within
/// the reach's margin of `pose`. The rails whose box meets the car's and that lie clearly
/// apart from it ([`crash_lanes::apart`]) are left out first, eight at a time: GJK gives
/// them no contact.
fn touches_rail(map: &RailMap, near: &NearRails, pose: Pose2, shape: &Cuboid) -> bool {
    let aabb = shape.compute_aabb(&pose);
    near.chunks().iter().any(|chunk| {
        let meets = chunk.overlapping(&aabb);
        if meets == 0 {
            return false;
        }
        let candidates = meets & !crash_lanes::apart(chunk, &pose, shape.half_extents);
        lanes_of(candidates).any(|l| {
            let rail = map.rail(chunk.leaves[l]);
            DefaultQueryDispatcher
                .intersection_test(&pose.inv_mul(&rail.pose), shape, &rail.segment)
                .is_ok_and(|hit| hit.intersecting)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;
    use crate::track::tests::{corridor, ring, staircase, tile_loop};

    fn shard(track: Track, starts: &[Pose], limit: u32) -> Shard {
        Shard::new(
            Arc::new(track),
            CarConfig::default(),
            SensorConfig::default(),
            starts,
            &vec![limit; starts.len()],
        )
    }

    /// Asserts that car `i` of `f` and car `j` of `g` are the same car, bit for bit: their
    /// measurements and poses.
    fn assert_same_car(f: &Shard, i: usize, g: &Shard, j: usize, what: &str) {
        assert!(f.measurement(i).same_bits(&g.measurement(j)), "{what}");
        let (a, b) = (f.pose(i), g.pose(j));
        assert_eq!(
            [a.x, a.y, a.heading].map(f32::to_bits),
            [b.x, b.y, b.heading].map(f32::to_bits),
            "{what}"
        );
    }

    fn east(x: f32) -> Pose {
        Pose {
            x,
            y: 0.0,
            heading: 0.0,
        }
    }

    fn drive(f: &mut Shard, throttle: f32, steer: f32, steps: usize) {
        let actions: Vec<f32> = (0..f.len()).flat_map(|_| [throttle, steer]).collect();
        for _ in 0..steps {
            f.step(&actions);
        }
    }

    #[test]
    fn sensors_read_the_corridor_walls() {
        let mut f = shard(corridor(100.0), &[east(50.0)], 10);
        let mut rays = [0.0; 5];
        f.ray_lengths(0, &mut rays);
        // Right, right-front, front, left-front, left: walls at y = ±5, the far end beyond
        // the 40 m range.
        let diag = 5.0 * 2f32.sqrt();
        for (got, want) in rays.iter().zip([5.0, diag, 40.0, diag, 5.0]) {
            assert!((got - want).abs() < 1e-4, "{rays:?}");
        }
    }

    #[test]
    fn checkpoints_score_in_order_and_the_end_wall_crashes() {
        let mut f = shard(corridor(100.0), &[east(5.0)], 50 * 60);
        drive(&mut f, 1.0, 0.0, 50 * 60);
        let m = f.measurement(0);
        assert_eq!(f.status(0), Status::Finished, "{m:?}");
        assert_eq!(m.checkpoints_passed, 9);
        assert_eq!(m.checkpoint_score, 9.0);
        assert!(m.completed);
        assert!(m.finish_time > 0.0 && m.finish_time == m.alive_time);
    }

    #[test]
    fn a_car_that_turns_into_the_rail_crashes() {
        let mut f = shard(corridor(100.0), &[east(5.0)], 50 * 60);
        drive(&mut f, 0.5, 1.0, 50 * 10);
        let m = f.measurement(0);
        assert_eq!(f.status(0), Status::Crashed);
        assert!(m.crashed && m.alive_time < 10.0);
        assert!(m.distance > 0.0);
    }

    #[test]
    fn a_car_at_rest_times_out() {
        let mut f = shard(corridor(100.0), &[east(50.0)], 25);
        drive(&mut f, 0.0, 0.0, 40);
        let m = f.measurement(0);
        assert_eq!(f.status(0), Status::TimedOut);
        assert_eq!(m.steps, 25);
        assert_eq!((m.distance, m.checkpoints_passed), (0.0, 0));
    }

    #[test]
    fn checkpoints_out_of_order_do_not_count() {
        // Starting past checkpoint 0 (x = 10) and driving east: the car crosses lines
        // 1..=8 but never 0, so it scores nothing.
        let mut f = shard(corridor(100.0), &[east(15.0)], 50 * 20);
        drive(&mut f, 1.0, 0.0, 50 * 20);
        let m = f.measurement(0);
        assert_eq!(m.checkpoints_passed, 0);
        assert_eq!(f.status(0), Status::Crashed);
    }

    #[test]
    fn a_car_alone_equals_the_same_car_in_a_crowd() {
        let mut alone = shard(corridor(200.0), &[east(5.0)], 800);
        let mut crowd = shard(corridor(200.0), &vec![east(5.0); 50], 800);
        let steer = |i: usize, t: usize| ((i * 7 + t) % 13) as f32 / 13.0 - 0.5;
        for t in 0..800 {
            alone.step(&[0.8, steer(3, t)]);
            let actions: Vec<f32> = (0..50).flat_map(|i| [0.8, steer(i, t)]).collect();
            crowd.step(&actions);
        }
        assert!(alone.measurement(0).same_bits(&crowd.measurement(3)));
        assert_eq!(alone.pose(0), crowd.pose(3));
    }

    #[test]
    fn rays_kept_at_rest_are_what_the_full_map_reads_and_a_new_pose_reads_afresh() {
        // Cars 0 and 1 stand (throttle 0 from rest), car 2 drives; car 0 is then put at
        // another pose by `place`, car 1 by `restore` of car 2's state: each read after the
        // move must be the full map's at the new pose, not the one kept from before.
        let mut f = shard(staircase(), &[east(5.0), east(20.0), east(40.0)], 400);
        let track = Arc::clone(&f.track);
        let full = track.rail_map().queries();
        let (mut kept, mut fresh) = ([0.0f32; 5], [0.0f32; 5]);
        let mut check = |f: &mut Shard, i: usize, what: &str| {
            f.ray_lengths(i, &mut kept);
            let pose = f.bodies.pose(i);
            f.sensors.read_full(&full, &pose, &f.directions, &mut fresh);
            assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits), "{what}");
            kept
        };
        let still = check(&mut f, 0, "car 0 at the start");
        for t in 0..120 {
            f.step(&[0.0, 0.0, 0.0, 0.0, 0.8, 0.1]);
            assert_eq!(check(&mut f, 0, "car 0 at rest"), still, "step {t}");
            check(&mut f, 1, "car 1 at rest");
            check(&mut f, 2, "car 2 driving");
        }
        assert_eq!(f.pose(0), east(5.0));
        assert!(f.bodies.is_sleeping(0));
        f.place(
            0,
            Pose {
                x: 12.0,
                y: 1.5,
                heading: 0.3,
            },
            400,
        );
        assert_ne!(check(&mut f, 0, "car 0 placed"), still);
        let mut values = [0.0; SNAPSHOT_VALUES];
        f.snapshot(2, &mut values);
        f.restore(1, &values).unwrap();
        assert_eq!(
            check(&mut f, 1, "car 1 restored"),
            check(&mut f, 2, "car 2")
        );
        assert_eq!(f.status(0), Status::Running);
    }

    #[test]
    fn a_parked_car_drives_on_like_a_car_that_takes_every_full_step() {
        // Cars 0 and 2 send throttle 0 from rest, fall asleep and park; their twins 1 and
        // 3 send -0 every other step, the same command with other bits, so they never take
        // the parked car's short step. At step 400 all four drive off (car 2 and 3 turning into a rail).
        let starts = [east(5.0), east(5.0), east(30.0), east(30.0)];
        let mut f = shard(staircase(), &starts, 900);
        let mut was_parked = false;
        for t in 0..900 {
            let (throttle, steer) = if t < 400 { (0.0, 0.3) } else { (0.8, 0.1) };
            let twin = if t < 400 && t % 2 == 0 {
                -0.0
            } else {
                throttle
            };
            let turn = if t < 400 { steer } else { 0.9 };
            f.step(&[throttle, steer, twin, steer, throttle, turn, twin, turn]);
            for (car, other) in [(0, 1), (2, 3)] {
                assert_same_car(&f, car, &f, other, &format!("car {car} step {t}"));
            }
            was_parked |= f.parked(0) && f.parked(2);
        }
        assert!(was_parked);
        assert!(!f.parked(0) && f.measurement(0).distance > 10.0);
        assert_eq!(f.status(2), Status::Crashed);
    }

    #[test]
    fn no_car_parks_on_a_road_with_rules() {
        let rules = crate::rules::Rules::new(vec![], vec![], vec![], 0.0).unwrap();
        let track = staircase().with_rules(rules).unwrap();
        let mut f = shard(track, &[east(5.0)], 400);
        for _ in 0..300 {
            f.step(&[0.0, 0.0]);
        }
        assert!(f.bodies.is_sleeping(0) && !f.parked(0));
    }

    #[test]
    fn a_restored_snapshot_drives_on_like_the_original() {
        // Cars that drive, crash, stand still long enough for rapier to put them to sleep
        // (throttle 0 from rest) and restart: a copy taken mid-run steps on bit for bit.
        let starts: Vec<Pose> = (0..12).map(|i| east(5.0 + i as f32)).collect();
        let mut original = shard(staircase(), &starts, 1500);
        let throttle = |i: usize, t: usize| if i % 4 == 0 && t < 400 { 0.0 } else { 0.7 };
        let steer = |i: usize, t: usize| ((i * 5 + t / 30) % 7) as f32 / 7.0 - 0.45;
        let actions = |t: usize| -> Vec<f32> {
            (0..12)
                .flat_map(|i| [throttle(i, t), steer(i, t)])
                .collect()
        };
        for t in 0..300 {
            original.step(&actions(t));
        }
        original.place(5, east(9.0), 1500);
        let mut copy = shard(staircase(), &[east(0.0); 12], 7);
        let mut values = [0.0; SNAPSHOT_VALUES];
        for i in 0..12 {
            original.snapshot(i, &mut values);
            copy.restore(i, &values).unwrap();
        }
        assert!((0..12).any(|i| original.bodies.is_sleeping(i)));
        for t in 300..1500 {
            original.step(&actions(t));
            copy.step(&actions(t));
            for i in 0..12 {
                assert_same_car(&original, i, &copy, i, &format!("car {i} step {t}"));
            }
        }
        assert!((0..12).any(|i| original.status(i) == Status::Crashed));
        values[9] = 7.0;
        assert!(copy.restore(0, &values).is_err());
    }

    /// What the equivalence test saw on one track.
    #[derive(Default)]
    struct Tally {
        poses: usize,
        kept: usize,
        crashes: usize,
        range_edge: usize,
    }

    /// A pose to test: position and heading, drawn by one of several rules that aim at the
    /// hard cases: next to a rail (crashes, hits at a few metres), one ray's length from a
    /// rail (hits at the edge of the range), on a tile border, anywhere around the track.
    fn test_pose(track: &Track, sensors: &SensorConfig, rng: &mut TestRng) -> (Vec2, f32) {
        let rails = track.rails();
        let r = rails[rng.index(rails.len())];
        let u = rng.unit();
        let on_rail = Vec2::new(
            (r[0] + (r[2] - r[0]) * u as f64) as f32,
            (r[1] + (r[3] - r[1]) * u as f64) as f32,
        );
        let mut heading = rng.within(-std::f32::consts::PI, std::f32::consts::PI);
        let mut position = match rng.index(4) {
            0 => {
                let r = rng.within(0.0, 4.0);
                on_rail + rng.towards(r)
            }
            1 => {
                // One ray points at the rail point from a ray's length away, give or take
                // a few rounding errors.
                let along = rng.towards(1.0);
                let k = rng.index(sensors.angles.len());
                heading = along.y.atan2(along.x) - sensors.angles[k];
                let stretch = [1.0, 1.0 - 1e-6, 1.0 + 1e-6, rng.within(0.99, 1.01)][rng.index(4)];
                on_rail - along * sensors.range * stretch
            }
            2 => {
                let (lo, hi) = bounds(track);
                let pad = Vec2::splat(sensors.range);
                Vec2::new(
                    rng.within(lo.x - pad.x, hi.x + pad.x),
                    rng.within(lo.y - pad.y, hi.y + pad.y),
                )
            }
            _ => {
                let r = rng.within(0.0, 20.0);
                on_rail + rng.towards(r)
            }
        };
        if rng.unit() < 0.25 {
            // Onto a 60 m tile border, or within a rounding error of it.
            let snap = |v: f32, rng: &mut TestRng| {
                (v / 60.0).round() * 60.0 + [0.0, 1e-4, -1e-4][rng.index(3)]
            };
            if rng.unit() < 0.5 {
                position.x = snap(position.x, rng);
            } else {
                position.y = snap(position.y, rng);
            }
        }
        if rng.unit() < 0.1 {
            // Headings that make a ray's direction exactly axis-parallel.
            heading = [0.0, -sensors.angles[rng.index(sensors.angles.len())]][rng.index(2)];
        }
        (position, heading)
    }

    /// The track's bounding box.
    fn bounds(track: &Track) -> (Vec2, Vec2) {
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for r in track.rails() {
            for (x, y) in [(r[0], r[1]), (r[2], r[3])] {
                lo = lo.min(Vec2::new(x as f32, y as f32));
                hi = hi.max(Vec2::new(x as f32, y as f32));
            }
        }
        (lo, hi)
    }

    /// Compares the near-rail rays and crash test with the whole map's at `poses` poses:
    /// each pose is tested with a rail set gathered up to the margin away (a third exactly
    /// at the margin, give or take a rounding error), and `follow` must keep that set.
    fn compare_with_full_map(
        track: &Track,
        sensors: &SensorConfig,
        poses: usize,
        rng: &mut TestRng,
    ) -> Tally {
        let map = track.rail_map();
        let full = map.queries();
        let car = CarConfig::default();
        let shape = Cuboid::new(Vec2::new(car.length / 2.0, car.width / 2.0));
        let reach = Reach::new(sensors.range, shape.half_extents, REGATHER_DISTANCE);
        let n = sensors.angles.len();
        let directions = sensors.directions();
        let (mut near_rays, mut full_rays) = (vec![0.0f32; n], vec![0.0f32; n]);
        let mut near = NearRails::default();
        let mut tally = Tally::default();
        for _ in 0..poses {
            let (position, heading) = test_pose(track, sensors, rng);
            let drift = if rng.unit() < 1.0 / 3.0 {
                reach.margin * [1.0, 1.0 - 1e-6][rng.index(2)]
            } else {
                reach.margin * rng.unit().sqrt()
            };
            let centre = position + rng.towards(drift);
            map.gather(centre, reach.radius, &mut near);
            let gathered = near.centre();
            near.follow(map, position, reach);
            tally.kept += usize::from(near.centre() == gathered);
            let pose = Pose2::new(position, heading);
            sensors.read(map, &near, &pose, &directions, &mut near_rays);
            sensors.read_full(&full, &pose, &directions, &mut full_rays);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&near_rays),
                bits(&full_rays),
                "rays at {position:?} heading {heading}"
            );
            let crashed = touches_rail(map, &near, pose, &shape);
            assert_eq!(
                crashed,
                map.touches_any(pose, &shape),
                "crash at {position:?} heading {heading}"
            );
            tally.poses += 1;
            tally.crashes += usize::from(crashed);
            tally.range_edge += full_rays
                .iter()
                .filter(|&&d| d < sensors.range && d > sensors.range - 0.01)
                .count();
        }
        tally
    }

    #[test]
    fn near_rails_give_the_full_maps_rays_and_crashes_bit_for_bit() {
        let deg = std::f32::consts::PI / 180.0;
        let wide = SensorConfig {
            angles: (-4..=4).map(|k| k as f32 * 22.5 * deg).collect(),
            range: 25.0,
            channels: Vec::new(),
        };
        let tracks = [corridor(200.0), staircase(), ring(), tile_loop()];
        let mut rng = TestRng(0x9e37_79b9_7f4a_7c15);
        let mut total = 0;
        for (t, track) in tracks.iter().enumerate() {
            for sensors in [SensorConfig::default(), wide.clone()] {
                let tally = compare_with_full_map(track, &sensors, 13_000, &mut rng);
                total += tally.poses;
                // The refresh rule keeps the set within the margin; some poses crash and
                // some rays end just short of the range, so those cases were tested too.
                assert!(
                    tally.kept * 10 >= tally.poses * 9,
                    "track {t}: kept {}",
                    tally.kept
                );
                assert!(
                    tally.crashes * 50 > tally.poses,
                    "track {t}: {} crashes",
                    tally.crashes
                );
                assert!(
                    tally.range_edge * 100 > tally.poses,
                    "track {t}: {} at the range",
                    tally.range_edge
                );
            }
        }
        assert!(total >= 100_000);
    }

    #[test]
    fn driving_cars_read_what_the_full_map_reads() {
        // Cars that weave down the staircase: at every step each running car's rays equal
        // the whole map's, while its rail set is gathered again and again on the way.
        let track = Arc::new(staircase());
        let starts: Vec<Pose> = (0..20)
            .map(|i| Pose {
                x: 0.0,
                y: (i as f32 - 10.0) * 0.4,
                heading: 0.0,
            })
            .collect();
        let mut f = Shard::new(
            Arc::clone(&track),
            CarConfig::default(),
            SensorConfig::default(),
            &starts,
            &vec![3000; starts.len()],
        );
        let full = track.rail_map().queries();
        let (mut near_rays, mut full_rays) = ([0.0f32; 5], [0.0f32; 5]);
        let mut gathers = 0;
        for t in 0..3000 {
            let mut running = Vec::new();
            f.running(&mut running);
            if running.is_empty() {
                break;
            }
            for &i in &running {
                f.ray_lengths(i, &mut near_rays);
                let pose = &f.bodies.pose(i);
                f.sensors
                    .read_full(&full, pose, &f.directions, &mut full_rays);
                assert_eq!(
                    near_rays.map(f32::to_bits),
                    full_rays.map(f32::to_bits),
                    "car {i} step {t}"
                );
            }
            let centres: Vec<Vec2> = f.cars.iter().map(|c| c.near.centre()).collect();
            let actions: Vec<f32> = (0..f.len())
                .flat_map(|i| [0.7, ((t / 40 + i) % 3) as f32 * 0.1 - 0.1])
                .collect();
            f.step(&actions);
            gathers += f
                .cars
                .iter()
                .zip(&centres)
                .filter(|(c, &was)| c.near.centre() != was)
                .count();
        }
        assert!(gathers > 20, "{gathers} gathers");
    }
}
