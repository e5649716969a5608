//! parry's two ray tests on the rails of a [`Chunk`]: the slab test of the leaf boxes
//! (`Aabb::cast_local_ray`), for the [`LANES`] rails at once in a branch-free loop the
//! compiler vectorises, and the segment cast (`Segment::cast_local_ray`) of one rail, for
//! the few whose box the ray enters. Both repeat parry's operations in parry's order
//! (Rust never fuses a multiply and an add on its own), so they give the bits parry's
//! calls give. Where parry takes a branch this code does not follow (a ray along an axis
//! for the slab test, parallel or degenerate lines for the segment), the caller asks
//! parry itself.
//!
//! Measured (BENCHMARKS.md): a ray enters few boxes of a chunk, and casting on the
//! entered rails one by one ran faster than a branch-free segment cast over every lane of
//! each chunk entered, and faster than gathering the entered rails into a chunk of their
//! own for one branch-free cast.

use rapier2d::math::Real;
use rapier2d::prelude::*;

use crate::geometry::Vec2;
use crate::near_rails::{Chunk, Lanes, LANES};

/// parry's `DEFAULT_EPSILON`, the bound of its degenerate and parallel cases.
const EPSILON: Real = Real::EPSILON;

/// Largest gap, in units in the last place, at which parry's `ulps_eq!` calls two
/// numbers of the same sign equal (approx's default).
const MAX_ULPS: u32 = 4;

/// `a.max(b)` for numbers that are never NaN (the slab test's), up to the sign of a zero
/// result, which no comparison sees: a plain comparison, cheaper to vectorise.
#[inline(always)]
fn larger(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// `a.min(b)` for numbers that are never NaN, up to the sign of a zero result.
#[inline(always)]
pub fn smaller(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

/// A ray prepared for parry's solid slab test on leaf boxes: its origin and the inverse of
/// its direction (world frame, neither component zero: parry takes another branch then).
pub struct Slabs {
    origin: Vec2,
    inv: Vec2,
}

impl Slabs {
    /// The slab test of `ray`, whose direction has no zero component.
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        Self {
            origin: ray.origin,
            inv: Vec2::new(1.0 / ray.dir.x, 1.0 / ray.dir.y),
        }
    }

    /// The distances at which the ray enters each lane's leaf box before `range`, infinity
    /// where it does not: parry's solid slab test with the same operations in the same
    /// order.
    #[inline(always)]
    pub fn entries(&self, chunk: &Chunk, range: f32) -> Lanes {
        let (o, inv) = (self.origin, self.inv);
        // parry orders each slab's two distances by swapping them: for a positive inverse
        // the near side is the box's min side, for a negative one its max side.
        let (near_x, far_x) = if inv.x > 0.0 {
            (&chunk.min_x, &chunk.max_x)
        } else {
            (&chunk.max_x, &chunk.min_x)
        };
        let (near_y, far_y) = if inv.y > 0.0 {
            (&chunk.min_y, &chunk.max_y)
        } else {
            (&chunk.max_y, &chunk.min_y)
        };
        let mut entries = [f32::INFINITY; LANES];
        for l in 0..LANES {
            let t_min = larger(
                larger(0.0, (near_x[l] - o.x) * inv.x),
                (near_y[l] - o.y) * inv.y,
            );
            let t_max = smaller(
                smaller(range, (far_x[l] - o.x) * inv.x),
                (far_y[l] - o.y) * inv.y,
            );
            entries[l] = if (t_min <= t_max) & (t_min < range) {
                t_min
            } else {
                f32::INFINITY
            };
        }
        entries
    }
}

/// What parry's solid `Segment::cast_local_ray` with the largest time `range` gives for
/// lane `l`'s rail and `ray` in the rails' frame: the hit time, infinity for none; `None`
/// where parry takes a branch this code does not follow, and must cast itself: where it
/// finds the ray's line and the segment's parallel (`closest_points_line_line_
/// parameters_eps`: the denominator at most ε, or its two terms within 4 units in the last
/// place) or the segment (or the ray) no longer than ε squared. The normal's sign test
/// reads the normal the set stored, parry's own.
#[inline(always)]
pub fn segment_hit(chunk: &Chunk, l: usize, ray: &Ray, range: f32) -> Option<f32> {
    let (o, d) = (ray.origin, ray.dir);
    let a = d.length_squared();
    let (dir_x, dir_y, e) = (chunk.dir_x[l], chunk.dir_y[l], chunk.length2[l]);
    let (r_x, r_y) = (o.x - chunk.a_x[l], o.y - chunk.a_y[l]);
    let f = dir_x * r_x + dir_y * r_y;
    let c = d.x * r_x + d.y * r_y;
    let b = d.x * dir_x + d.y * dir_y;
    let ae = a * e;
    let bb = b * b;
    let denom = ae - bb;
    // Both terms are at least +0 here, so their bit patterns are ordered like them, and
    // approx's absolute test (|ae - bb| <= ε) is the first test again.
    let parallel = denom <= EPSILON || ae.to_bits().abs_diff(bb.to_bits()) <= MAX_ULPS;
    if a <= EPSILON || e <= EPSILON || parallel {
        return None;
    }
    let s = (b * f - c * e) / denom;
    let t = (b * s + f) / e;
    let dot = chunk.normal_x[l] * d.x + chunk.normal_y[l] * d.y;
    // parry: `dot > 0` or `dot < 0` (NaN: neither), as `abs() > 0` is.
    let hit = (0.0..=range).contains(&s) && (0.0..=1.0).contains(&t) && dot.abs() > 0.0;
    Some(if hit { s } else { f32::INFINITY })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::near_rails::NearRails;
    use crate::track::Rail;

    /// A xorshift generator: the same rays and rails on every run.
    struct Rng(u64);

    impl Rng {
        /// Uniform in [lo, hi).
        fn within(&mut self, lo: f32, hi: f32) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            lo + (hi - lo) * ((self.0 >> 40) as f32 / (1u64 << 24) as f32)
        }

        /// A point of the square [-60, 60)².
        fn point(&mut self) -> Vec2 {
            Vec2::new(self.within(-60.0, 60.0), self.within(-60.0, 60.0))
        }
    }

    /// Eight rails: random ones, and, one lane each, a rail along the ray, a rail parallel
    /// to it, a rail a few rounding errors from parallel and a rail of one point.
    fn rails(rng: &mut Rng, ray: &Ray) -> Vec<Rail> {
        let along = |from: f32, to: f32, offset: Vec2| {
            (
                ray.origin + ray.dir * from + offset,
                ray.origin + ray.dir * to + offset,
            )
        };
        let tilt = Vec2::new(-ray.dir.y, ray.dir.x) * 1e-7;
        let ends = [
            (rng.point(), rng.point()),
            (rng.point(), rng.point()),
            (rng.point(), rng.point()),
            (rng.point(), rng.point()),
            along(5.0, 9.0, Vec2::ZERO),
            along(2.0, 30.0, Vec2::new(0.5, -0.25)),
            (
                ray.origin + ray.dir * 3.0,
                ray.origin + (ray.dir + tilt) * 20.0 + tilt,
            ),
            {
                let p = rng.point();
                (p, p)
            },
        ];
        ends.iter()
            .map(|&(a, b)| {
                let segment = Segment::new(a, b);
                Rail {
                    segment,
                    pose: Pose2::IDENTITY,
                    aabb: segment.compute_aabb(&Pose2::IDENTITY),
                }
            })
            .collect()
    }

    #[test]
    fn each_lane_gives_parrys_bits_or_asks_parry() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let range = 40.0;
        let (mut asked, mut hit) = (0, 0);
        for _ in 0..20_000 {
            let angle = rng.within(-std::f32::consts::PI, std::f32::consts::PI);
            let ray = Ray::new(rng.point(), Vec2::new(angle.cos(), angle.sin()));
            if ray.dir.x == 0.0 || ray.dir.y == 0.0 {
                continue;
            }
            let rails = rails(&mut rng, &ray);
            let mut near = NearRails::default();
            near.fill(
                ray.origin,
                rails.iter().enumerate().map(|(k, r)| (k as u32, r)),
            );
            let chunk = &near.chunks()[0];
            let entries = Slabs::new(&ray).entries(chunk, range);
            for (l, rail) in rails.iter().enumerate() {
                let entry = rail.aabb.cast_local_ray(&ray, range, true);
                let entry = entry.filter(|&t| t < range).unwrap_or(f32::INFINITY);
                assert_eq!(entries[l].to_bits(), entry.to_bits(), "lane {l} {ray:?}");
                let Some(got) = segment_hit(chunk, l, &ray, range) else {
                    asked += 1;
                    continue;
                };
                let want = rail.segment.cast_local_ray(&ray, range, true);
                let want = want.unwrap_or(f32::INFINITY);
                assert_eq!(got.to_bits(), want.to_bits(), "lane {l} {ray:?}");
                hit += usize::from(want < range);
            }
        }
        // The rail along the ray, the parallel one and the point always ask parry; the
        // near-parallel one now and then.
        assert!(asked > 3 * 19_000, "{asked} asked");
        assert!(hit > 5_000, "{hit} hits");
    }
}
