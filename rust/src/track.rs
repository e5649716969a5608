//! The road a population drives on: rails, checkpoint lines and the start pose.
//!
//! The rails are fixed rapier colliders (segments) in a broad-phase BVH that is built once
//! per track and then shared, read-only, by every shard: the sensors ray-cast against it and
//! the cars' boxes are tested against it for crashes.

use rapier2d::parry::query::DefaultQueryDispatcher;
use rapier2d::prelude::*;

use crate::error::{require_finite, InputError, Result};
use crate::fleet::Pose;
use crate::geometry::Vec2;

/// Largest coordinate accepted (m): the simulation runs in f32, which is precise to
/// millimetres out to about this distance from the origin.
pub const MAX_COORDINATE: f64 = 10_000.0;

fn require_on_map(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| v.abs() > MAX_COORDINATE) {
        None => Ok(()),
        Some(v) => Err(InputError::new(format!(
            "{name} must lie within ±{MAX_COORDINATE} m of the origin, got {v}"
        ))),
    }
}

/// Interaction group of the rails.
pub const RAIL_GROUP: Group = Group::GROUP_1;
/// Interaction group of the cars: they interact with rails only, never with one another.
pub const CAR_GROUP: Group = Group::GROUP_2;

/// The rails as a rapier collider set with its BVH, ready for scene queries.
pub struct RailMap {
    colliders: ColliderSet,
    broad_phase: BroadPhaseBvh,
    bodies: RigidBodySet,
}

impl RailMap {
    fn new(rails: &[[f64; 4]]) -> Self {
        let mut colliders = ColliderSet::new();
        for r in rails {
            let a = Vec2::new(r[0] as f32, r[1] as f32);
            let b = Vec2::new(r[2] as f32, r[3] as f32);
            colliders.insert(
                ColliderBuilder::segment(a, b)
                    .collision_groups(InteractionGroups::new(
                        RAIL_GROUP,
                        CAR_GROUP,
                        InteractionTestMode::And,
                    ))
                    .build(),
            );
        }
        let mut bodies = RigidBodySet::new();
        let mut broad_phase = BroadPhaseBvh::new();
        let mut narrow_phase = NarrowPhase::new();
        CollisionPipeline::new().step(
            0.0,
            &mut IslandManager::new(),
            &mut broad_phase,
            &mut narrow_phase,
            &mut bodies,
            &mut colliders,
            &(),
            &(),
        );
        Self {
            colliders,
            broad_phase,
            bodies,
        }
    }

    /// A query view that sees rails only, as a car does.
    pub fn queries(&self) -> QueryPipeline<'_> {
        let car_view = InteractionGroups::new(CAR_GROUP, RAIL_GROUP, InteractionTestMode::And);
        self.broad_phase.as_query_pipeline(
            &DefaultQueryDispatcher,
            &self.bodies,
            &self.colliders,
            QueryFilter::default().groups(car_view),
        )
    }
}

/// A checkpoint line across the road.
#[derive(Clone, Copy, Debug)]
pub struct Checkpoint {
    /// One end of the line.
    pub a: Vec2,
    /// The other end.
    pub b: Vec2,
    /// What crossing it adds to the car's checkpoint score.
    pub score: f64,
}

/// A track: rails, checkpoints in driving order, the start pose and an optional finish line.
pub struct Track {
    rails: Vec<[f64; 4]>,
    checkpoint_lines: Vec<[f64; 4]>,
    checkpoints: Vec<Checkpoint>,
    start: [f64; 3],
    finish: Option<usize>,
    map: RailMap,
}

impl Track {
    /// Builds a track, checking that every value is finite and that `finish` indexes a
    /// checkpoint. `start` is `(x, y, heading)`, heading in radians counter-clockwise from +x.
    pub fn new(
        rails: Vec<[f64; 4]>,
        checkpoint_lines: Vec<[f64; 4]>,
        scores: Vec<f64>,
        start: [f64; 3],
        finish: Option<usize>,
    ) -> Result<Self> {
        if rails.is_empty() {
            return Err(InputError::new(
                "rails must hold at least one segment (x1, y1, x2, y2); the track is empty",
            ));
        }
        if checkpoint_lines.is_empty() {
            return Err(InputError::new(
                "checkpoints must hold at least one line (x1, y1, x2, y2); the track is empty",
            ));
        }
        if scores.len() != checkpoint_lines.len() {
            return Err(InputError::new(format!(
                "scores must have one value per checkpoint: {} checkpoints, {} scores",
                checkpoint_lines.len(),
                scores.len()
            )));
        }
        require_finite("rails", rails.as_flattened())?;
        require_finite("checkpoints", checkpoint_lines.as_flattened())?;
        require_finite("scores", &scores)?;
        require_finite("start", &start)?;
        require_on_map("rails", rails.as_flattened())?;
        require_on_map("checkpoints", checkpoint_lines.as_flattened())?;
        require_on_map("start", &start[..2])?;
        if let Some(f) = finish {
            if f >= checkpoint_lines.len() {
                return Err(InputError::new(format!(
                    "finish must index a checkpoint, 0 <= finish < {}, got {f}",
                    checkpoint_lines.len()
                )));
            }
        }
        let checkpoints = checkpoint_lines
            .iter()
            .zip(&scores)
            .map(|(c, &score)| Checkpoint {
                a: Vec2::new(c[0] as f32, c[1] as f32),
                b: Vec2::new(c[2] as f32, c[3] as f32),
                score,
            })
            .collect();
        let map = RailMap::new(&rails);
        Ok(Self {
            rails,
            checkpoint_lines,
            checkpoints,
            start,
            finish,
            map,
        })
    }

    /// Rail segments as given.
    pub fn rails(&self) -> &[[f64; 4]] {
        &self.rails
    }

    /// Checkpoint lines as given.
    pub fn checkpoint_lines(&self) -> &[[f64; 4]] {
        &self.checkpoint_lines
    }

    /// Checkpoints in driving order.
    pub fn checkpoints(&self) -> &[Checkpoint] {
        &self.checkpoints
    }

    /// The start pose `(x, y, heading)`.
    pub fn start(&self) -> [f64; 3] {
        self.start
    }

    /// The start pose as the simulation uses it.
    pub fn start_pose(&self) -> Pose {
        let [x, y, heading] = self.start;
        Pose {
            x: x as f32,
            y: y as f32,
            heading: heading as f32,
        }
    }

    /// Index of the finish checkpoint, if any.
    pub fn finish(&self) -> Option<usize> {
        self.finish
    }

    /// The rails for scene queries.
    pub fn rail_map(&self) -> &RailMap {
        &self.map
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A straight corridor along +x: rails at y = ±5 from x = 0 to `length`, closed at both
    /// ends, a checkpoint every 10 m scoring 1, the start at (5, 0) heading east.
    pub fn corridor(length: f64) -> Track {
        let rails = vec![
            [0.0, -5.0, length, -5.0],
            [0.0, 5.0, length, 5.0],
            [0.0, -5.0, 0.0, 5.0],
            [length, -5.0, length, 5.0],
        ];
        let n = (length / 10.0) as usize - 1;
        let lines: Vec<[f64; 4]> = (1..=n)
            .map(|i| {
                let x = 10.0 * i as f64;
                [x, -5.0, x, 5.0]
            })
            .collect();
        let scores = vec![1.0; lines.len()];
        Track::new(rails, lines, scores, [5.0, 0.0, 0.0], None).unwrap()
    }

    #[test]
    fn rejects_bad_tracks() {
        let line = vec![[1.0, -1.0, 1.0, 1.0]];
        let rail = vec![[0.0, 0.0, 1.0, 0.0]];
        assert!(Track::new(vec![], line.clone(), vec![1.0], [0.0; 3], None).is_err());
        assert!(Track::new(rail.clone(), vec![], vec![], [0.0; 3], None).is_err());
        assert!(Track::new(rail.clone(), line.clone(), vec![], [0.0; 3], None).is_err());
        let nan_rail = vec![[0.0, f64::NAN, 1.0, 0.0]];
        let err = Track::new(nan_rail, line.clone(), vec![1.0], [0.0; 3], None)
            .err()
            .unwrap();
        assert!(err.0.contains("rails must be finite"), "{err}");
        assert!(Track::new(rail, line, vec![1.0], [0.0; 3], Some(1)).is_err());
    }

    #[test]
    fn rays_hit_the_rails_at_known_distances() {
        let track = corridor(100.0);
        let q = track.rail_map().queries();
        let hit = |ox: f32, oy: f32, dx: f32, dy: f32| {
            q.cast_ray(
                &Ray::new(Vec2::new(ox, oy), Vec2::new(dx, dy)),
                1000.0,
                true,
            )
            .map(|(_, toi)| toi)
        };
        assert!((hit(50.0, 0.0, 0.0, 1.0).unwrap() - 5.0).abs() < 1e-5);
        assert!((hit(50.0, 1.0, 0.0, -1.0).unwrap() - 6.0).abs() < 1e-5);
        assert!((hit(50.0, 0.0, 1.0, 0.0).unwrap() - 50.0).abs() < 1e-4);
        let d = std::f32::consts::FRAC_1_SQRT_2;
        assert!((hit(50.0, 0.0, d, d).unwrap() - 5.0 * 2f32.sqrt()).abs() < 1e-4);
        assert!(hit(50.0, 10.0, 0.0, 1.0).is_none());
    }
}
