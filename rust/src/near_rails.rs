//! The rails one car can reach ([`NearRails`]), laid out for lane-wise queries.
//!
//! A car's sensors and crash test read its near rails instead of walking the rail map's
//! BVH ([`crate::track`] says why that gives the BVH's answers). The set stores its rails
//! in [`Chunk`]s of [`LANES`] rails, value by value, so that one pass of plain arithmetic
//! tests eight rails at once ([`crate::ray_lanes`]): each rail's leaf box, exactly as
//! the BVH holds it, and the values of its segment that parry's ray cast computes first.

use rapier2d::prelude::*;

use crate::geometry::Vec2;
use crate::track::{Rail, RailMap, Reach};

/// Rails per chunk: eight f32 lanes fill an AVX register (two SSE ones), and the compiler
/// vectorises loops over a lane array.
pub const LANES: usize = 8;

/// One value per lane.
pub type Lanes = [f32; LANES];

/// The lanes `l` for which `test(l)` holds, as a bit mask (bit `l` for lane `l`). Each
/// lane's answer becomes a float's sign and the signs are moved into the mask at once: the
/// compiler makes it the lanes' vector comparisons and one mask move (`movmskps`), where a
/// fold of the lanes' bits took two dozen shuffles and scalar compares (BENCHMARKS.md).
#[inline(always)]
pub fn mask(test: impl Fn(usize) -> bool) -> u32 {
    let signs: Lanes = std::array::from_fn(|l| if test(l) { -1.0 } else { 1.0 });
    sign_bits(&signs)
}

/// The lanes of `values` whose sign bit is set, as a bit mask: SSE's mask move, which
/// every x86-64 CPU has.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn sign_bits(values: &Lanes) -> u32 {
    use std::arch::x86_64::{_mm_loadu_ps, _mm_movemask_ps};
    let (low, high) = values.split_at(LANES / 2);
    // SAFETY: SSE is part of x86-64; each load reads the four floats of its half.
    let (low, high) = unsafe {
        (
            _mm_movemask_ps(_mm_loadu_ps(low.as_ptr())),
            _mm_movemask_ps(_mm_loadu_ps(high.as_ptr())),
        )
    };
    (low | high << (LANES / 2)) as u32
}

/// The lanes of `values` whose sign bit is set, as a bit mask.
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn sign_bits(values: &Lanes) -> u32 {
    (0..LANES).fold(0, |mask, l| {
        mask | (u32::from(values[l].is_sign_negative()) << l)
    })
}

/// The lanes of `values` below `bound`, as a bit mask (bit `l` for lane `l`).
#[inline(always)]
pub fn below(values: &Lanes, bound: f32) -> u32 {
    mask(|l| values[l] < bound)
}

/// The lanes of a bit mask, lowest first.
#[inline(always)]
pub fn lanes_of(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let l = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            l
        })
    })
}

/// The leaf of a lane that holds no rail.
const EMPTY: u32 = u32::MAX;

/// [`LANES`] rails of a set, value by value. A lane holding no rail has an empty box
/// (mins at +∞, maxs at −∞), which no box test accepts, and a zero segment.
#[derive(Clone, Copy, Debug)]
pub struct Chunk {
    /// The rails' BVH leaves.
    pub leaves: [u32; LANES],
    /// Leaf boxes: least x.
    pub min_x: Lanes,
    /// Leaf boxes: least y.
    pub min_y: Lanes,
    /// Leaf boxes: greatest x.
    pub max_x: Lanes,
    /// Leaf boxes: greatest y.
    pub max_y: Lanes,
    /// The segment's first point, x (its own frame).
    pub a_x: Lanes,
    /// The segment's first point, y.
    pub a_y: Lanes,
    /// parry's `Segment::scaled_direction` (`b - a`), x.
    pub dir_x: Lanes,
    /// `b - a`, y.
    pub dir_y: Lanes,
    /// `(b - a).length_squared()`, as parry computes it.
    pub length2: Lanes,
    /// parry's `Segment::normal()`, zero for a degenerate segment, x.
    pub normal_x: Lanes,
    /// The normal, y.
    pub normal_y: Lanes,
}

impl Chunk {
    /// A chunk of empty lanes.
    const EMPTY: Self = Self {
        leaves: [EMPTY; LANES],
        min_x: [f32::INFINITY; LANES],
        min_y: [f32::INFINITY; LANES],
        max_x: [f32::NEG_INFINITY; LANES],
        max_y: [f32::NEG_INFINITY; LANES],
        a_x: [0.0; LANES],
        a_y: [0.0; LANES],
        dir_x: [0.0; LANES],
        dir_y: [0.0; LANES],
        length2: [0.0; LANES],
        normal_x: [0.0; LANES],
        normal_y: [0.0; LANES],
    };

    /// Puts `rail` (BVH leaf `leaf`) in lane `l`.
    fn set(&mut self, l: usize, leaf: u32, rail: &Rail) {
        let (aabb, segment) = (rail.aabb, rail.segment);
        let dir = segment.scaled_direction();
        let normal = segment.normal().unwrap_or(Vec2::ZERO);
        self.leaves[l] = leaf;
        self.min_x[l] = aabb.mins.x;
        self.min_y[l] = aabb.mins.y;
        self.max_x[l] = aabb.maxs.x;
        self.max_y[l] = aabb.maxs.y;
        self.a_x[l] = segment.a.x;
        self.a_y[l] = segment.a.y;
        self.dir_x[l] = dir.x;
        self.dir_y[l] = dir.y;
        self.length2[l] = dir.length_squared();
        self.normal_x[l] = normal.x;
        self.normal_y[l] = normal.y;
    }

    /// The lanes whose leaf box meets `aabb`, as a bit mask: the leaves the BVH's shape
    /// intersection visits (parry's `Aabb::intersects`, the same comparisons), eight boxes
    /// at a time. Empty lanes never meet a box.
    #[inline(always)]
    pub fn overlapping(&self, aabb: &Aabb) -> u32 {
        mask(|l| {
            (self.min_x[l] <= aabb.maxs.x)
                & (self.min_y[l] <= aabb.maxs.y)
                & (self.max_x[l] >= aabb.mins.x)
                & (self.max_y[l] >= aabb.mins.y)
        })
    }
}

/// The rails one car can reach, gathered around a centre by [`RailMap::gather`], in
/// chunks of [`LANES`] (the last one padded with empty lanes).
#[derive(Clone, Debug, Default)]
pub struct NearRails {
    centre: Vec2,
    chunks: Vec<Chunk>,
}

impl NearRails {
    /// Replaces the set with `rails` (leaf, rail), gathered around `centre`.
    pub(crate) fn fill<'a>(&mut self, centre: Vec2, rails: impl Iterator<Item = (u32, &'a Rail)>) {
        self.centre = centre;
        self.chunks.clear();
        for (k, (leaf, rail)) in rails.enumerate() {
            if k % LANES == 0 {
                self.chunks.push(Chunk::EMPTY);
            }
            let last = self.chunks.len() - 1;
            self.chunks[last].set(k % LANES, leaf, rail);
        }
    }

    /// Where the set was gathered.
    pub fn centre(&self) -> Vec2 {
        self.centre
    }

    /// The set's chunks.
    pub fn chunks(&self) -> &[Chunk] {
        &self.chunks
    }

    /// Gathers the set again around `position` unless `position` is within `reach.margin`
    /// of where it was gathered: the refresh rule that keeps every reachable rail in it.
    pub fn follow(&mut self, map: &RailMap, position: Vec2, reach: Reach) {
        if (position - self.centre).length_squared() > reach.margin * reach.margin {
            map.gather(position, reach.radius, self);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    #[test]
    fn a_mask_has_the_bit_of_every_lane_that_passes_and_no_other() {
        let mut rng = TestRng(0x51_7cc1_b727_220a);
        let specials = [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
        ];
        for round in 0..20_000 {
            let values: Lanes = std::array::from_fn(|_| match rng.within(0.0, 8.0) as usize {
                k @ 0..=5 => specials[k],
                _ => rng.within(-2.0, 2.0),
            });
            let bound = match round % 4 {
                0 => 0.0,
                1 => -0.0,
                2 => values[round % LANES],
                _ => rng.within(-2.0, 2.0),
            };
            let want = (0..LANES).fold(0, |m, l| m | (u32::from(values[l] < bound) << l));
            assert_eq!(below(&values, bound), want, "{values:?} < {bound}");
        }
        assert_eq!(mask(|_| true), (1 << LANES) - 1);
        assert_eq!(mask(|l| l % 3 == 0), 0b0100_1001);
        assert_eq!(mask(|_| false), 0);
    }
}
