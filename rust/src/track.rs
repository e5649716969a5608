//! The road a population drives on: rails, checkpoint lines and the start pose.
//!
//! The rails are fixed rapier colliders (segments) in a broad-phase BVH that is built once
//! per track and then shared, read-only, by every shard. Each car keeps the few rails it can
//! reach ([`NearRails`], gathered from the BVH and gathered again once the car has moved
//! [`Reach::margin`]); its sensors and crash test read those instead of walking the whole
//! BVH, with the very leaf boxes, shapes and poses the BVH queries use, so that they give
//! the BVH's answers bit for bit (see `sensors` and `shard`).

use rapier2d::parry::query::DefaultQueryDispatcher;
use rapier2d::prelude::*;

use crate::error::{require_finite, InputError, Result};
use crate::geometry::Vec2;
use crate::near_rails::NearRails;
use crate::overlaps::{overlapping_pairs, MAX_OVERLAPS};
use crate::rules::Rules;
use crate::shard::Pose;

/// Largest coordinate accepted (m): the simulation runs in f32, which is precise to
/// millimetres out to about this distance from the origin.
pub const MAX_COORDINATE: f64 = 10_000.0;

fn require_on_map(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| v.abs() > MAX_COORDINATE) {
        None => Ok(()),
        Some(v) => Err(InputError::new(format!(
            "{name} must lie within ±{MAX_COORDINATE} m of the origin, got {v:?}"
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
    /// Every rail as the BVH queries see it, indexed by leaf (collider index).
    rails: Vec<Rail>,
    /// The pose of every rail collider: each is built without one, so all share the
    /// identity, and a ray is taken into the rails' frame once for all of them.
    pose: Pose2,
}

/// One rail as the rail map's scene queries see it: the collider's segment and pose, which
/// its ray casts and intersection tests take, and the box of its BVH leaf, which they test
/// first. Copies of the very values, so that a query over a few rails repeats the BVH's
/// arithmetic exactly.
#[derive(Clone, Copy, Debug)]
pub struct Rail {
    /// The collider's shape, in its own frame.
    pub segment: Segment,
    /// The collider's pose.
    pub pose: Pose2,
    /// The box of the collider's BVH leaf (world frame).
    pub aabb: Aabb,
}

/// Rounding allowance of the gathering radius (m): far more than the f32 rounding of the
/// slab and box tests, of the distances and of the car's move, at any coordinate within
/// [`MAX_COORDINATE`].
const REACH_SLACK: f32 = 0.5;

/// How far a car's rail set reaches: the rails whose leaf box lies within `radius` of the
/// point where the set was gathered, gathered again once the car is more than `margin`
/// from that point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// Gathering radius (m).
    pub radius: f32,
    /// Distance the car may move before the set is gathered again (m).
    pub margin: f32,
}

impl Reach {
    /// The reach that keeps every rail a car can touch from anywhere within `margin` of
    /// the gathering point: one its rays of length `range` can hit, or one its box of
    /// half-extents `half` can overlap.
    ///
    /// Why it suffices: the BVH accepts a ray hit only on a rail whose leaf box the ray
    /// enters before `range`, so that box lies within `range` of the car; and it tests the
    /// box against a rail only when the leaf box meets the car box's bounding box, whose
    /// points lie within `half.x + half.y` of the car's centre. Add the car's drift
    /// (`margin`) and `REACH_SLACK` (0.5 m) for rounding. The larger of the two distances is
    /// enough (rather than `range` plus the car's half-diagonal) because a ray starts at
    /// the car's centre and the crash test only needs the rails touching the box.
    pub fn new(range: f32, half: Vec2, margin: f32) -> Self {
        Self {
            radius: range.max(half.x + half.y) + margin + REACH_SLACK,
            margin,
        }
    }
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
        let mut map = Self {
            colliders,
            broad_phase,
            bodies,
            rails: Vec::new(),
            pose: Pose2::IDENTITY,
        };
        map.rails = map.leaf_rails();
        let bits = |p: &Pose2| {
            [
                p.translation.x,
                p.translation.y,
                p.rotation.re,
                p.rotation.im,
            ]
            .map(f32::to_bits)
        };
        assert!(
            map.rails.iter().all(|r| bits(&r.pose) == bits(&map.pose)),
            "rail colliders must all have the identity pose"
        );
        map
    }

    /// Every collider as a [`Rail`], in leaf order. Leaves are collider indices, and the
    /// colliders were inserted into an empty set, so they are `0..n` in iteration order.
    fn leaf_rails(&self) -> Vec<Rail> {
        let bvh = self.queries().bvh;
        self.colliders
            .iter()
            .enumerate()
            .map(|(k, (handle, co))| {
                let leaf = handle.into_raw_parts().0;
                assert_eq!(leaf as usize, k, "rail colliders must be indexed 0..n");
                Rail {
                    segment: *co.shape().as_segment().expect("rails are segments"),
                    pose: *co.position(),
                    aabb: bvh.leaf_node(leaf).expect("every rail is a leaf").aabb(),
                }
            })
            .collect()
    }

    /// A query view that sees rails only, as a car does. Every rail passes its filter.
    pub fn queries(&self) -> QueryPipeline<'_> {
        let car_view = InteractionGroups::new(CAR_GROUP, RAIL_GROUP, InteractionTestMode::And);
        self.broad_phase.as_query_pipeline(
            &DefaultQueryDispatcher,
            &self.bodies,
            &self.colliders,
            QueryFilter::default().groups(car_view),
        )
    }

    /// The pose every rail has (the identity): parry casts a ray on a rail in this frame.
    pub fn rail_pose(&self) -> &Pose2 {
        &self.pose
    }

    /// The rail of BVH leaf `leaf`.
    pub fn rail(&self, leaf: u32) -> &Rail {
        &self.rails[leaf as usize]
    }

    /// Fills `near` with the rails whose leaf box lies within `radius` of `centre`: the BVH
    /// yields the leaves that meet the square around the disc, and a distance test in f64
    /// keeps those that meet the disc.
    pub fn gather(&self, centre: Vec2, radius: f32, near: &mut NearRails) {
        // One metre beyond the radius covers the f32 rounding of the square's corners.
        let square = Aabb::new(
            centre - Vec2::splat(radius + 1.0),
            centre + Vec2::splat(radius + 1.0),
        );
        let leaves = self
            .queries()
            .bvh
            .leaves(|node| node.aabb().intersects(&square))
            .filter(|&leaf| {
                box_distance_squared(&self.rail(leaf).aabb, centre) <= (radius as f64).powi(2)
            });
        near.fill(centre, leaves.map(|leaf| (leaf, self.rail(leaf))));
    }

    /// Whether a box `shape` at `pose` touches a rail: the full map's answer, for the tests
    /// of the near-rail crash test.
    #[cfg(test)]
    pub fn touches_any(&self, pose: Pose2, shape: &dyn Shape) -> bool {
        self.queries().intersect_shape(pose, shape).next().is_some()
    }
}

/// Squared distance (m², f64) from `point` to the box `aabb`; 0 inside it.
fn box_distance_squared(aabb: &Aabb, point: Vec2) -> f64 {
    let gap = |lo: f32, hi: f32, x: f32| (lo as f64 - x as f64).max(x as f64 - hi as f64).max(0.0);
    let dx = gap(aabb.mins.x, aabb.maxs.x, point.x);
    let dy = gap(aabb.mins.y, aabb.maxs.y, point.y);
    dx * dx + dy * dy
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

/// Most rails a track holds: a generated road of the most tiles has about 16,000.
pub const MAX_RAILS: usize = 100_000;

/// A track: rails, checkpoints in driving order, the start pose and an optional finish line.
pub struct Track {
    rails: Vec<[f64; 4]>,
    checkpoint_lines: Vec<[f64; 4]>,
    checkpoints: Vec<Checkpoint>,
    start: [f64; 3],
    finish: Option<usize>,
    map: RailMap,
    rules: Option<Rules>,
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
        if rails.len() > MAX_RAILS {
            return Err(InputError::new(format!(
                "rails must be at most {MAX_RAILS} segments, got {}",
                rails.len()
            )));
        }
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
        let pairs = overlapping_pairs(&rails);
        if pairs > MAX_OVERLAPS {
            return Err(InputError::new(format!(
                "rails must overlap little: the bounding boxes of {pairs} pairs of rails \
                 overlap, at most {MAX_OVERLAPS} may (building the rail map keeps each pair; \
                 a road's rails touch only their neighbours)"
            )));
        }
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
            rules: None,
        })
    }

    /// This track with `rules` on its road; their lines and paths must lie on the map.
    pub fn with_rules(mut self, rules: Rules) -> Result<Self> {
        let mut points = Vec::new();
        for sign in rules.limits() {
            points.extend([sign.a, sign.b]);
        }
        for line in rules.stop_lines() {
            points.extend([line.a, line.b]);
        }
        for walker in rules.walkers() {
            points.extend([walker.from, walker.to]);
        }
        let values: Vec<f64> = points
            .iter()
            .flat_map(|p| [p.x as f64, p.y as f64])
            .collect();
        require_on_map("rule lines and pedestrian paths", &values)?;
        self.rules = Some(rules);
        Ok(self)
    }

    /// The road's rules, if it has any.
    pub fn rules(&self) -> Option<&Rules> {
        self.rules.as_ref()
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

    /// A track of `rails` with one checkpoint, starting at the origin heading east.
    fn rails_only(rails: Vec<[f64; 4]>) -> Track {
        Track::new(rails, vec![[0.0, 0.0, 0.0, 1.0]], vec![1.0], [0.0; 3], None).unwrap()
    }

    /// The benchmark's staircase road: east 60 m, north 60 m, … (20 pieces), half-width 6 m,
    /// closed at the start.
    pub fn staircase() -> Track {
        let (half, piece) = (6.0, 60.0);
        let mut rails = vec![[-half, -half, -half, half]];
        for k in 0..10 {
            let (x0, y0) = (k as f64 * piece, k as f64 * piece);
            let (x1, y1) = (x0 + piece, y0 + piece);
            rails.push([x0 - half, y0 - half, x1 + half, y0 - half]);
            rails.push([x1 + half, y0 - half, x1 + half, y1 - half]);
            rails.push([x0 - half, y0 + half, x1 - half, y0 + half]);
            rails.push([x1 - half, y0 + half, x1 - half, y1 + half]);
        }
        rails_only(rails)
    }

    /// `n` chords of the arc of radius `r` around `centre` from angle `from` to `to`.
    fn arc(centre: (f64, f64), r: f64, from: f64, to: f64, n: usize) -> Vec<[f64; 4]> {
        let at = |k: usize| {
            let a = from + (to - from) * k as f64 / n as f64;
            (centre.0 + r * a.cos(), centre.1 + r * a.sin())
        };
        (0..n)
            .map(|k| {
                let (p, q) = (at(k), at(k + 1));
                [p.0, p.1, q.0, q.1]
            })
            .collect()
    }

    /// A ring road: rails on circles of radius 40 and 52 m around (100, 100), 48 chords
    /// each; every rail is oblique.
    pub fn ring() -> Track {
        let tau = std::f64::consts::TAU;
        let mut rails = arc((100.0, 100.0), 40.0, 0.0, tau, 48);
        rails.extend(arc((100.0, 100.0), 52.0, 0.0, tau, 48));
        rails_only(rails)
    }

    /// A loop of 60 m tiles laid like the terrain generator's: the boundary cells of a 4 × 3
    /// grid, a 12 m road along the middle of each tile, one rail piece per straight tile
    /// side and, in the corner tiles, 8-chord arcs of radius 24 and 36 m around the tile's
    /// inner corner. Tile borders lie at multiples of 60 m.
    pub fn tile_loop() -> Track {
        let (tile, half) = (60.0, 6.0);
        let (w, h) = (4.0 * tile, 3.0 * tile);
        let mid = tile / 2.0;
        let pi = std::f64::consts::PI;
        let mut rails = Vec::new();
        // Corners: (inner corner point, start angle of the quarter turn).
        let corners = [
            ((tile, tile), pi),
            ((w - tile, tile), 1.5 * pi),
            ((w - tile, h - tile), 0.0),
            ((tile, h - tile), 0.5 * pi),
        ];
        for ((cx, cy), a) in corners {
            for r in [mid - half, mid + half] {
                rails.extend(arc((cx, cy), r, a, a + 0.5 * pi, 8));
            }
        }
        // Straight tiles: bottom and top rows between the corners, then the side columns.
        for k in 1..3 {
            let (x0, x1) = (k as f64 * tile, (k + 1) as f64 * tile);
            for y in [mid - half, mid + half, h - mid - half, h - mid + half] {
                rails.push([x0, y, x1, y]);
            }
        }
        for x in [mid - half, mid + half, w - mid - half, w - mid + half] {
            rails.push([x, tile, x, 2.0 * tile]);
        }
        rails_only(rails)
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
