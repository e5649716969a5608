//! A fleet: cars driving one track in one rapier world, stepped together.
//!
//! Each car is a kinematic, velocity-based rapier rigid body. Per step the fleet
//! turns every running car's (throttle, steer) into velocities with the car model, lets
//! rapier integrate the poses, then scores checkpoint crossings, tests the car's box
//! against the rails for a crash and checks the time limit.
//!
//! Cars never interact: their boxes belong to the car interaction group, which only meets
//! the rails, and they are tested against the track's rail map by a shape query rather
//! than inserted into a broad phase (a thousand boxes parked on the start line would
//! otherwise cost a million pair tests per step). A car's arithmetic therefore never reads
//! another car's state: its result is the same alone or among thousands, whatever the
//! sharding.

use std::sync::Arc;

use rapier2d::parry::shape::Cuboid;
use rapier2d::prelude::*;

use crate::car::CarConfig;
use crate::error::{InputError, Result};
use crate::geometry::{segments_cross, Vec2};
use crate::sensors::SensorConfig;
use crate::track::Track;

/// Simulation steps per second.
pub const STEPS_PER_SECOND: u32 = 50;
/// The fixed time step (s).
pub const DT: f32 = 1.0 / STEPS_PER_SECOND as f32;

/// Seconds in `steps` steps, exact in f64.
pub fn seconds(steps: u32) -> f64 {
    steps as f64 / STEPS_PER_SECOND as f64
}

/// Number of whole steps in `seconds`, at least one.
pub fn steps_in(seconds: f64) -> Result<u32> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(InputError::new(format!(
            "max_time must be a finite number of seconds > 0, got {seconds}"
        )));
    }
    let steps = (seconds * STEPS_PER_SECOND as f64).round();
    if steps > u32::MAX as f64 / 2.0 {
        return Err(InputError::new(format!(
            "max_time must be below {} s, got {seconds}",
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
#[derive(Clone, Copy, Debug, PartialEq)]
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
    body: RigidBodyHandle,
    status: Status,
    start: Vec2,
    next_checkpoint: usize,
    checkpoint_score: f64,
    steps: u32,
    step_limit: u32,
    finish_step: Option<u32>,
    distance: f64,
}

/// Cars on one track in one rapier world.
pub struct Fleet {
    track: Arc<Track>,
    car: CarConfig,
    sensors: SensorConfig,
    body_shape: Cuboid,
    cars: Vec<CarState>,
    /// Scratch: every car's position before the current step.
    positions: Vec<Vec2>,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    islands: IslandManager,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
}

impl Measurement {
    /// Bitwise equality, NaN included: the determinism tests compare with this.
    pub fn same_bits(&self, other: &Self) -> bool {
        let bits = |m: &Self| {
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
            ]
        };
        bits(self) == bits(other)
    }
}

impl Fleet {
    /// A fleet of cars at the given start poses, each allowed `step_limit[i]` steps.
    /// The configurations must have been validated.
    pub fn new(
        track: Arc<Track>,
        car: CarConfig,
        sensors: SensorConfig,
        starts: &[Pose],
        step_limits: &[u32],
    ) -> Self {
        let body_shape = Cuboid::new(Vec2::new(car.length / 2.0, car.width / 2.0));
        let params = IntegrationParameters {
            dt: DT,
            ..IntegrationParameters::default()
        };
        let mut fleet = Self {
            track,
            car,
            sensors,
            body_shape,
            cars: Vec::with_capacity(starts.len()),
            positions: Vec::with_capacity(starts.len()),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            islands: IslandManager::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            pipeline: PhysicsPipeline::new(),
            params,
        };
        for (start, &limit) in starts.iter().zip(step_limits) {
            let body = fleet
                .bodies
                .insert(RigidBodyBuilder::kinematic_velocity_based().build());
            fleet.cars.push(CarState {
                body,
                status: Status::Running,
                start: Vec2::ZERO,
                next_checkpoint: 0,
                checkpoint_score: 0.0,
                steps: 0,
                step_limit: limit,
                finish_step: None,
                distance: 0.0,
            });
            fleet.place(fleet.cars.len() - 1, *start, limit);
        }
        fleet
    }

    /// Puts car `i` back at `start` with a fresh record and `step_limit` steps to live.
    pub fn place(&mut self, i: usize, start: Pose, step_limit: u32) {
        let state = &mut self.cars[i];
        let body = &mut self.bodies[state.body];
        body.set_position(Pose2::new(Vec2::new(start.x, start.y), start.heading), true);
        body.set_linvel(Vec2::ZERO, true);
        body.set_angvel(0.0, true);
        // A car allowed no step at all has run out of time before it starts.
        let status = if step_limit == 0 {
            Status::TimedOut
        } else {
            Status::Running
        };
        body.set_enabled(status == Status::Running);
        *state = CarState {
            body: state.body,
            status,
            start: Vec2::new(start.x, start.y),
            next_checkpoint: 0,
            checkpoint_score: 0.0,
            steps: 0,
            step_limit,
            finish_step: None,
            distance: 0.0,
        };
    }

    /// Number of cars.
    pub fn len(&self) -> usize {
        self.cars.len()
    }

    /// Whether the fleet has no cars.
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
        out.extend((0..self.cars.len()).filter(|&i| self.cars[i].status == Status::Running));
    }

    /// Current pose of car `i`.
    pub fn pose(&self, i: usize) -> Pose {
        let body = &self.bodies[self.cars[i].body];
        let t = body.translation();
        Pose {
            x: t.x,
            y: t.y,
            heading: body.rotation().angle(),
        }
    }

    /// Number of network inputs a car's sensors produce.
    pub fn inputs(&self) -> usize {
        self.sensors.inputs()
    }

    /// The sensor ray lengths of car `i` in metres (range when nothing is hit).
    pub fn ray_lengths(&self, i: usize, out: &mut [f32]) {
        let pose = self.pose(i);
        let rails = self.track.rail_map().queries();
        self.sensors
            .read(&rails, Vec2::new(pose.x, pose.y), pose.heading, out);
    }

    /// The network inputs of car `i`: each ray's distance over the range, then the speed
    /// over the top speed, all in [0, 1].
    pub fn observe(&self, i: usize, out: &mut [f32]) {
        let rays = self.sensors.angles.len();
        self.ray_lengths(i, &mut out[..rays]);
        for d in &mut out[..rays] {
            *d /= self.sensors.range;
        }
        let speed = self.bodies[self.cars[i].body].linvel().length();
        out[rays] = (speed / self.car.top_speed).min(1.0);
    }

    /// Advances every running car one step; `actions` holds (throttle, steer) per car,
    /// indexed like the cars (entries of stopped cars are ignored).
    pub fn step(&mut self, actions: &[f32]) {
        for (i, state) in self.cars.iter().enumerate() {
            if state.status != Status::Running {
                continue;
            }
            let body = &mut self.bodies[state.body];
            let (velocity, yaw_rate) = self.car.drive(
                body.rotation().angle(),
                body.linvel(),
                actions[2 * i],
                actions[2 * i + 1],
                DT,
            );
            body.set_linvel(velocity, true);
            body.set_angvel(yaw_rate, true);
        }
        let mut before = std::mem::take(&mut self.positions);
        before.clear();
        before.extend(self.cars.iter().map(|s| self.bodies[s.body].translation()));
        self.pipeline.step(
            Vec2::ZERO,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
        for (i, &from) in before.iter().enumerate() {
            if self.cars[i].status == Status::Running {
                self.after_move(i, from);
            }
        }
        self.positions = before;
    }

    /// Scores the checkpoints car `i` crossed moving from `from`, then tests for a crash
    /// and the time limit; a car that stops is taken out of the simulation.
    fn after_move(&mut self, i: usize, from: Vec2) {
        let track = Arc::clone(&self.track);
        let body = &self.bodies[self.cars[i].body];
        let to = body.translation();
        let pose = *body.position();
        let state = &mut self.cars[i];
        state.steps += 1;
        state.distance += (to - from).length() as f64;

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
        if state.status == Status::Running {
            let rails = track.rail_map().queries();
            if rails
                .intersect_shape(pose, &self.body_shape)
                .next()
                .is_some()
            {
                state.status = Status::Crashed;
            } else if state.steps >= state.step_limit {
                state.status = Status::TimedOut;
            }
        }
        if state.status != Status::Running {
            let body = &mut self.bodies[state.body];
            body.set_linvel(Vec2::ZERO, false);
            body.set_angvel(0.0, false);
            body.set_enabled(false);
        }
    }

    /// What is known of car `i` now.
    pub fn measurement(&self, i: usize) -> Measurement {
        let state = &self.cars[i];
        let alive_time = seconds(state.steps);
        let position = self.bodies[state.body].translation();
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::tests::corridor;

    fn fleet(track: Track, starts: &[Pose], limit: u32) -> Fleet {
        Fleet::new(
            Arc::new(track),
            CarConfig::default(),
            SensorConfig::default(),
            starts,
            &vec![limit; starts.len()],
        )
    }

    fn east(x: f32) -> Pose {
        Pose {
            x,
            y: 0.0,
            heading: 0.0,
        }
    }

    fn drive(f: &mut Fleet, throttle: f32, steer: f32, steps: usize) {
        let actions: Vec<f32> = (0..f.len()).flat_map(|_| [throttle, steer]).collect();
        for _ in 0..steps {
            f.step(&actions);
        }
    }

    #[test]
    fn sensors_read_the_corridor_walls() {
        let f = fleet(corridor(100.0), &[east(50.0)], 10);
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
        let mut f = fleet(corridor(100.0), &[east(5.0)], 50 * 60);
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
        let mut f = fleet(corridor(100.0), &[east(5.0)], 50 * 60);
        drive(&mut f, 0.5, 1.0, 50 * 10);
        let m = f.measurement(0);
        assert_eq!(f.status(0), Status::Crashed);
        assert!(m.crashed && m.alive_time < 10.0);
        assert!(m.distance > 0.0);
    }

    #[test]
    fn a_car_at_rest_times_out() {
        let mut f = fleet(corridor(100.0), &[east(50.0)], 25);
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
        let mut f = fleet(corridor(100.0), &[east(15.0)], 50 * 20);
        drive(&mut f, 1.0, 0.0, 50 * 20);
        let m = f.measurement(0);
        assert_eq!(m.checkpoints_passed, 0);
        assert_eq!(f.status(0), Status::Crashed);
    }

    #[test]
    fn a_car_alone_equals_the_same_car_in_a_crowd() {
        let mut alone = fleet(corridor(200.0), &[east(5.0)], 800);
        let mut crowd = fleet(corridor(200.0), &vec![east(5.0); 50], 800);
        let steer = |i: usize, t: usize| ((i * 7 + t) % 13) as f32 / 13.0 - 0.5;
        for t in 0..800 {
            alone.step(&[0.8, steer(3, t)]);
            let actions: Vec<f32> = (0..50).flat_map(|i| [0.8, steer(i, t)]).collect();
            crowd.step(&actions);
        }
        assert!(alone.measurement(0).same_bits(&crowd.measurement(3)));
        assert_eq!(alone.pose(0), crowd.pose(3));
    }
}
