//! The unit tests' random numbers: one xorshift generator, so that a test draws the same
//! poses, rails and boxes on every run and every machine.

use crate::geometry::Vec2;

/// A xorshift64 generator seeded with its state (any value but 0).
pub struct TestRng(pub u64);

impl TestRng {
    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in [0, 1), on a grid of 2^-24.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn within(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform index below `n`.
    pub fn index(&mut self, n: usize) -> usize {
        ((self.unit() * n as f32) as usize).min(n - 1)
    }

    /// A vector of length `r` in a uniform direction.
    pub fn towards(&mut self, r: f32) -> Vec2 {
        let a = self.within(-std::f32::consts::PI, std::f32::consts::PI);
        Vec2::new(a.cos(), a.sin()) * r
    }
}
