//! The distance sensors: rays from the car's centre, cast against the rails only.
//!
//! A ray reads the distance the rail map's BVH cast gives ([`SensorConfig::read_full`]),
//! found among the car's near rails alone ([`SensorConfig::read`]), bit for bit.
//!
//! Why the near rails give the same bits. The BVH cast is best-first: with `best` the
//! nearest hit so far (the range at first), it accepts a leaf when both the entry distance
//! of the ray into the leaf's box (`entry`, parry's slab test) and the segment's hit
//! distance (`hit`, parry's segment cast with the collider's pose) are below `best`, and
//! then sets `best = hit`. Neither value depends on `best`, which only decides whether
//! they count. Boxes of inner nodes contain their leaves' boxes and the slab test is
//! monotone in the box, so an inner node is never pruned while a leaf below it could
//! still be accepted. So let `first` be the least `hit` of the rails that can be accepted
//! at all (`entry` and `hit` below the range), `key` the least `max(entry, hit)` among the
//! rails hit at `first`, and `second` the least `hit` beyond `first`. If `second > key`,
//! no rail accepted before a nearest one can lower `best` to `key` or below, so a nearest
//! one is accepted and the cast returns `first`, whatever the traversal order. Only when
//! two rails are hit within a rounding error of each other (`second <= key`: a ray through
//! the joint of two rails, a few in a million rays) can the order matter; then the ray is
//! cast on the whole map. The near rails hold every rail whose leaf box the ray can enter
//! before the range ([`crate::track::Reach`]), so no other rail can be accepted.

use rapier2d::prelude::*;

use crate::cpu;
use crate::error::{InputError, Result};
use crate::geometry::Vec2;
use crate::near_rails::{below, lanes_of, NearRails};
use crate::ray_lanes;
use crate::rules::{SPEED_LIMIT_INPUTS, STOP_LINE_INPUTS};
use crate::track::RailMap;

/// A group of network inputs beyond the rays and the speed: what a car senses of the
/// road's rules ([`crate::rules`]). The observation layout is: one value per ray (the
/// distance over the range), the speed over the top speed, then each channel's values in
/// the order the channels are listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// The zone's speed limit over the car's top speed, at most 1 (1: no limit).
    SpeedLimit,
    /// The next stop line within the sensor range: its distance from the car's front
    /// over the range (1: none within range), then red, yellow, green, stop sign and
    /// occupied crossing as one-hot values, all zero when no line is within range ("no
    /// light" is never green), for a stop sign the car has already stood still at (it may
    /// go) and for a crossing nobody walks on.
    StopLine,
}

impl Channel {
    /// The channels' names, in [`Channel`] order.
    pub const NAMES: [&'static str; 2] = ["speed_limit", "stop_line"];

    /// The channel of a name in [`Self::NAMES`].
    pub fn named(name: &str) -> Result<Self> {
        match name {
            "speed_limit" => Ok(Self::SpeedLimit),
            "stop_line" => Ok(Self::StopLine),
            _ => Err(InputError::new(format!(
                "sensor channels are {}, got {name:?}",
                Self::NAMES.join(", ")
            ))),
        }
    }

    /// The channel's name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Number of network inputs the channel adds.
    pub fn inputs(self) -> usize {
        match self {
            Self::SpeedLimit => SPEED_LIMIT_INPUTS,
            Self::StopLine => STOP_LINE_INPUTS,
        }
    }
}

/// Where the rays point and how far they see.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorConfig {
    /// Ray directions relative to the heading, in radians, counter-clockwise positive;
    /// the default lists them right to left: -90°, -45°, 0°, 45°, 90°.
    pub angles: Vec<f32>,
    /// Range of every ray (m); a ray that hits nothing reads the range.
    pub range: f32,
    /// The rule channels after the rays and the speed, each at most once.
    pub channels: Vec<Channel>,
}

impl Default for SensorConfig {
    fn default() -> Self {
        let deg = std::f32::consts::PI / 180.0;
        Self {
            angles: [-90.0, -45.0, 0.0, 45.0, 90.0]
                .iter()
                .map(|a| a * deg)
                .collect(),
            range: 40.0,
            channels: Vec::new(),
        }
    }
}

impl SensorConfig {
    /// Checks for at least one finite angle and a finite positive range.
    pub fn validate(&self) -> Result<()> {
        if self.angles.is_empty() || self.angles.iter().any(|a| !a.is_finite()) {
            return Err(InputError::new(format!(
                "sensor angles must be one or more finite values (radians), got {:?}",
                self.angles
            )));
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(InputError::new(format!(
                "sensor range must be finite and > 0 metres, got {}",
                self.range
            )));
        }
        for (k, channel) in self.channels.iter().enumerate() {
            if self.channels[..k].contains(channel) {
                return Err(InputError::new(format!(
                    "sensor channel {} is listed twice",
                    channel.name()
                )));
            }
        }
        Ok(())
    }

    /// Number of network inputs: one per ray, the speed, and each channel's.
    pub fn inputs(&self) -> usize {
        self.angles.len() + 1 + self.channels.iter().map(|c| c.inputs()).sum::<usize>()
    }

    /// The ray directions in the car's frame, unit vectors: computed once per shard, so
    /// that a step turns them with the car's rotation instead of taking sines and cosines.
    pub fn directions(&self) -> Vec<Vec2> {
        self.angles
            .iter()
            .map(|a| Vec2::new(a.cos(), a.sin()))
            .collect()
    }

    /// Writes the distance seen by each ray, in metres clamped to the range, from a car at
    /// `pose`, the rays pointing along `directions` (from [`Self::directions`]) turned by
    /// the car's rotation, casting on the rails of `near`: they must have been gathered
    /// from `map` within [`crate::track::Reach::margin`] of the position, for a reach of
    /// at least this range. Gives the bits of [`Self::read_full`].
    pub fn read(
        &self,
        map: &RailMap,
        near: &NearRails,
        pose: &Pose2,
        directions: &[Vec2],
        out: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if cpu::has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.read_avx2(map, near, pose, directions, out) };
        }
        self.read_lanes(map, near, pose, directions, out);
    }

    /// [`Self::read`] compiled for AVX2 ([`cpu`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn read_avx2(
        &self,
        map: &RailMap,
        near: &NearRails,
        pose: &Pose2,
        directions: &[Vec2],
        out: &mut [f32],
    ) {
        self.read_lanes(map, near, pose, directions, out);
    }

    /// [`Self::read`]'s work, inlined into each of its copies: the rays in groups of
    /// [`RAYS`], each group in one pass over the near rails.
    #[inline(always)]
    fn read_lanes(
        &self,
        map: &RailMap,
        near: &NearRails,
        pose: &Pose2,
        directions: &[Vec2],
        out: &mut [f32],
    ) {
        for (group, slots) in directions.chunks(RAYS).zip(out.chunks_mut(RAYS)) {
            cast_near(map, near, pose, group, self.range, slots);
        }
    }

    /// [`Self::read`] by the rail map's BVH alone: the reference it reproduces.
    pub fn read_full(
        &self,
        rails: &QueryPipeline,
        pose: &Pose2,
        directions: &[Vec2],
        out: &mut [f32],
    ) {
        for (&direction, slot) in directions.iter().zip(out.iter_mut()) {
            *slot = cast_full(rails, &ray(pose, direction), self.range);
        }
    }
}

/// `direction` (car frame) turned by the rotation of a car at `pose`.
pub fn world_direction(pose: &Pose2, direction: Vec2) -> Vec2 {
    let (c, s) = (pose.rotation.re, pose.rotation.im);
    Vec2::new(
        c * direction.x - s * direction.y,
        s * direction.x + c * direction.y,
    )
}

/// The ray from a car at `pose` along `direction` (car frame) turned by its rotation.
fn ray(pose: &Pose2, direction: Vec2) -> Ray {
    Ray::new(pose.translation, world_direction(pose, direction))
}

/// The BVH's nearest hit within `range`, or `range`.
fn cast_full(rails: &QueryPipeline, ray: &Ray, range: f32) -> f32 {
    rails
        .cast_ray(ray, range, true)
        .map_or(range, |(_, toi)| toi.min(range))
}

/// Most rays cast in one pass over a car's near rails.
const RAYS: usize = 8;

/// What [`cast_full`] returns for the rays from a car at `pose` along `directions` (at
/// most [`RAYS`]), found among the rails of `near` (the whole map only for a ray that hits
/// two rails so close together that the BVH's traversal order decides: see the module
/// doc). One pass over the chunks serves every ray: a chunk's box offsets from the rays'
/// common origin are taken once ([`ray_lanes::Offsets`]), its leaf boxes tested eight at
/// a time for each ray, and the rails whose box a ray enters cast by
/// [`ray_lanes::segment_hit`] (parry's arithmetic, parry itself where it takes a branch of
/// its own). Each ray meets the rails in the order of the set, as alone.
#[inline(always)]
fn cast_near(
    map: &RailMap,
    near: &NearRails,
    pose: &Pose2,
    directions: &[Vec2],
    range: f32,
    out: &mut [f32],
) {
    let n = directions.len().min(RAYS);
    let mut rays = [Ray::new(Vec2::ZERO, Vec2::X); RAYS];
    let mut locals = rays;
    let mut slabs = [ray_lanes::Slabs::Oblique(Vec2::ONE); RAYS];
    for r in 0..n {
        rays[r] = ray(pose, directions[r]);
        locals[r] = rays[r].inverse_transform_by(map.rail_pose());
        slabs[r] = ray_lanes::Slabs::new(&rays[r]);
    }
    let mut nearest = [Nearest::NONE; RAYS];
    for chunk in near.chunks() {
        let offsets = ray_lanes::Offsets::new(chunk, pose.translation);
        for r in 0..n {
            let entries = slabs[r].entries(&offsets, range);
            // The rails come in BVH order, near ones together: most lanes lie off the ray.
            for l in lanes_of(below(&entries, range)) {
                let hit = ray_lanes::segment_hit(chunk, l, &locals[r], range)
                    .unwrap_or_else(|| cast_rail(map, chunk.leaves[l], &rays[r], range));
                nearest[r] = nearest[r].add(entries[l], hit, range);
            }
        }
    }
    for r in 0..n {
        out[r] = nearest[r]
            .answer(range)
            .unwrap_or_else(|| cast_full(&map.queries(), &rays[r], range));
    }
}

/// parry's cast of `ray` on the rail of leaf `leaf`: the hit time, infinity for none.
fn cast_rail(map: &RailMap, leaf: u32, ray: &Ray, range: f32) -> f32 {
    let rail = map.rail(leaf);
    let hit = rail.segment.cast_ray(&rail.pose, ray, range, true);
    hit.unwrap_or(f32::INFINITY)
}

/// What decides the BVH's answer among a set of rails (module doc): the least hit
/// (`first`), the least `max(entry, hit)` of the rails hit there (`key`) and the least hit
/// beyond `first` (`second`), all infinite while no rail is hit before the range.
#[derive(Clone, Copy, Debug)]
struct Nearest {
    first: f32,
    key: f32,
    second: f32,
}

impl Nearest {
    /// The empty set's.
    const NONE: Self = Self {
        first: f32::INFINITY,
        key: f32::INFINITY,
        second: f32::INFINITY,
    };

    /// The set with one more rail, entered at `entry` and hit at `hit`; a hit at or beyond
    /// `range` (infinity: no hit) does not count.
    #[inline(always)]
    fn add(mut self, entry: f32, hit: f32, range: f32) -> Self {
        if hit >= range {
            return self;
        }
        let rail_key = entry.max(hit);
        if hit < self.first {
            self.second = self.first;
            self.first = hit;
            self.key = rail_key;
        } else if hit == self.first {
            self.key = self.key.min(rail_key);
        } else {
            self.second = self.second.min(hit);
        }
        self
    }

    /// The cast's distance: the range when no rail is hit, `first` when no rail can be
    /// accepted before a nearest one, `None` when the traversal order could decide.
    fn answer(self, range: f32) -> Option<f32> {
        if self.first == f32::INFINITY {
            Some(range)
        } else {
            (self.second > self.key).then_some(self.first)
        }
    }
}
