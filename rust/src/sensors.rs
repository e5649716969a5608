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

use crate::error::{InputError, Result};
use crate::geometry::Vec2;
use crate::rules::{SPEED_LIMIT_INPUTS, STOP_LINE_INPUTS};
use crate::track::{NearRails, RailMap};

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
        for (&direction, slot) in directions.iter().zip(out.iter_mut()) {
            let ray = ray(pose, direction);
            *slot = cast_near(map, near, &ray, self.range)
                .unwrap_or_else(|| cast_full(&map.queries(), &ray, self.range));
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

/// What [`cast_full`] returns, found among the rails of `near`; `None` when two rails are
/// hit so close together that the BVH's traversal order decides (see the module doc).
fn cast_near(map: &RailMap, near: &NearRails, ray: &Ray, range: f32) -> Option<f32> {
    let (mut first, mut key, mut second) = (f32::INFINITY, f32::INFINITY, f32::INFINITY);
    near.ray_entries(ray, range, |leaf, entry| {
        let rail = map.rail(leaf);
        let hit = rail.segment.cast_ray(&rail.pose, ray, range, true);
        let Some(hit) = hit.filter(|&hit| hit < range) else {
            return;
        };
        let rail_key = entry.max(hit);
        if hit < first {
            second = first;
            first = hit;
            key = rail_key;
        } else if hit == first {
            key = key.min(rail_key);
        } else {
            second = second.min(hit);
        }
    });
    if first == f32::INFINITY {
        Some(range)
    } else {
        (second > key).then_some(first)
    }
}
