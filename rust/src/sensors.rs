//! The distance sensors: rays from the car's centre, cast against the rails only.

use rapier2d::prelude::*;

use crate::error::{InputError, Result};
use crate::geometry::Vec2;

/// Where the rays point and how far they see.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorConfig {
    /// Ray directions relative to the heading, in radians, counter-clockwise positive;
    /// the default lists them right to left: -90°, -45°, 0°, 45°, 90°.
    pub angles: Vec<f32>,
    /// Range of every ray (m); a ray that hits nothing reads the range.
    pub range: f32,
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
        Ok(())
    }

    /// Number of network inputs: one per ray plus the speed.
    pub fn inputs(&self) -> usize {
        self.angles.len() + 1
    }

    /// Writes the distance seen by each ray, in metres clamped to the range, from a car at
    /// `position` with `heading`.
    pub fn read(&self, rails: &QueryPipeline, position: Vec2, heading: f32, out: &mut [f32]) {
        for (angle, slot) in self.angles.iter().zip(out.iter_mut()) {
            let a = heading + angle;
            let ray = Ray::new(position, Vec2::new(a.cos(), a.sin()));
            *slot = rails
                .cast_ray(&ray, self.range, true)
                .map_or(self.range, |(_, toi)| toi.min(self.range));
        }
    }
}
