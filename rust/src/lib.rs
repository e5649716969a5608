//! gacar's simulation core: cars on a rapier2d track, ray sensors, batched MLP and graph (NEAT) drivers.
//!
//! Free of Python so that `cargo test` and `cargo bench` run without it; the bindings in
//! `python/` (feature `python`) are a thin layer over this crate.

pub mod body;
pub mod car;
pub mod cpu;
pub mod crash_lanes;
pub mod episodes;
pub mod error;
pub mod geometry;
pub mod graph;
pub mod imitation;
pub mod near_rails;
pub mod network;
pub mod overlaps;
pub mod ray_lanes;
#[cfg(test)]
mod rule_tests;
pub mod rules;
pub mod sensors;
pub mod shard;
pub mod simulator;
#[cfg(test)]
mod test_rng;
pub mod track;

#[cfg(feature = "python")]
mod python;
