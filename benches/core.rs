//! Criterion benchmarks of the core: the sensors' rays, one shard step, whole generations.
//!
//! The track is a hand-made zig-zag road (Python owns the terrain generator): 20 straight
//! 60 m pieces joined at right angles, 12 m wide, with a checkpoint every 10 m.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use gacar::car::CarConfig;
use gacar::geometry::Vec2;
use gacar::near_rails::NearRails;
use gacar::network::genome_size;
use gacar::sensors::SensorConfig;
use gacar::shard::{Pose, Shard, REGATHER_DISTANCE};
use gacar::simulator::{Recording, Simulator};
use gacar::track::{Reach, Track};
use rapier2d::math::Pose2;

/// A staircase road: east 60 m, north 60 m, east, north, … (20 pieces), half-width 6 m.
fn staircase() -> Track {
    let (half, piece) = (6.0, 60.0);
    let mut rails = Vec::new();
    let mut lines = Vec::new();
    for k in 0..10 {
        let (x0, y0) = (k as f64 * piece, k as f64 * piece);
        // East piece: from (x0, y0) to (x0 + 60, y0); then north to (x0 + 60, y0 + 60).
        rails.push([x0 - half, y0 - half, x0 + piece + half, y0 - half]);
        rails.push([
            x0 + piece + half,
            y0 - half,
            x0 + piece + half,
            y0 + piece - half,
        ]);
        rails.push([x0 - half, y0 + half, x0 + piece - half, y0 + half]);
        rails.push([
            x0 + piece - half,
            y0 + half,
            x0 + piece - half,
            y0 + piece + half,
        ]);
        for s in 1..6 {
            let x = x0 + 10.0 * s as f64;
            lines.push([x, y0 - half, x, y0 + half]);
        }
        for s in 1..6 {
            let y = y0 + 10.0 * s as f64;
            lines.push([x0 + piece - half, y, x0 + piece + half, y]);
        }
    }
    rails.push([-half, -half, -half, half]);
    let scores = vec![1.0; lines.len()];
    Track::new(rails, lines, scores, [0.0, 0.0, 0.0], None).unwrap()
}

fn random_genomes(n: usize) -> Vec<f32> {
    let g = genome_size(&[6, 5, 2]);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    (0..n * g)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        })
        .collect()
}

fn simulation() -> Simulator {
    Simulator::new(
        Arc::new(staircase()),
        CarConfig::default(),
        SensorConfig::default(),
        &[6, 5, 2],
    )
    .unwrap()
}

/// 1000 poses along the staircase's centre line, heading along the road, each with its
/// near rails gathered up to the margin behind.
fn road_poses(track: &Track, reach: Reach) -> Vec<(Pose2, NearRails)> {
    (0..1000)
        .map(|k| {
            let (piece, t) = (k % 20, ((k * 37) % 60) as f32);
            let corner = 60.0 * (piece / 2) as f32;
            let (position, heading) = if piece % 2 == 0 {
                (Vec2::new(corner + t, corner), 0.0)
            } else {
                (
                    Vec2::new(corner + 60.0, corner + t),
                    std::f32::consts::FRAC_PI_2,
                )
            };
            let mut near = NearRails::default();
            let behind = Vec2::new(heading.cos(), heading.sin()) * (reach.margin * 0.5);
            track
                .rail_map()
                .gather(position - behind, reach.radius, &mut near);
            (Pose2::new(position, heading + 0.01 * (k % 7) as f32), near)
        })
        .collect()
}

fn bench_rays(c: &mut Criterion) {
    let track = staircase();
    let sensors = SensorConfig::default();
    let car = CarConfig::default();
    let half = Vec2::new(car.length / 2.0, car.width / 2.0);
    let poses = road_poses(&track, Reach::new(sensors.range, half, REGATHER_DISTANCE));
    let map = track.rail_map();
    let directions = sensors.directions();
    let mut out = [0.0f32; 5];
    let mut group = c.benchmark_group("5 rays at 1000 poses");
    group.bench_function("whole map (BVH)", |b| {
        let full = map.queries();
        b.iter(|| {
            for (pose, _) in &poses {
                sensors.read_full(&full, pose, &directions, &mut out);
            }
            out
        })
    });
    group.bench_function("near rails", |b| {
        b.iter(|| {
            for (pose, near) in &poses {
                sensors.read(map, near, pose, &directions, &mut out);
            }
            out
        })
    });
    group.finish();
}

fn bench_step(c: &mut Criterion) {
    let track = Arc::new(staircase());
    let n = 1000;
    let starts = vec![
        Pose {
            x: 0.0,
            y: 0.0,
            heading: 0.0
        };
        n
    ];
    let actions: Vec<f32> = (0..n)
        .flat_map(|i| [0.6, (i % 7) as f32 / 7.0 - 0.4])
        .collect();
    c.bench_function("shard step, 1000 cars", |b| {
        b.iter_batched_ref(
            || {
                Shard::new(
                    Arc::clone(&track),
                    CarConfig::default(),
                    SensorConfig::default(),
                    &starts,
                    &vec![u32::MAX; n],
                )
            },
            |shard| shard.step(&actions),
            BatchSize::LargeInput,
        )
    });
}

fn bench_generation(c: &mut Criterion) {
    let sim = simulation();
    let mut group = c.benchmark_group("generation");
    group.sample_size(10);
    for (cars, seconds, threads) in [(75, 15, Some(1)), (75, 15, None), (1000, 30, None)] {
        let genomes = random_genomes(cars);
        let label = format!(
            "{cars} cars, {seconds} s, {} threads",
            threads.map_or("all".to_string(), |t: usize| t.to_string())
        );
        group.bench_function(label, |b| {
            b.iter(|| {
                sim.evaluate(&genomes, seconds * 50, threads, Recording::default())
                    .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_rays, bench_step, bench_generation);
criterion_main!(benches);
