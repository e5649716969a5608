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

/// The lanes of `values` below `bound`, as a bit mask (bit `l` for lane `l`): the compiler
/// makes it one vector compare and a mask move.
#[inline(always)]
pub fn below(values: &Lanes, bound: f32) -> u32 {
    (0..LANES).fold(0, |mask, l| mask | (u32::from(values[l] < bound) << l))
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
        let mut meets = 0;
        for l in 0..LANES {
            let meet = (self.min_x[l] <= aabb.maxs.x)
                & (self.min_y[l] <= aabb.maxs.y)
                & (self.max_x[l] >= aabb.mins.x)
                & (self.max_y[l] >= aabb.mins.y);
            meets |= u32::from(meet) << l;
        }
        meets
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
