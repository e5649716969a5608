//! parry's two ray tests on the rails of a [`Chunk`]: the slab test of the leaf boxes
//! (`Aabb::cast_local_ray`), for the [`LANES`] rails at once in a branch-free loop the
//! compiler vectorises (rays along an axis included: parry's branch for them is repeated
//! too), and the segment cast (`Segment::cast_local_ray`) of one rail, for the few whose
//! box the ray enters. Both repeat parry's operations in parry's order (Rust never fuses a
//! multiply and an add on its own), so they give the bits parry's calls give. Where parry
//! takes a branch this code does not follow (parallel or degenerate lines for the
//! segment), the caller asks parry itself.
//!
//! Measured (BENCHMARKS.md): a ray enters few boxes of a chunk, and casting on the
//! entered rails one by one ran faster than a branch-free segment cast over every lane of
//! each chunk entered, and faster than gathering the entered rails into a chunk of their
//! own for one branch-free cast, whether one ray's or, in the third pass, those of all a
//! car's rays (about one per ray, so a car's fill most of a chunk).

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

/// A chunk's leaf boxes seen from a ray origin: each side's coordinate minus the origin's,
/// the differences parry's slab test takes first. Computed once per chunk for all the rays
/// of a car, which share their origin.
pub struct Offsets {
    min_x: Lanes,
    min_y: Lanes,
    max_x: Lanes,
    max_y: Lanes,
}

impl Offsets {
    /// The boxes of `chunk` seen from `origin`.
    #[inline(always)]
    pub fn new(chunk: &Chunk, origin: Vec2) -> Self {
        let from = |side: &Lanes, o: f32| std::array::from_fn(|l| side[l] - o);
        Self {
            min_x: from(&chunk.min_x, origin.x),
            min_y: from(&chunk.min_y, origin.y),
            max_x: from(&chunk.max_x, origin.x),
            max_y: from(&chunk.max_y, origin.y),
        }
    }
}

/// A ray prepared for parry's solid slab test on leaf boxes: the inverse of its direction
/// (world frame), or, for a direction along an axis, which one (parry takes another branch
/// then: the box's slab of the other axis must hold the origin).
#[derive(Clone, Copy, Debug)]
pub enum Slabs {
    /// Neither component zero.
    Oblique(Vec2),
    /// `dir.x` zero: the inverse of `dir.y`.
    AlongY(f32),
    /// `dir.y` zero: the inverse of `dir.x`.
    AlongX(f32),
}

/// parry's slab of one axis for the rays of positive (`inv > 0`) or negative inverse
/// direction: the lane values of its near and far sides, as parry orders each slab's two
/// distances by swapping them (for a positive inverse the near side is the box's min side,
/// for a negative one its max side).
#[inline(always)]
fn sides<'a>(inv: f32, min: &'a Lanes, max: &'a Lanes) -> (&'a Lanes, &'a Lanes) {
    if inv > 0.0 {
        (min, max)
    } else {
        (max, min)
    }
}

impl Slabs {
    /// The slab test of `ray`.
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir;
        if d.x == 0.0 {
            Self::AlongY(1.0 / d.y)
        } else if d.y == 0.0 {
            Self::AlongX(1.0 / d.x)
        } else {
            Self::Oblique(Vec2::new(1.0 / d.x, 1.0 / d.y))
        }
    }

    /// The distances at which the ray enters each lane's leaf box before `range`, infinity
    /// where it does not: parry's solid slab test with the same operations in the same
    /// order, on the boxes' `offsets` from the ray's origin. Along an axis, parry refuses a
    /// box whose slab of the other axis leaves out the origin (`origin < min` or `origin >
    /// max`, which for floats are `min - origin > 0` and `max - origin < 0`: a difference
    /// of two floats is zero only when they are equal).
    #[inline(always)]
    pub fn entries(&self, offsets: &Offsets, range: f32) -> Lanes {
        let o = offsets;
        let mut entries = [f32::INFINITY; LANES];
        let accept = |t_min: f32, t_max: f32, holds: bool| {
            if (t_min <= t_max) & (t_min < range) & holds {
                t_min
            } else {
                f32::INFINITY
            }
        };
        match *self {
            Self::Oblique(inv) => {
                let (near_x, far_x) = sides(inv.x, &o.min_x, &o.max_x);
                let (near_y, far_y) = sides(inv.y, &o.min_y, &o.max_y);
                for l in 0..LANES {
                    let t_min = larger(larger(0.0, near_x[l] * inv.x), near_y[l] * inv.y);
                    let t_max = smaller(smaller(range, far_x[l] * inv.x), far_y[l] * inv.y);
                    entries[l] = accept(t_min, t_max, true);
                }
            }
            Self::AlongY(inv) => {
                let (near, far) = sides(inv, &o.min_y, &o.max_y);
                for l in 0..LANES {
                    let holds = (o.min_x[l] <= 0.0) & (o.max_x[l] >= 0.0);
                    let t_min = larger(0.0, near[l] * inv);
                    let t_max = smaller(range, far[l] * inv);
                    entries[l] = accept(t_min, t_max, holds);
                }
            }
            Self::AlongX(inv) => {
                let (near, far) = sides(inv, &o.min_x, &o.max_x);
                for l in 0..LANES {
                    let holds = (o.min_y[l] <= 0.0) & (o.max_y[l] >= 0.0);
                    let t_min = larger(0.0, near[l] * inv);
                    let t_max = smaller(range, far[l] * inv);
                    entries[l] = accept(t_min, t_max, holds);
                }
            }
        }
        entries
    }
}

/// Half the least positive f32 (2⁻¹⁵⁰): a quotient of smaller magnitude rounds to zero.
const HALF_LEAST: f64 = f32::from_bits(1) as f64 / 2.0;

/// Half a unit in the last place of 1 (2⁻²⁴): a quotient up to `1 + HALF_ULP` rounds to 1.
const HALF_ULP: f64 = f32::EPSILON as f64 / 2.0;

/// Whether the f32 quotient `numerator / denominator` (a positive denominator) lies in
/// [0, 1], as parry tests its segment parameter `t`, without the division: the correctly
/// rounded quotient (ties to even) is at least zero (−0 included) exactly when the true one
/// is at least −2⁻¹⁵⁰, and at most 1 exactly when the true one is at most 1 + 2⁻²⁴. Both
/// bounds times the denominator are exact in f64 (at most 48 significant bits), and so are
/// the comparisons; NaN and infinite numerators fail both, as their quotients fail parry's.
#[inline(always)]
fn quotient_within_unit(numerator: f32, denominator: f32) -> bool {
    let (n, d) = (f64::from(numerator), f64::from(denominator));
    (n >= -d * HALF_LEAST) & (n <= d * (1.0 + HALF_ULP))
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
    let t_on_segment = quotient_within_unit(b * s + f, e);
    let dot = chunk.normal_x[l] * d.x + chunk.normal_y[l] * d.y;
    // parry: `dot > 0` or `dot < 0` (NaN: neither), as `abs() > 0` is.
    let hit = (0.0..=range).contains(&s) && t_on_segment && dot.abs() > 0.0;
    Some(if hit { s } else { f32::INFINITY })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::near_rails::NearRails;
    use crate::test_rng::TestRng;
    use crate::track::Rail;

    /// A point of the square [-60, 60)².
    fn point(rng: &mut TestRng) -> Vec2 {
        Vec2::new(rng.within(-60.0, 60.0), rng.within(-60.0, 60.0))
    }

    /// Eight rails: random ones, and, one lane each, a rail along the ray, a rail parallel
    /// to it, a rail a few rounding errors from parallel and a rail of one point.
    fn rails(rng: &mut TestRng, ray: &Ray) -> Vec<Rail> {
        let along = |from: f32, to: f32, offset: Vec2| {
            (
                ray.origin + ray.dir * from + offset,
                ray.origin + ray.dir * to + offset,
            )
        };
        let tilt = Vec2::new(-ray.dir.y, ray.dir.x) * 1e-7;
        let ends = [
            (point(rng), point(rng)),
            (point(rng), point(rng)),
            (point(rng), point(rng)),
            (point(rng), point(rng)),
            along(5.0, 9.0, Vec2::ZERO),
            along(2.0, 30.0, Vec2::new(0.5, -0.25)),
            (
                ray.origin + ray.dir * 3.0,
                ray.origin + (ray.dir + tilt) * 20.0 + tilt,
            ),
            {
                let p = point(rng);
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
    fn the_unit_test_of_a_quotient_is_the_divisions() {
        let mut rng = TestRng(0x9e37_79b9_7f4a_7c15);
        let divide = |n: f32, d: f32| (0.0..=1.0).contains(&(n / d));
        let mut cases = vec![
            (f32::NAN, 1.0),
            (f32::INFINITY, 2.0),
            (f32::NEG_INFINITY, 2.0),
        ];
        for _ in 0..200_000 {
            let d = rng.within(1e-7, 4000.0);
            // Around the bounds: 0, the tiny negatives that round to -0, d and just beyond.
            let tiny = f32::from_bits(1);
            let n = match rng.within(0.0, 6.0) as usize {
                0 => rng.within(-2.0, 2.0) * d,
                1 => -tiny * rng.within(0.0, 3.0) * (d / 2.0).max(1.0),
                2 => f32::from_bits((d.to_bits() as i64 + rng.within(-4.0, 4.0) as i64) as u32),
                3 => d * (1.0 + f32::EPSILON * rng.within(-2.0, 2.0)),
                4 => -f32::from_bits(rng.within(0.0, 64.0) as u32),
                _ => rng.within(-1.0, 1.0) * tiny * 1e3,
            };
            cases.push((n, d));
        }
        // Denominators whose halves of the least float are exactly representable.
        cases.extend([
            (-f32::from_bits(1), 1.0),
            (-f32::from_bits(1), 0.5),
            (2.0, 2.0),
        ]);
        cases.extend([(1.0 + f32::EPSILON / 2.0, 1.0), (1.0 + f32::EPSILON, 1.0)]);
        let (mut inside, mut outside) = (0, 0);
        for (n, d) in cases {
            let want = divide(n, d);
            assert_eq!(quotient_within_unit(n, d), want, "{n:e} / {d:e}");
            inside += usize::from(want);
            outside += usize::from(!want);
        }
        assert!(
            inside > 50_000 && outside > 50_000,
            "{inside} in, {outside} out"
        );
    }

    #[test]
    fn each_lane_gives_parrys_bits_or_asks_parry() {
        let mut rng = TestRng(0x2545_f491_4f6c_dd1d);
        let range = 40.0;
        let (mut asked, mut hit, mut axis) = (0, 0, 0);
        for _ in 0..20_000 {
            let angle = rng.within(-std::f32::consts::PI, std::f32::consts::PI);
            // One ray in eight along an axis, where parry's slab test takes its other branch.
            let dir = match rng.within(0.0, 16.0) as usize {
                0 => Vec2::new(0.0, 1.0),
                1 => Vec2::new(-1.0, 0.0),
                _ => Vec2::new(angle.cos(), angle.sin()),
            };
            let ray = Ray::new(point(&mut rng), dir);
            axis += usize::from(dir.x == 0.0 || dir.y == 0.0);
            let rails = rails(&mut rng, &ray);
            let mut near = NearRails::default();
            near.fill(
                ray.origin,
                rails.iter().enumerate().map(|(k, r)| (k as u32, r)),
            );
            let chunk = &near.chunks()[0];
            let offsets = Offsets::new(chunk, ray.origin);
            let entries = Slabs::new(&ray).entries(&offsets, range);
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
        assert!(axis > 2_000, "{axis} rays along an axis");
        assert!(hit > 5_000, "{hit} hits");
    }
}
