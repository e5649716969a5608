//! `BatchSim`: the step-wise API for external controllers (Gymnasium, hand-written
//! drivers): n cars on one track, stepped together with actions chosen outside.
//!
//! The cars are split into shards of [`BATCH_SHARD_CARS`]; a call releases the GIL and visits
//! the shards on all cores in one pass: each shard steps its cars, puts back on the road
//! the cars asked for, and reads every car's observation, measurement and done flag. A
//! car's arithmetic never reads another car's state, so the results are those of one
//! shard on one thread, bit for bit.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use super::arrays::{float64_array, matrix, Real, Whole};
use super::config::{settings_or_defaults, PySensorConfig};
use super::results::PyMeasurements;
use super::track::PyTrack;
use crate::car::CarConfig;
use crate::episodes::{transitions, Scoring, Totals, REPORTED_INFRACTIONS};
use crate::shard::{steps_in, Measurement, Pose, Shard, Status, SNAPSHOT_VALUES};

/// Most cars a `BatchSim` holds.
pub const MAX_CARS: usize = 100_000;

/// Cars per shard: a batch of more cars is split into shards of this many (the last one
/// smaller), stepped in parallel. Large enough that a shard's fixed cost per step stays
/// small, small enough that a few hundred cars already keep every core busy.
const BATCH_SHARD_CARS: usize = 64;

/// What `step` returns: observations, measurements, done flags.
type StepResult<'py> = (
    Bound<'py, PyArray2<f32>>,
    Py<PyMeasurements>,
    Bound<'py, PyArray1<bool>>,
);

/// What `step_episodes` returns: observations, rewards, terminated, truncated, info.
type EpisodeStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// n cars on one track, driven step by step from outside.
#[pyclass(name = "BatchSim", module = "gacar._core")]
pub struct PyBatchSim {
    /// Car `i` is car `i % BATCH_SHARD_CARS` of shard `i / BATCH_SHARD_CARS`.
    shards: Vec<Shard>,
    n: usize,
    inputs: usize,
    step_limit: u32,
    start: Pose,
    /// Checkpoints of the track (the denominator of an episode's progress).
    checkpoints: usize,
    /// The settings it was made with, for pickling.
    track: Py<PyTrack>,
    car: Py<CarConfig>,
    sensors: Py<PySensorConfig>,
    max_time: Option<f64>,
}

/// Every car's state after a pass, in car order.
struct Outcome {
    observations: Vec<f32>,
    measurements: Vec<Measurement>,
    done: Vec<bool>,
}

/// One shard's part of a pass and of its outcome.
struct Visit<'a> {
    shard: &'a mut Shard,
    /// Two per car: the shard is stepped with them; `None`: not stepped.
    actions: Option<&'a [f32]>,
    /// Cars (index in the shard) put back on the road after the step, at these poses.
    restarts: Vec<(usize, Pose)>,
    observations: &'a mut [f32],
    measurements: &'a mut [Measurement],
    done: &'a mut [bool],
}

impl Visit<'_> {
    fn run(self, step_limit: u32) {
        if let Some(actions) = self.actions {
            self.shard.step(actions);
        }
        for &(i, start) in &self.restarts {
            self.shard.place(i, start, step_limit);
        }
        let inputs = self.observations.len() / self.shard.len();
        for (i, row) in self.observations.chunks_exact_mut(inputs).enumerate() {
            self.shard.observe(i, row);
            self.measurements[i] = self.shard.measurement(i);
            self.done[i] = self.shard.status(i) != Status::Running;
        }
    }
}

/// Runs `work` on every item, the calling thread taking items beside `threads - 1` tasks
/// of the rayon pool, all from one counter. A step of the vector env is short (a fraction
/// of a millisecond) and comes after Python work during which the pool's threads fall
/// asleep: the caller starts at once instead of waiting for them to wake, and they join in
/// as they do. Which thread runs an item never changes its result.
fn share<T: Send>(items: Vec<T>, work: impl Fn(T) + Sync) {
    let helpers = rayon::current_num_threads()
        .saturating_sub(1)
        .min(items.len().saturating_sub(1));
    let slots: Vec<Mutex<Option<T>>> = items.into_iter().map(|v| Mutex::new(Some(v))).collect();
    let next = AtomicUsize::new(0);
    let drain = || {
        while let Some(slot) = slots.get(next.fetch_add(1, Ordering::Relaxed)) {
            let item = slot
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .take();
            if let Some(item) = item {
                work(item);
            }
        }
    };
    rayon::in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| drain());
        }
        drain();
    });
}

/// Every car's `(shard, car)` in car order.
fn cars(shards: &[Shard]) -> impl Iterator<Item = (&Shard, usize)> {
    shards
        .iter()
        .flat_map(|f| (0..f.len()).map(move |i| (f, i)))
}

impl PyBatchSim {
    /// The cars `indices` with the poses they restart at: `starts` (`(k, 3)`, one per
    /// index) or the track's start.
    fn placements(
        &self,
        indices: &[Whole],
        starts: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<(usize, Pose)>> {
        let n = self.n;
        let cars: Vec<usize> = indices
            .iter()
            .map(|&Whole(i)| {
                usize::try_from(i).ok().filter(|&i| i < n).ok_or_else(|| {
                    PyValueError::new_err(format!("indices must be in 0..{n}, got {i}"))
                })
            })
            .collect::<PyResult<_>>()?;
        let poses: Vec<Pose> = match starts {
            None => vec![self.start; cars.len()],
            Some(s) => {
                let (flat, _) = float64_array("starts", s, &[Some(cars.len()), Some(3)])?;
                if flat.iter().any(|v| !v.is_finite()) {
                    return Err(PyValueError::new_err("starts must be finite"));
                }
                flat.chunks_exact(3)
                    .map(|p| Pose {
                        x: p[0] as f32,
                        y: p[1] as f32,
                        heading: p[2] as f32,
                    })
                    .collect()
            }
        };
        Ok(cars.into_iter().zip(poses).collect())
    }

    /// `actions` `(n, 2)` as the cars' commands, or an error naming the first car whose
    /// values are not finite.
    fn actions(&self, actions: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
        let (flat, _) = float64_array("actions", actions, &[Some(self.n), Some(2)])?;
        if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "actions must be finite, car {} has {}",
                i / 2,
                flat[i]
            )));
        }
        Ok(flat.iter().map(|&v| v as f32).collect())
    }

    /// One pass over the shards without the GIL: each is stepped with its actions (when
    /// given), restarts its cars of `restarts`, and is read.
    fn pass(
        &mut self,
        py: Python<'_>,
        actions: Option<&[f32]>,
        restarts: Vec<(usize, Pose)>,
    ) -> Outcome {
        let (n, inputs, step_limit) = (self.n, self.inputs, self.step_limit);
        let shards = &mut self.shards;
        py.detach(move || {
            let mut outcome = Outcome {
                observations: vec![0.0; n * inputs],
                measurements: vec![Measurement::default(); n],
                done: vec![false; n],
            };
            let mut by_shard: Vec<Vec<(usize, Pose)>> = vec![Vec::new(); shards.len()];
            for (car, pose) in restarts {
                by_shard[car / BATCH_SHARD_CARS].push((car % BATCH_SHARD_CARS, pose));
            }
            let visits: Vec<Visit<'_>> = shards
                .iter_mut()
                .zip(by_shard)
                .zip(outcome.observations.chunks_mut(inputs * BATCH_SHARD_CARS))
                .zip(outcome.measurements.chunks_mut(BATCH_SHARD_CARS))
                .zip(outcome.done.chunks_mut(BATCH_SHARD_CARS))
                .enumerate()
                .map(
                    |(k, ((((shard, restarts), observations), measurements), done))| Visit {
                        shard,
                        actions: actions.map(|a| {
                            &a[2 * BATCH_SHARD_CARS * k
                                ..(2 * BATCH_SHARD_CARS * (k + 1)).min(a.len())]
                        }),
                        restarts,
                        observations,
                        measurements,
                        done,
                    },
                )
                .collect();
            share(visits, |v| v.run(step_limit));
            outcome
        })
    }
}

#[pymethods]
impl PyBatchSim {
    #[new]
    #[pyo3(signature = (track, n, car=None, sensors=None, max_time=None))]
    fn new(
        py: Python<'_>,
        track: Py<PyTrack>,
        n: Whole,
        car: Option<Py<CarConfig>>,
        sensors: Option<Py<PySensorConfig>>,
        max_time: Option<Real>,
    ) -> PyResult<Self> {
        let max_time = max_time.map(|Real(t)| t);
        let Whole(n) = n;
        if !(1..=MAX_CARS as i64).contains(&n) {
            return Err(PyValueError::new_err(format!(
                "n must be 1 to {MAX_CARS} cars, got {n}"
            )));
        }
        let (car_config, sensor_config) = settings_or_defaults(py, car, sensors)?;
        let car = car_config.get().clone();
        let sensors = sensor_config.get().inner.clone();
        let step_limit = match max_time {
            None => u32::MAX,
            Some(t) => steps_in(t)?,
        };
        let road = track.get().inner.clone();
        let start = road.start_pose();
        let checkpoints = road.checkpoints().len();
        let n = n as usize;
        let inputs = sensors.inputs();
        let shards = (0..n)
            .step_by(BATCH_SHARD_CARS)
            .map(|first| {
                let cars = BATCH_SHARD_CARS.min(n - first);
                Shard::new(
                    road.clone(),
                    car.clone(),
                    sensors.clone(),
                    &vec![start; cars],
                    &vec![step_limit; cars],
                )
            })
            .collect();
        Ok(Self {
            shards,
            n,
            inputs,
            step_limit,
            start,
            checkpoints,
            track,
            car: car_config,
            sensors: sensor_config,
            max_time,
        })
    }

    /// Pickle and copy support: the arguments that make a batch of the same settings…
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let args = PyTuple::new(
            py,
            [
                self.track.clone_ref(py).into_any(),
                self.n.into_pyobject(py)?.into_any().unbind(),
            ],
        )?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("car", self.car.clone_ref(py))?;
        kwargs.set_item("sensors", self.sensors.clone_ref(py))?;
        kwargs.set_item("max_time", self.max_time)?;
        Ok((args, kwargs))
    }

    /// …and every car's state, `(n, SNAPSHOT_VALUES)` float64: a copy steps on exactly
    /// like the original.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut values = vec![0.0; self.n * SNAPSHOT_VALUES];
        for ((shard, i), row) in cars(&self.shards).zip(values.chunks_exact_mut(SNAPSHOT_VALUES)) {
            shard.snapshot(i, row);
        }
        PyArray1::from_vec(py, values).reshape([self.n, SNAPSHOT_VALUES])
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let (values, _) = float64_array("state", state, &[Some(self.n), Some(SNAPSHOT_VALUES)])?;
        for (car, row) in values.chunks_exact(SNAPSHOT_VALUES).enumerate() {
            self.shards[car / BATCH_SHARD_CARS].restore(car % BATCH_SHARD_CARS, row)?;
        }
        Ok(())
    }

    /// Number of cars.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// Puts cars back on the road: all of them, or those in `indices`; at `starts`
    /// (`(k, 3)` poses, one per car reset) or at the track's start. Returns all
    /// observations.
    #[pyo3(signature = (starts=None, indices=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        starts: Option<&Bound<'py, PyAny>>,
        indices: Option<Vec<Whole>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let indices = indices.unwrap_or_else(|| (0..self.n as i64).map(Whole).collect());
        let restarts = self.placements(&indices, starts)?;
        let outcome = self.pass(py, None, restarts);
        matrix(py, outcome.observations, self.inputs)
    }

    /// Steps every running car with `actions` `(n, 2)` (throttle, steer; clamped to
    /// [-1, 1]), then puts the cars in `restarts` back on the road as `reset` does (they
    /// should be stopped: a running car's step is lost), at `starts` or the track's start.
    /// Returns `(observations (n, inputs), measurements, done (n,))` after both.
    #[pyo3(signature = (actions, restarts=None, starts=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        restarts: Option<Vec<Whole>>,
        starts: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<StepResult<'py>> {
        let actions = self.actions(actions)?;
        let restarts = self.placements(&restarts.unwrap_or_default(), starts)?;
        let outcome = self.pass(py, Some(&actions), restarts);
        Ok((
            matrix(py, outcome.observations, self.inputs)?,
            Py::new(py, PyMeasurements::new(py, &outcome.measurements))?,
            PyArray1::from_vec(py, outcome.done),
        ))
    }

    /// `step` for Gymnasium's environments: steps and restarts the cars as `step` does
    /// and returns each car's transition, `(observations, rewards, terminated, truncated,
    /// info)`, info a dict of `(n,)` float64 arrays (`gacar.episodes` in the core: the
    /// rewards `checkpoint_reward`, `crash_penalty` and `penalties` count, one per reported
    /// infraction on roads with rules, none otherwise). `score`, `crashed` and `broken`
    /// `(len(penalties), n)` are the episodes' running totals, changed in place.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, restarts, starts, score, crashed, broken, checkpoint_reward, crash_penalty, penalties))]
    fn step_episodes<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        restarts: Vec<Whole>,
        starts: Option<&Bound<'py, PyAny>>,
        mut score: PyReadwriteArray1<'py, f64>,
        mut crashed: PyReadwriteArray1<'py, bool>,
        mut broken: PyReadwriteArray2<'py, f64>,
        checkpoint_reward: f64,
        crash_penalty: f64,
        penalties: Vec<f64>,
    ) -> PyResult<EpisodeStep<'py>> {
        let n = self.n;
        if penalties.len() > REPORTED_INFRACTIONS.len() {
            return Err(PyValueError::new_err(format!(
                "penalties must be at most {} values, one per reported infraction, got {}",
                REPORTED_INFRACTIONS.len(),
                penalties.len()
            )));
        }
        let totals = Totals {
            score: score.as_slice_mut()?,
            crashed: crashed.as_slice_mut()?,
            broken: broken.as_slice_mut()?,
        };
        if totals.score.len() != n
            || totals.crashed.len() != n
            || totals.broken.len() != n * penalties.len()
        {
            return Err(PyValueError::new_err(format!(
                "score and crashed must have shape ({n},) and broken ({}, {n})",
                penalties.len()
            )));
        }
        let actions = self.actions(actions)?;
        let restarts = self.placements(&restarts, starts)?;
        let mut restarted = vec![false; n];
        for &(car, _) in &restarts {
            restarted[car] = true;
        }
        let outcome = self.pass(py, Some(&actions), restarts);
        let scoring = Scoring {
            checkpoint_reward,
            crash_penalty,
            penalties,
            checkpoints: self.checkpoints,
        };
        let out = transitions(
            &scoring,
            &outcome.measurements,
            &outcome.done,
            &restarted,
            totals,
        );
        let info = PyDict::new(py);
        for (key, values) in out.info {
            info.set_item(key, PyArray1::from_vec(py, values))?;
        }
        Ok((
            matrix(py, outcome.observations, self.inputs)?,
            PyArray1::from_vec(py, out.rewards),
            PyArray1::from_vec(py, out.terminated),
            PyArray1::from_vec(py, out.truncated),
            info,
        ))
    }

    /// The network inputs of every car `(n, inputs)`, each in [0, 1].
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let outcome = self.pass(py, None, Vec::new());
        matrix(py, outcome.observations, self.inputs)
    }

    /// Every car's measurements so far.
    fn measurements(&self, py: Python<'_>) -> PyMeasurements {
        let m: Vec<Measurement> = cars(&self.shards).map(|(f, i)| f.measurement(i)).collect();
        PyMeasurements::new(py, &m)
    }

    /// Which cars have stopped (crash, finish or time limit) `(n,)`.
    fn done<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let done: Vec<bool> = cars(&self.shards)
            .map(|(f, i)| f.status(i) != Status::Running)
            .collect();
        PyArray1::from_vec(py, done)
    }

    /// Poses `(n, 3)`: x, y, heading.
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = cars(&self.shards)
            .flat_map(|(f, i)| {
                let p = f.pose(i);
                [p.x, p.y, p.heading]
            })
            .collect();
        matrix(py, flat, 3)
    }

    /// Sensor ray lengths in metres `(n, rays)`, for drawing.
    fn ray_lengths<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rays = self.shards.first().map_or(0, Shard::rays);
        let mut out = vec![0.0f32; self.n * rays];
        let mut rows = out.chunks_exact_mut(rays);
        for f in &mut self.shards {
            for (i, row) in (0..f.len()).zip(&mut rows) {
                f.ray_lengths(i, row);
            }
        }
        matrix(py, out, rays)
    }
}
