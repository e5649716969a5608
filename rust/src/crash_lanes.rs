//! The crash test's first pass, lane-wise: which rails of a [`Chunk`] lie clearly apart
//! from the car's box, by more than [`band`], so that parry's GJK need not be asked.
//!
//! parry's intersection test of the box and a segment (GJK) has no closed form to repeat
//! lane by lane, but the distance between the two has a lower bound that does: the
//! separation along the box's two axes and the segment's normal (for a box and a segment
//! these are all the axes that can separate them, so the bound is their largest gap). A
//! rail whose bound exceeds the band is apart: GJK, whose tolerance and arithmetic err by
//! far less than the band ([`band`]), answers "no contact" for it too. Every other rail (within
//! the band, touching, or one the lanes cannot judge) goes to GJK, the exact answer; the
//! crash test's result is GJK's. The tests hold the pass to GJK on boxes and segments
//! within and around the band, and the near-rail suites hold the whole crash test to the
//! rail map's.

use rapier2d::prelude::*;

use crate::geometry::Vec2;
use crate::near_rails::{Chunk, LANES};

/// The absolute part of the band (m): a thousand times GJK's absolute tolerance (`10 ε`).
const ABSOLUTE_BAND: f32 = 1e-3;

/// The part of the band per metre of the shapes' extent in the car's frame (the largest
/// point of their Minkowski difference): GJK stops on a relative tolerance, √(10 ε) ≈
/// 1.1e-3, and, for a rail nearly parallel to a side of the box (its worst case), was
/// measured to report contact up to 1.3e-4 of the rail's length away; 4e-3 is thirty
/// times that.
const EXTENT_BAND: f32 = 4e-3;

/// The part of the band per metre of the world coordinates' magnitude: f32 rounds each
/// operation by at most 2⁻²⁴ of its operands (6e-8), and the pass and GJK each take a few
/// operations to place a point in the car's frame; 1e-5 leaves a factor of ten over both.
const WORLD_BAND: f32 = 1e-5;

/// The gap (m) beyond which a rail counts as apart from a car: [`ABSOLUTE_BAND`], plus
/// [`EXTENT_BAND`] of `extent` (the sum of the magnitudes of the rail's end points in the
/// car's frame and of the box's half-extents, at least the largest point of the shapes'
/// Minkowski difference), plus [`WORLD_BAND`] of `world` (the sum of the magnitudes of the
/// car's position, the rail's first point and its direction).
#[inline(always)]
pub fn band(extent: f32, world: f32) -> f32 {
    ABSOLUTE_BAND + EXTENT_BAND * extent + WORLD_BAND * world
}

/// The lanes of `chunk` whose rail lies more than [`band`] apart from a box of
/// half-extents `half` at `pose`, as a bit mask (bit `l` for lane `l`). Empty lanes have a
/// zero segment at the origin and may come out either way: the caller masks them out with
/// the leaf-box test.
#[inline(always)]
pub fn apart(chunk: &Chunk, pose: &Pose2, half: Vec2) -> u32 {
    let (tx, ty) = (pose.translation.x, pose.translation.y);
    let (c, s) = (pose.rotation.re, pose.rotation.im);
    let (hx, hy) = (half.x, half.y);
    let mut mask = 0;
    for l in 0..LANES {
        // The rail in the car's frame: its first point p, its direction e, its normal n.
        let (dx, dy) = (chunk.a_x[l] - tx, chunk.a_y[l] - ty);
        let (px, py) = (c * dx + s * dy, c * dy - s * dx);
        let (ex, ey) = (chunk.dir_x[l], chunk.dir_y[l]);
        let (ex, ey) = (c * ex + s * ey, c * ey - s * ex);
        let (qx, qy) = (px + ex, py + ey);
        let (nx, ny) = (chunk.normal_x[l], chunk.normal_y[l]);
        let (nx, ny) = (c * nx + s * ny, c * ny - s * nx);
        let gap_x = (px.min(qx) - hx).max(-hx - px.max(qx));
        let gap_y = (py.min(qy) - hy).max(-hy - py.max(qy));
        // A degenerate rail has a zero normal: no gap along it.
        let gap_n = (nx * px + ny * py).abs() - (hx * nx.abs() + hy * ny.abs());
        let gap = gap_x.max(gap_y).max(gap_n);
        let extent = px.abs() + py.abs() + qx.abs() + qy.abs() + hx + hy;
        let world = tx.abs()
            + ty.abs()
            + chunk.a_x[l].abs()
            + chunk.a_y[l].abs()
            + chunk.dir_x[l].abs()
            + chunk.dir_y[l].abs();
        mask |= u32::from(gap > band(extent, world)) << l;
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::near_rails::NearRails;
    use crate::test_rng::TestRng;
    use crate::track::Rail;
    use rapier2d::parry::query::{DefaultQueryDispatcher, QueryDispatcher};
    use rapier2d::parry::shape::Cuboid;

    /// GJK's answer, as the crash test asks it.
    fn gjk_touches(pose: &Pose2, shape: &Cuboid, rail: &Rail) -> bool {
        DefaultQueryDispatcher
            .intersection_test(&pose.inv_mul(&rail.pose), shape, &rail.segment)
            .is_ok_and(|hit| hit.intersecting)
    }

    /// A rail of the car's box at `pose`: a random segment whose nearest point to the box
    /// lies `gap` away from a random point of the box's outline (a negative gap: inside),
    /// or one of the cases the lanes must not misjudge: a point rail, a rail along an edge.
    fn rail_near(rng: &mut TestRng, pose: &Pose2, half: Vec2, gap: f32, kind: usize) -> Rail {
        let (c, s) = (pose.rotation.re, pose.rotation.im);
        let world = |x: f32, y: f32| pose.translation + Vec2::new(c * x - s * y, s * x + c * y);
        // A point on the outline and the outward normal of its side.
        let side = (rng.within(0.0, 4.0) as usize).min(3);
        let u = rng.within(-1.0, 1.0);
        let (point, out) = match side {
            0 => (Vec2::new(half.x, u * half.y), Vec2::X),
            1 => (Vec2::new(-half.x, u * half.y), -Vec2::X),
            2 => (Vec2::new(u * half.x, half.y), Vec2::Y),
            _ => (Vec2::new(u * half.x, -half.y), -Vec2::Y),
        };
        let near = point + out * gap;
        let along = Vec2::new(-out.y, out.x);
        let (a, b) = match kind {
            // Along the side, offset by the gap: GJK's worst case, up to 200 m long.
            0 => {
                let reach = [9.0, 40.0, 100.0][(rng.within(0.0, 3.0) as usize).min(2)];
                let ends = (rng.within(0.0, reach), rng.within(0.0, reach));
                (near - along * ends.0, near + along * ends.1)
            }
            // One point.
            1 => (near, near),
            // Tilted, pointing away from the box from its nearest point.
            2 => {
                let tilt = rng.within(-0.9, 0.9);
                (near, near + (out + along * tilt) * rng.within(0.1, 20.0))
            }
            // Anywhere around.
            _ => {
                let far = Vec2::new(rng.within(-8.0, 8.0), rng.within(-8.0, 8.0));
                (near, near + far)
            }
        };
        let segment = Segment::new(world(a.x, a.y), world(b.x, b.y));
        Rail {
            segment,
            pose: Pose2::IDENTITY,
            aabb: segment.compute_aabb(&Pose2::IDENTITY),
        }
    }

    #[test]
    fn rails_judged_apart_are_apart_for_gjk() {
        let mut rng = TestRng(0x853c_49e6_748f_ea9b);
        let half = Vec2::new(2.2, 1.0);
        let shape = Cuboid::new(half);
        let (mut judged, mut touching, mut near_band) = (0, 0, 0);
        for k in 0..200_000 {
            // Coordinates up to the map's bound, as far as the f32 band allows.
            let scale = [10.0, 300.0, 3000.0, 9000.0][k % 4];
            let position = Vec2::new(rng.within(-scale, scale), rng.within(-scale, scale));
            let heading = rng.within(-std::f32::consts::PI, std::f32::consts::PI);
            let pose = Pose2::new(position, heading);
            let gaps: Vec<f32> = (0..LANES)
                .map(|l| match l % 4 {
                    0 => rng.within(-0.5, 0.5),
                    1 => rng.within(-0.25, 0.25),
                    2 => rng.within(0.0, 4.0),
                    _ => rng.within(-1e-4, 1e-4),
                })
                .collect();
            let rails: Vec<Rail> = (0..LANES)
                .map(|l| rail_near(&mut rng, &pose, half, gaps[l], (l / 2 + k) % 4))
                .collect();
            let mut near = NearRails::default();
            near.fill(
                position,
                rails.iter().enumerate().map(|(k, r)| (k as u32, r)),
            );
            let mask = apart(&near.chunks()[0], &pose, half);
            for (l, rail) in rails.iter().enumerate() {
                let touches = gjk_touches(&pose, &shape, rail);
                touching += usize::from(touches);
                if mask >> l & 1 == 1 {
                    assert!(
                        !touches,
                        "lane {l} judged apart, GJK touches: {pose:?} {rail:?}"
                    );
                    judged += 1;
                    near_band += usize::from(gaps[l] < 0.25);
                }
            }
        }
        assert!(judged > 500_000, "{judged} judged apart");
        assert!(touching > 250_000, "{touching} touching");
        assert!(near_band > 50_000, "{near_band} judged near the band");
    }
}
