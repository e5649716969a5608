//! Whole generations in one call: a population of networks (or of recorded outputs) drives
//! the track, split into shards that run on a rayon pool and are merged in shard order.

use std::sync::{Arc, Mutex};

use rayon::prelude::*;

use crate::car::{code, CarConfig, COMMAND_LEVELS};
use crate::error::{InputError, Result};
use crate::graph::Graphs;
use crate::network::{Brains, Mlp};
use crate::sensors::SensorConfig;
use crate::shard::{Measurement, Shard, Status};
use crate::track::Track;

/// What to keep of each car's run besides its measurement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Recording {
    /// Keep the pose `(x, y, heading)` at the start, every this many steps, and at the end.
    pub pose_every: Option<u32>,
    /// Keep every step's (throttle, steer).
    pub outputs: bool,
    /// With the poses, keep the sensor ray lengths (m) seen from each.
    pub rays: bool,
}

/// One car's run.
#[derive(Clone, Debug)]
pub struct CarRun {
    /// Its measurement.
    pub measurement: Measurement,
    /// Recorded poses, flattened `(x, y, heading)` triples (empty unless asked for).
    pub poses: Vec<f32>,
    /// Recorded outputs as the codes of the commands the car acted on ([`code`]),
    /// flattened `(throttle, steer)` pairs (empty unless asked for).
    pub outputs: Vec<i8>,
    /// Ray lengths at each recorded pose, flattened (empty unless asked for).
    pub rays: Vec<f32>,
}

/// A population of networks, one car each: what [`evaluate_panel`] drives.
#[derive(Clone, Copy, Debug)]
pub enum Population<'a> {
    /// Genome rows of a `(P, G)` population of the simulator's MLP.
    Genomes(&'a [f32]),
    /// Graph networks (NEAT's), one per car.
    Graphs(&'a Graphs),
}

/// How the cars of a shard choose their actions.
#[derive(Clone, Copy)]
enum Drivers<'a> {
    /// Genome rows of a `(P, G)` population, run through the network.
    Networks(&'a [f32]),
    /// Graph networks, car `i` running graph `i`.
    Graphs(&'a Graphs),
    /// Recorded outputs, `steps` (throttle, steer) pairs of [`code`]s per car.
    Replay { codes: &'a [i8], steps: usize },
}

/// [`Drivers`] as a shard runs them: the networks of its cars, laid out in lanes.
enum Pilots<'a> {
    /// The shard's networks.
    Networks(Brains),
    /// The whole population's graphs (the shard's car `i` runs graph `first + i`), with
    /// scratch slots.
    Graphs { graphs: &'a Graphs, slots: Vec<f32> },
    /// Recorded outputs, as in [`Drivers::Replay`].
    Replay { codes: &'a [i8], steps: usize },
}

impl Pilots<'_> {
    /// Retires the networks ([`Brains::retire`]) of the cars of `cars` that no longer run
    /// or are parked ([`Shard::parked`]): a parked car senses what it sensed, so its
    /// network would give the commands it gave, which it keeps; it stays parked until it
    /// stops.
    fn retire_idle(&mut self, shard: &Shard, cars: impl Iterator<Item = usize>) {
        if let Self::Networks(brains) = self {
            let idle = |&i: &usize| shard.status(i) != Status::Running || shard.parked(i);
            for i in cars.filter(idle) {
                brains.retire(i);
            }
        }
    }
}

/// A track with car, sensor and network settings: evaluates populations on it.
pub struct Simulator {
    track: Arc<Track>,
    car: CarConfig,
    sensors: SensorConfig,
    network: Mlp,
    /// The pool of the last explicit thread count, kept so that a trainer asking for
    /// the same count every generation does not start threads every generation.
    pool: Mutex<Option<(usize, Arc<rayon::ThreadPool>)>>,
}

/// Shards per thread: enough that a thread with long-lived cars does not hold up the
/// others, few enough that each shard's fixed cost per step stays small.
const SHARDS_PER_THREAD: usize = 4;
/// Bounds on the cars of one shard.
const SHARD_CARS: std::ops::RangeInclusive<usize> = 4..=64;

impl Simulator {
    /// Checks the settings against each other: the network must read one input per ray
    /// plus the speed and give two outputs.
    pub fn new(
        track: Arc<Track>,
        car: CarConfig,
        sensors: SensorConfig,
        layers: &[usize],
    ) -> Result<Self> {
        car.validate()?;
        sensors.validate()?;
        let network = Mlp::new(layers)?;
        if network.inputs() != sensors.inputs() {
            return Err(InputError::new(format!(
                "layers must start with {} inputs ({} rays + speed), got {layers:?}",
                sensors.inputs(),
                sensors.angles.len()
            )));
        }
        if network.outputs() != 2 {
            return Err(InputError::new(format!(
                "layers must end with 2 outputs (throttle, steer), got {layers:?}"
            )));
        }
        Ok(Self {
            track,
            car,
            sensors,
            network,
            pool: Mutex::new(None),
        })
    }

    /// A pool of `n` threads, reused while the count stays the same.
    fn pool(&self, n: usize) -> Result<Arc<rayon::ThreadPool>> {
        let mut cached = self
            .pool
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some((size, pool)) = cached.as_ref() {
            if *size == n {
                return Ok(Arc::clone(pool));
            }
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Arc::new)
            .map_err(|e| InputError::new(format!("cannot start {n} threads: {e}")))?;
        *cached = Some((n, Arc::clone(&pool)));
        Ok(pool)
    }

    /// The sensor settings.
    pub fn sensors(&self) -> &SensorConfig {
        &self.sensors
    }

    /// The network shape.
    pub fn network(&self) -> &Mlp {
        &self.network
    }

    /// Runs every genome (rows of `genomes`, `genome_size` values each, all finite) for at
    /// most `max_steps` steps, on `threads` threads (`None`: all cores).
    pub fn evaluate(
        &self,
        genomes: &[f32],
        max_steps: u32,
        threads: Option<usize>,
        recording: Recording,
    ) -> Result<Vec<CarRun>> {
        self.check_genomes(genomes)?;
        let limits = vec![max_steps; genomes.len() / self.network.genome_size()];
        self.run(Drivers::Networks(genomes), &limits, threads, recording)
    }

    /// Runs every graph of `graphs` (car `i` driven by graph `i`) for at most `max_steps`
    /// steps, on `threads` threads (`None`: all cores), exactly as [`Self::evaluate`]
    /// runs genomes.
    pub fn evaluate_graphs(
        &self,
        graphs: &Graphs,
        max_steps: u32,
        threads: Option<usize>,
        recording: Recording,
    ) -> Result<Vec<CarRun>> {
        self.check_graphs(graphs)?;
        let limits = vec![max_steps; graphs.len()];
        self.run(Drivers::Graphs(graphs), &limits, threads, recording)
    }

    /// Refuses graphs that do not read one input per ray plus the speed and give two
    /// outputs.
    fn check_graphs(&self, graphs: &Graphs) -> Result<()> {
        if graphs.inputs() != self.sensors.inputs() || graphs.outputs() != 2 {
            return Err(InputError::new(format!(
                "graphs must have {} inputs ({} rays + speed) and 2 outputs (throttle, steer), \
                 got {} and {}",
                self.sensors.inputs(),
                self.sensors.angles.len(),
                graphs.inputs(),
                graphs.outputs()
            )));
        }
        Ok(())
    }

    /// Refuses genomes that are not whole rows of finite values for this network.
    fn check_genomes(&self, genomes: &[f32]) -> Result<()> {
        let g = self.network.genome_size();
        if genomes.len() % g != 0 {
            return Err(InputError::new(format!(
                "genomes must have {g} values per row for layers {:?}",
                self.network.layers()
            )));
        }
        if let Some(i) = genomes.iter().position(|w| !w.is_finite()) {
            return Err(InputError::new(format!(
                "genomes must be finite: genome {} has {} at gene {}",
                i / g,
                genomes[i],
                i % g
            )));
        }
        Ok(())
    }

    /// Drives cars from recorded outputs instead of networks, the paper's replay: `codes`
    /// holds `steps` (throttle, steer) pairs of command [`code`]s per car, car `i` using
    /// the first `lengths[i]`. Fed the outputs an evaluation recorded, it reproduces that
    /// evaluation bit for bit.
    pub fn drive(
        &self,
        codes: &[i8],
        steps: usize,
        lengths: &[u32],
        threads: Option<usize>,
        recording: Recording,
    ) -> Result<Vec<CarRun>> {
        if codes.len() != lengths.len() * steps * 2 {
            return Err(InputError::new(format!(
                "outputs must have shape (cars, steps, 2) = ({}, {steps}, 2)",
                lengths.len()
            )));
        }
        if let Some(i) = lengths.iter().position(|&n| n as usize > steps) {
            return Err(InputError::new(format!(
                "lengths must be at most the {steps} recorded steps, car {i} has {}",
                lengths[i]
            )));
        }
        let levels = COMMAND_LEVELS as i8;
        if let Some(j) = codes.iter().position(|&c| !(-levels..=levels).contains(&c)) {
            return Err(InputError::new(format!(
                "outputs must be command codes from -{levels} to {levels}: car {} step {} has {}",
                j / (2 * steps),
                j % (2 * steps) / 2,
                codes[j]
            )));
        }
        self.run(
            Drivers::Replay { codes, steps },
            lengths,
            threads,
            recording,
        )
    }

    fn run(
        &self,
        drivers: Drivers<'_>,
        limits: &[u32],
        threads: Option<usize>,
        recording: Recording,
    ) -> Result<Vec<CarRun>> {
        let mut runs = run_jobs(&[(self, drivers, limits)], threads, recording)?;
        Ok(runs.pop().unwrap_or_default())
    }

    /// Runs cars `first .. first + limits.len()` in a shard of their own.
    fn run_shard(
        &self,
        drivers: Drivers<'_>,
        first: usize,
        limits: &[u32],
        recording: Recording,
    ) -> Vec<CarRun> {
        let n = limits.len();
        let mut shard = Shard::new(
            Arc::clone(&self.track),
            self.car.clone(),
            self.sensors.clone(),
            &vec![self.track.start_pose(); n],
            limits,
        );
        let g = self.network.genome_size();
        let mut pilots = match drivers {
            Drivers::Networks(genomes) => {
                Pilots::Networks(self.network.brains(&genomes[first * g..], n))
            }
            Drivers::Graphs(graphs) => Pilots::Graphs {
                graphs,
                slots: Vec::new(),
            },
            Drivers::Replay { codes, steps } => Pilots::Replay { codes, steps },
        };
        pilots.retire_idle(&shard, 0..n);
        let mut runs: Vec<CarRun> = (0..n)
            .map(|_| CarRun {
                measurement: shard.measurement(0),
                poses: Vec::new(),
                outputs: Vec::new(),
                rays: Vec::new(),
            })
            .collect();
        if recording.pose_every.is_some() {
            for (i, run) in runs.iter_mut().enumerate() {
                record_pose(run, &mut shard, i, recording.rays);
            }
        }
        let n_in = shard.inputs();
        let mut running = Vec::with_capacity(n);
        let mut inputs = vec![0.0f32; n_in];
        let mut actions = vec![0.0f32; n * 2];
        let mut step = 0usize;
        let mut asked = Vec::with_capacity(n);
        loop {
            shard.running(&mut running);
            if running.is_empty() {
                break;
            }
            // A parked car keeps the commands it has: its driver would give them again.
            asked.clear();
            asked.extend(running.iter().copied().filter(|&i| !shard.parked(i)));
            match &mut pilots {
                Pilots::Networks(brains) => {
                    for &i in &asked {
                        shard.observe(i, &mut inputs);
                        brains.set_inputs(i, &inputs);
                    }
                    brains.forward();
                    for &i in &asked {
                        actions[2 * i] = brains.output(i, 0);
                        actions[2 * i + 1] = brains.output(i, 1);
                    }
                }
                Pilots::Graphs { graphs, slots } => {
                    for &i in &asked {
                        shard.observe(i, &mut inputs);
                        graphs.run(first + i, &inputs, slots, &mut actions[2 * i..2 * i + 2]);
                    }
                }
                &mut Pilots::Replay { codes, steps } => {
                    for &i in &running {
                        let at = ((first + i) * steps + step) * 2;
                        for k in 0..2 {
                            actions[2 * i + k] = codes[at + k] as f32 / COMMAND_LEVELS;
                        }
                    }
                }
            }
            if recording.outputs {
                for &i in &running {
                    let acted = [code(actions[2 * i]), code(actions[2 * i + 1])];
                    runs[i].outputs.extend_from_slice(&acted);
                }
            }
            shard.step(&actions);
            pilots.retire_idle(&shard, running.iter().copied());
            step += 1;
            if let Some(every) = recording.pose_every {
                for &i in &running {
                    let done = shard.status(i) != Status::Running;
                    if done || step % every as usize == 0 {
                        record_pose(&mut runs[i], &mut shard, i, recording.rays);
                    }
                }
            }
        }
        for (i, run) in runs.iter_mut().enumerate() {
            run.measurement = shard.measurement(i);
        }
        runs
    }
}

/// Evaluates one population (genomes or graphs) on every simulation of `panel` (one track
/// each) in one pass over the thread pool: the shards of all tracks are run together, so
/// a panel of K tracks keeps every core busy even when the population alone is small.
/// Returns one list of runs per simulation, in panel order, each in population order;
/// every simulation must take the population (for genomes: the same layers). The result
/// of each (track, network) pair is the one [`Simulator::evaluate`] (or
/// [`Simulator::evaluate_graphs`]) gives for it alone.
pub fn evaluate_panel(
    panel: &[&Simulator],
    population: Population<'_>,
    max_steps: u32,
    threads: Option<usize>,
    recording: Recording,
) -> Result<Vec<Vec<CarRun>>> {
    let Some(first) = panel.first() else {
        return Err(InputError::new("a panel needs at least one track"));
    };
    let (drivers, cars) = match population {
        Population::Genomes(genomes) => {
            for sim in panel {
                if sim.network.layers() != first.network.layers() {
                    return Err(InputError::new(format!(
                        "every simulation of a panel must have the same layers, got {:?} and {:?}",
                        first.network.layers(),
                        sim.network.layers()
                    )));
                }
            }
            first.check_genomes(genomes)?;
            let cars = genomes.len() / first.network.genome_size();
            (Drivers::Networks(genomes), cars)
        }
        Population::Graphs(graphs) => {
            for sim in panel {
                sim.check_graphs(graphs)?;
            }
            (Drivers::Graphs(graphs), graphs.len())
        }
    };
    let limits = vec![max_steps; cars];
    let jobs: Vec<_> = panel
        .iter()
        .map(|&sim| (sim, drivers, limits.as_slice()))
        .collect();
    run_jobs(&jobs, threads, recording)
}

/// Runs every job (a simulation, its drivers and the step limit of each car), split into
/// shards sized by the total number of cars and the thread count, on one pass over the
/// pool; results are merged in job order, then shard order, never in completion order.
fn run_jobs(
    jobs: &[(&Simulator, Drivers<'_>, &[u32])],
    threads: Option<usize>,
    recording: Recording,
) -> Result<Vec<Vec<CarRun>>> {
    if recording.pose_every == Some(0) {
        return Err(InputError::new(
            "pose_every must be a whole number of steps >= 1",
        ));
    }
    if recording.rays && recording.pose_every.is_none() {
        return Err(InputError::new(
            "rays are recorded with the poses: set pose_every",
        ));
    }
    let Some(&(owner, _, _)) = jobs.first() else {
        return Ok(Vec::new());
    };
    // Results never depend on the sharding: a car's arithmetic reads no other car.
    let workers = threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let cars: usize = jobs.iter().map(|(_, _, limits)| limits.len()).sum();
    let per_shard = cars
        .div_ceil(SHARDS_PER_THREAD * workers)
        .clamp(*SHARD_CARS.start(), *SHARD_CARS.end());
    let shards: Vec<(usize, usize, &[u32])> = jobs
        .iter()
        .enumerate()
        .flat_map(|(j, (_, _, limits))| {
            limits
                .chunks(per_shard)
                .enumerate()
                .map(move |(k, chunk)| (j, k * per_shard, chunk))
        })
        .collect();
    let run_shard = |&(j, first, limits): &(usize, usize, &[u32])| {
        let (sim, drivers, _) = jobs[j];
        (j, sim.run_shard(drivers, first, limits, recording))
    };
    let runs: Vec<(usize, Vec<CarRun>)> = match threads {
        Some(0) => {
            return Err(InputError::new(
                "threads must be >= 1, or None for all cores",
            ));
        }
        Some(1) => shards.iter().map(run_shard).collect(),
        None => shards.par_iter().map(run_shard).collect(),
        Some(n) => owner
            .pool(n)?
            .install(|| shards.par_iter().map(run_shard).collect()),
    };
    let mut merged: Vec<Vec<CarRun>> = jobs
        .iter()
        .map(|(_, _, limits)| Vec::with_capacity(limits.len()))
        .collect();
    for (j, shard) in runs {
        merged[j].extend(shard);
    }
    Ok(merged)
}

/// Appends car `i`'s pose (and, with `rays`, its ray lengths) to its run.
fn record_pose(run: &mut CarRun, shard: &mut Shard, i: usize, rays: bool) {
    let pose = shard.pose(i);
    run.poses.extend_from_slice(&[pose.x, pose.y, pose.heading]);
    if rays {
        let at = run.rays.len();
        run.rays.resize(at + shard.rays(), 0.0);
        shard.ray_lengths(i, &mut run.rays[at..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::genome_size;
    use crate::track::tests::corridor;

    fn simulation() -> Simulator {
        Simulator::new(
            Arc::new(corridor(300.0)),
            CarConfig::default(),
            SensorConfig::default(),
            &[6, 5, 2],
        )
        .unwrap()
    }

    fn genomes(n: usize) -> Vec<f32> {
        let g = genome_size(&[6, 5, 2]);
        (0..n * g)
            .map(|i| (((i * 7919) % 2003) as f32 / 1001.5) - 1.0)
            .collect()
    }

    fn same(a: &[CarRun], b: &[CarRun]) -> bool {
        a.len() == b.len()
            && a.iter().zip(b).all(|(x, y)| {
                x.measurement.same_bits(&y.measurement)
                    && x.poses == y.poses
                    && x.outputs == y.outputs
                    && x.rays == y.rays
            })
    }

    #[test]
    fn results_do_not_depend_on_threads() {
        let sim = simulation();
        let pop = genomes(70);
        let rec = Recording {
            pose_every: Some(5),
            outputs: true,
            rays: true,
        };
        let one = sim.evaluate(&pop, 500, Some(1), rec).unwrap();
        let three = sim.evaluate(&pop, 500, Some(3), rec).unwrap();
        assert!(same(&one, &three));
    }

    /// `n` graphs of 6 inputs, one tanh hidden node and 2 outputs, all different.
    fn graphs(n: usize) -> Graphs {
        use crate::graph::{GraphSpec, NodeSpec};
        let node = |activation: &str, bias: f64, links: Vec<(i64, f64)>| NodeSpec {
            activation: activation.into(),
            aggregation: "sum".into(),
            bias,
            response: 1.0,
            links,
        };
        let specs: Vec<GraphSpec> = (0..n)
            .map(|g| {
                let w = |k: usize| (((g * 31 + k * 17) % 41) as f64 / 20.0) - 1.0;
                GraphSpec {
                    nodes: vec![
                        node("relu", w(0), (0..6).map(|k| (k as i64, w(k + 1))).collect()),
                        node("sigmoid", w(7), vec![(6, w(8)), (5, w(9))]),
                        node("tanh", w(10), vec![(0, w(11)), (4, w(12)), (6, w(13))]),
                    ],
                    outputs: vec![7, 8],
                }
            })
            .collect();
        Graphs::new(6, 2, &specs).unwrap()
    }

    #[test]
    fn graph_results_do_not_depend_on_threads_nor_the_panel() {
        let sim = simulation();
        let pop = graphs(70);
        let rec = Recording {
            pose_every: Some(5),
            outputs: true,
            rays: false,
        };
        let one = sim.evaluate_graphs(&pop, 500, Some(1), rec).unwrap();
        let three = sim.evaluate_graphs(&pop, 500, Some(3), rec).unwrap();
        assert!(same(&one, &three));
        let panel = evaluate_panel(&[&sim], Population::Graphs(&pop), 500, Some(2), rec).unwrap();
        assert!(same(&panel[0], &one));
        // The graphs differ, and so do the runs.
        assert!(one.iter().any(|r| r.outputs != one[0].outputs));
        let wrong = Graphs::new(5, 2, &[]).unwrap();
        let err = sim.evaluate_graphs(&wrong, 10, None, rec).unwrap_err();
        assert!(err.0.contains("6 inputs"), "{err}");
    }

    #[test]
    fn replaying_outputs_reproduces_the_run() {
        let sim = simulation();
        let pop = genomes(20);
        let rec = Recording {
            pose_every: Some(1),
            outputs: true,
            rays: false,
        };
        let runs = sim.evaluate(&pop, 400, None, rec).unwrap();
        let steps = runs.iter().map(|r| r.outputs.len() / 2).max().unwrap();
        let mut codes = vec![0i8; runs.len() * steps * 2];
        let mut lengths = Vec::new();
        for (i, r) in runs.iter().enumerate() {
            codes[i * steps * 2..i * steps * 2 + r.outputs.len()].copy_from_slice(&r.outputs);
            lengths.push((r.outputs.len() / 2) as u32);
        }
        let replay = sim.drive(&codes, steps, &lengths, Some(2), rec).unwrap();
        assert!(same(&runs, &replay));
        codes[3] = -128;
        let err = sim.drive(&codes, steps, &lengths, None, rec).unwrap_err();
        assert!(err.0.contains("car 0 step 1 has -128"), "{err}");
    }

    #[test]
    fn rejects_bad_genomes_and_shapes() {
        let sim = simulation();
        let mut pop = genomes(2);
        assert!(sim
            .evaluate(&pop[1..], 10, None, Recording::default())
            .is_err());
        pop[50] = f32::NAN;
        let err = sim
            .evaluate(&pop, 10, None, Recording::default())
            .unwrap_err();
        assert!(err.0.contains("genome 1"), "{err}");
        let bad = Simulator::new(
            Arc::new(corridor(100.0)),
            CarConfig::default(),
            SensorConfig::default(),
            &[5, 2],
        );
        assert!(bad.is_err());
    }
    #[test]
    fn a_panel_gives_each_track_what_it_gives_alone() {
        let tracks = [corridor(300.0), corridor(120.0), corridor(60.0)];
        let sims: Vec<Simulator> = tracks
            .into_iter()
            .map(|t| {
                Simulator::new(
                    Arc::new(t),
                    CarConfig::default(),
                    SensorConfig::default(),
                    &[6, 5, 2],
                )
                .unwrap()
            })
            .collect();
        let panel: Vec<&Simulator> = sims.iter().collect();
        let pop = genomes(30);
        let rec = Recording::default();
        let together =
            evaluate_panel(&panel, Population::Genomes(&pop), 600, Some(2), rec).unwrap();
        let serial = evaluate_panel(&panel, Population::Genomes(&pop), 600, Some(1), rec).unwrap();
        assert_eq!(together.len(), 3);
        for (k, sim) in sims.iter().enumerate() {
            let alone = sim.evaluate(&pop, 600, Some(1), rec).unwrap();
            assert!(same(&together[k], &alone), "track {k}");
            assert!(same(&serial[k], &alone), "track {k}");
        }
        // The corridors differ in length, so the tracks really give different runs.
        assert!(!same(&together[0], &together[2]));
        assert!(evaluate_panel(&[], Population::Genomes(&pop), 600, None, rec).is_err());
    }
}
