//! The cars' bodies: what a rapier kinematic velocity-based rigid body without colliders
//! holds for a car (pose, velocities, sleep state), and rapier's step of it, for every car
//! of a shard, value by value ([`Bodies`]).
//!
//! A car never meets another body, so rapier's physics pipeline only integrates it:
//! [`Bodies::integrate`] repeats that integration bit for bit (the test holds it to
//! rapier's own pipeline), [`LANES`] cars at a time in branch-free loops the compiler
//! vectorises, and the setters repeat rapier's: a value equal to the current one (as
//! floats: `-0 == +0`) is not stored, and a stored one wakes the body when asked to.

use rapier2d::dynamics::RigidBodyActivation;
use rapier2d::math::Rotation;
use rapier2d::prelude::*;

use crate::cpu;
use crate::geometry::Vec2;
use crate::near_rails::{mask, Lanes, LANES};

/// rapier's integration parameters as its pipeline applies them to a kinematic body.
#[derive(Clone, Copy, Debug)]
pub struct Integration {
    dt: f32,
    substeps: usize,
    max_linvel: f32,
    max_angvel: f32,
    time_until_sleep: f32,
}

impl Integration {
    /// The integration of `params`' pipeline, for bodies with rapier's default sleep time.
    pub fn new(params: &IntegrationParameters) -> Self {
        // The cast is a no-op in f64 mode but narrows in f32 mode, as in rapier.
        #[allow(clippy::unnecessary_cast)]
        let max_angvel = std::f64::consts::FRAC_PI_4 as f32 * params.inv_dt();
        Self {
            dt: params.dt,
            substeps: params.num_solver_iterations,
            max_linvel: params.max_linear_velocity(),
            max_angvel,
            time_until_sleep: RigidBodyActivation::default_time_until_sleep(),
        }
    }
}

/// The bodies of a shard's cars, value by value, each with its sleep state; the columns
/// are padded to whole [`LANES`] chunks.
#[derive(Clone, Debug, Default)]
pub struct Bodies {
    x: Vec<f32>,
    y: Vec<f32>,
    cos: Vec<f32>,
    sin: Vec<f32>,
    vx: Vec<f32>,
    vy: Vec<f32>,
    angvel: Vec<f32>,
    /// rapier's `time_since_can_sleep`: how long the body has been still (s).
    still: Vec<f32>,
    asleep: Vec<bool>,
}

impl Bodies {
    /// `n` bodies at the origin, at rest and awake, as rapier builds them.
    pub fn new(n: usize) -> Self {
        let padded = n.div_ceil(LANES) * LANES;
        Self {
            x: vec![0.0; padded],
            y: vec![0.0; padded],
            cos: vec![1.0; padded],
            sin: vec![0.0; padded],
            vx: vec![0.0; padded],
            vy: vec![0.0; padded],
            angvel: vec![0.0; padded],
            still: vec![0.0; padded],
            asleep: vec![false; padded],
        }
    }

    /// The pose of body `i`.
    pub fn pose(&self, i: usize) -> Pose2 {
        Pose2::from_parts(
            Vec2::new(self.x[i], self.y[i]),
            Rotation::from_cos_sin_unchecked(self.cos[i], self.sin[i]),
        )
    }

    /// The position of body `i`.
    pub fn translation(&self, i: usize) -> Vec2 {
        Vec2::new(self.x[i], self.y[i])
    }

    /// The linear velocity of body `i`.
    pub fn linvel(&self, i: usize) -> Vec2 {
        Vec2::new(self.vx[i], self.vy[i])
    }

    /// The yaw rate of body `i`.
    pub fn angvel(&self, i: usize) -> f32 {
        self.angvel[i]
    }

    /// How long body `i` has been still (rapier's `time_since_can_sleep`).
    pub fn still(&self, i: usize) -> f32 {
        self.still[i]
    }

    /// Whether body `i` sleeps.
    pub fn is_sleeping(&self, i: usize) -> bool {
        self.asleep[i]
    }

    /// rapier's `set_position`: stores a pose that differs, waking the body if asked.
    pub fn set_pose(&mut self, i: usize, pose: Pose2, wake: bool) {
        if pose != self.pose(i) {
            self.store_pose(i, pose);
            if wake {
                self.wake_up(i, true);
            }
        }
    }

    /// rapier's `set_linvel`: stores a velocity that differs, waking the body if asked.
    pub fn set_linvel(&mut self, i: usize, linvel: Vec2, wake: bool) {
        if linvel != self.linvel(i) {
            (self.vx[i], self.vy[i]) = (linvel.x, linvel.y);
            if wake {
                self.wake_up(i, true);
            }
        }
    }

    /// rapier's `set_angvel`: stores a yaw rate that differs, waking the body if asked.
    pub fn set_angvel(&mut self, i: usize, angvel: f32, wake: bool) {
        if angvel != self.angvel[i] {
            self.angvel[i] = angvel;
            if wake {
                self.wake_up(i, true);
            }
        }
    }

    /// rapier's `wake_up`: a strong wake also restarts the stillness clock.
    pub fn wake_up(&mut self, i: usize, strong: bool) {
        self.asleep[i] = false;
        if strong {
            self.still[i] = 0.0;
        }
    }

    /// rapier's `sleep` of a body with the default sleep time.
    pub fn sleep(&mut self, i: usize) {
        self.asleep[i] = true;
        self.still[i] = RigidBodyActivation::default_time_until_sleep();
        (self.vx[i], self.vy[i], self.angvel[i]) = (0.0, 0.0, 0.0);
    }

    /// Puts body `i` in an exact state (a snapshot's): pose, velocities, stillness, sleep.
    pub fn restore(&mut self, i: usize, pose: Pose2, linvel: Vec2, angvel: f32, still: f32) {
        self.store_pose(i, pose);
        (self.vx[i], self.vy[i], self.angvel[i]) = (linvel.x, linvel.y, angvel);
        self.still[i] = still;
    }

    fn store_pose(&mut self, i: usize, pose: Pose2) {
        (self.x[i], self.y[i]) = (pose.translation.x, pose.translation.y);
        (self.cos[i], self.sin[i]) = (pose.rotation.re, pose.rotation.im);
    }

    /// Advances every body of `live` (indices) one step, exactly as rapier's
    /// `PhysicsPipeline::step` does in a world without colliders, joints or other bodies:
    ///
    /// - sleep: an awake body whose velocities are both exactly zero (squared) accumulates
    ///   `dt` of stillness, any other resets it; once still for the sleep time its
    ///   single-body island falls asleep (velocities zeroed) before the solver, and a
    ///   sleeping body is not integrated at all;
    /// - the solver's substeps: `num_solver_iterations` substeps of `dt / n`, each adding
    ///   the body's (zero) external-force increment, capping the speed at
    ///   `max_linear_velocity` and the yaw rate at π/4 per step, then integrating the pose
    ///   linearized at the centre of mass (the body's origin: it has no collider);
    /// - the writeback: velocities damped by the body's damping (rapier's default, 0), the
    ///   pose moved back from the centre of mass.
    pub fn integrate(&mut self, step: &Integration, live: &[usize]) {
        #[cfg(target_arch = "x86_64")]
        if cpu::has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.integrate_avx2(step, live) };
        }
        self.integrate_chunks(step, live);
    }

    /// [`Self::integrate`] compiled for AVX2 ([`cpu`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn integrate_avx2(&mut self, step: &Integration, live: &[usize]) {
        self.integrate_chunks(step, live);
    }

    /// [`Self::integrate`]'s work, inlined into each of its copies: the awake live
    /// bodies are gathered eight at a time into a [`Chunk`], integrated side by side and
    /// written back.
    #[inline(always)]
    fn integrate_chunks(&mut self, step: &Integration, live: &[usize]) {
        let mut next = 0;
        loop {
            let (mut at, mut count) = ([0; LANES], 0);
            while count < LANES && next < live.len() {
                let i = live[next];
                if !self.asleep[i] {
                    at[count] = i;
                    count += 1;
                }
                next += 1;
            }
            if count == 0 {
                return;
            }
            let at = &at[..count];
            let mut chunk = Chunk::default();
            for (l, &i) in at.iter().enumerate() {
                chunk.x[l] = self.x[i];
                chunk.y[l] = self.y[i];
                chunk.cos[l] = self.cos[i];
                chunk.sin[l] = self.sin[i];
                chunk.vx[l] = self.vx[i];
                chunk.vy[l] = self.vy[i];
                chunk.angvel[l] = self.angvel[i];
                chunk.still[l] = self.still[i];
            }
            let asleep = chunk.integrate(step);
            for (l, &i) in at.iter().enumerate() {
                self.x[i] = chunk.x[l];
                self.y[i] = chunk.y[l];
                self.cos[i] = chunk.cos[l];
                self.sin[i] = chunk.sin[l];
                self.vx[i] = chunk.vx[l];
                self.vy[i] = chunk.vy[l];
                self.angvel[i] = chunk.angvel[l];
                self.still[i] = chunk.still[l];
                self.asleep[i] = asleep[l];
            }
        }
    }
}

/// [`LANES`] awake bodies, value by value, while they are integrated (lanes beyond the
/// bodies at rest at the origin).
#[derive(Default)]
struct Chunk {
    x: Lanes,
    y: Lanes,
    cos: Lanes,
    sin: Lanes,
    vx: Lanes,
    vy: Lanes,
    angvel: Lanes,
    still: Lanes,
}

/// `a` where `pick`, else `b`.
#[inline(always)]
fn pick(pick: bool, a: f32, b: f32) -> f32 {
    if pick {
        a
    } else {
        b
    }
}

impl Chunk {
    /// [`Bodies::integrate`] of the chunk's awake bodies, lane by lane in each substep;
    /// returns the lanes that fell asleep (their pose unchanged, velocities zeroed).
    #[inline(always)]
    fn integrate(&mut self, step: &Integration) -> [bool; LANES] {
        let substep_dt = step.dt / step.substeps as f32;
        // The body's centre of mass, in its frame: its origin (no collider).
        let com = Vec2::ZERO;
        let mut asleep = [false; LANES];
        let (mut x, mut y) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            let (vx, vy, w) = (self.vx[l], self.vy[l], self.angvel[l]);
            let still = (vx * vx + vy * vy == 0.0) & (w * w == 0.0);
            self.still[l] = pick(still, self.still[l] + step.dt, 0.0);
            asleep[l] = self.still[l] >= step.time_until_sleep;
            // The pose linearized at the centre of mass: translation + rotation * com.
            let (c, s) = (self.cos[l], self.sin[l]);
            x[l] = self.x[l] + (c * com.x - s * com.y);
            y[l] = self.y[l] + (s * com.x + c * com.y);
        }
        let (mut cos, mut sin) = (self.cos, self.sin);
        let (mut vx, mut vy, mut w) = (self.vx, self.vy, self.angvel);
        // The speed cap changes a lane only once its speed is over the cap, and nothing
        // else in the substeps changes a speed (adding +0 keeps each component's
        // magnitude): a chunk whose lanes all start at or under the cap skips it.
        let over_cap = step.max_linvel != f32::MAX
            && mask(|l| (vx[l] * vx[l] + vy[l] * vy[l]).sqrt() > step.max_linvel) != 0;
        for _ in 0..step.substeps {
            for l in 0..LANES {
                // The external-force increment of a kinematic body: exactly +0, which
                // turns a -0 velocity component into +0.
                (vx[l], vy[l], w[l]) = (vx[l] + 0.0, vy[l] + 0.0, w[l] + 0.0);
                if over_cap {
                    let speed = (vx[l] * vx[l] + vy[l] * vy[l]).sqrt();
                    let scale = step.max_linvel / speed;
                    let over = speed > step.max_linvel;
                    vx[l] = pick(over, vx[l] * scale, vx[l]);
                    vy[l] = pick(over, vy[l] * scale, vy[l]);
                }
                let capped = w[l].signum() * step.max_angvel;
                w[l] = pick(w[l].abs() > step.max_angvel, capped, w[l]);
                let turn = w[l] * substep_dt;
                let (c, s) = (cos[l] - turn * sin[l], sin[l] + turn * cos[l]);
                // glamx's `Rot2::normalize`.
                let length = (c * c + s * s).sqrt();
                let unit = length > f32::EPSILON;
                cos[l] = pick(unit, c / length, 1.0);
                sin[l] = pick(unit, s / length, 0.0);
                x[l] += vx[l] * substep_dt;
                y[l] += vy[l] * substep_dt;
            }
        }
        // rapier's default damping, 0.
        let damping = 1.0 / (1.0 + step.dt * 0.0);
        for l in 0..LANES {
            // Back from the centre of mass: translation + rotation * -com.
            let back = -com;
            let x = x[l] + (cos[l] * back.x - sin[l] * back.y);
            let y = y[l] + (sin[l] * back.x + cos[l] * back.y);
            let moves = !asleep[l];
            self.x[l] = pick(moves, x, self.x[l]);
            self.y[l] = pick(moves, y, self.y[l]);
            self.cos[l] = pick(moves, cos[l], self.cos[l]);
            self.sin[l] = pick(moves, sin[l], self.sin[l]);
            self.vx[l] = pick(moves, vx[l] * damping, 0.0);
            self.vy[l] = pick(moves, vy[l] * damping, 0.0);
            self.angvel[l] = pick(moves, w[l] * damping, 0.0);
            self.still[l] = pick(moves, self.still[l], step.time_until_sleep);
        }
        asleep
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shard::DT;

    /// [`Bodies::integrate`] against rapier's own pipeline, bit for bit: velocities that stop (the
    /// body falls asleep, then wakes), negative zeros, speeds and yaw rates over rapier's
    /// caps, over thousands of steps and bodies in two chunks, one of them partly empty.
    #[test]
    fn integrate_reproduces_the_physics_pipeline() {
        let params = IntegrationParameters {
            dt: DT,
            ..IntegrationParameters::default()
        };
        let mut world = RigidBodySet::new();
        let starts: Vec<Pose2> = (0..11)
            .map(|k| match k % 3 {
                0 => Pose2::new(Vec2::new(0.0, -0.0), 0.0),
                1 => Pose2::new(Vec2::new(-3.25, 17.5 + k as f32), 1.0),
                _ => Pose2::new(Vec2::new(-0.0, 0.0), -2.5 + k as f32),
            })
            .collect();
        let mut ours = Bodies::new(starts.len());
        let every: Vec<usize> = (0..starts.len()).collect();
        let handles: Vec<_> = starts
            .iter()
            .enumerate()
            .map(|(k, &pose)| {
                let body = RigidBodyBuilder::kinematic_velocity_based()
                    .pose(pose)
                    .build();
                ours.restore(k, pose, Vec2::ZERO, 0.0, 0.0);
                world.insert(body)
            })
            .collect();
        let integration = Integration::new(&params);
        let (mut islands, mut broad_phase, mut narrow_phase) = (
            IslandManager::new(),
            BroadPhaseBvh::new(),
            NarrowPhase::new(),
        );
        let (mut colliders, mut impulse_joints, mut multibody_joints) = (
            ColliderSet::new(),
            ImpulseJointSet::new(),
            MultibodyJointSet::new(),
        );
        let (mut soft_bodies, mut ccd, mut pipeline) =
            (SoftBodySet::new(), CCDSolver::new(), PhysicsPipeline::new());
        let mut seed = 12345u64;
        let mut random = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut slept = false;
        for step in 0..3000 {
            for (k, &a) in handles.iter().enumerate() {
                // Phases: moving, stopped long enough to sleep, -0 components, over the caps.
                let phase = (step / 60 + k) % 5;
                let (v, w) = match phase {
                    0 => (
                        Vec2::new(random() * 40.0 - 20.0, random() * 40.0 - 20.0),
                        random() * 6.0 - 3.0,
                    ),
                    1 => (Vec2::ZERO, 0.0),
                    2 => (Vec2::new(-0.0, random() * 2.0), -0.0),
                    3 => (
                        Vec2::new(random() * 900.0 - 450.0, 300.0),
                        random() * 200.0 - 100.0,
                    ),
                    _ => (
                        Vec2::new(-0.0, -0.0),
                        if random() < 0.5 { -0.0 } else { 0.0 },
                    ),
                };
                world[a].set_linvel(v, true);
                world[a].set_angvel(w, true);
                ours.set_linvel(k, v, true);
                ours.set_angvel(k, w, true);
            }
            pipeline.step(
                Vec2::ZERO,
                &params,
                &mut islands,
                &mut broad_phase,
                &mut narrow_phase,
                &mut world,
                &mut colliders,
                &mut impulse_joints,
                &mut multibody_joints,
                &mut soft_bodies,
                &mut ccd,
                &(),
                &(),
            );
            ours.integrate(&integration, &every);
            for (k, &a) in handles.iter().enumerate() {
                let x = &world[a];
                let bits = |p: &Pose2, v: Vec2, w: f32| {
                    let values = [p.translation.x, p.translation.y, p.rotation.re];
                    [values[0], values[1], values[2], p.rotation.im, v.x, v.y, w].map(f32::to_bits)
                };
                assert_eq!(
                    bits(x.position(), x.linvel(), x.angvel()),
                    bits(&ours.pose(k), ours.linvel(k), ours.angvel(k)),
                    "body {k} step {step}"
                );
                assert_eq!(x.is_sleeping(), ours.is_sleeping(k), "step {step}");
                let activation = x.activation();
                assert_eq!(activation.time_since_can_sleep, ours.still(k));
                slept |= x.is_sleeping();
            }
        }
        assert!(slept, "no body fell asleep: the sleep path went untested");
    }
}
