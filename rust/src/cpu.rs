//! Lane loops compiled for the CPU they run on. The hot lane loops (the rays' casts on a
//! car's near rails, the networks' blocks) have a second copy compiled for AVX2, taken
//! when [`has_avx2`] says the CPU has it: one 8-lane register per lane array, where the
//! portable build uses two 4-lane SSE ones. Each such function is a pair, `f` choosing
//! and `f_avx2` compiled with `#[target_feature(enable = "avx2")]`, around one
//! `#[inline(always)]` body, so that each copy holds the whole loop.
//!
//! The two copies give the same bits: without fast-math flags (Rust never sets them) the
//! compiler only applies value-preserving changes to float arithmetic, whatever the
//! instruction set, and never fuses a multiply and an add. The tests and the golden runs
//! check it on whichever copy the machine takes.

/// Whether this x86-64 CPU has AVX2 (detected once, then a cached load).
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}
