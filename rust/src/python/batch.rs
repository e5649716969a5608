//! `BatchWorld`: the step-wise API for external controllers (Gymnasium, hand-written
//! drivers): n cars on one track, stepped together with actions chosen outside.
//!
//! The cars are split into fleets of [`FLEET_CARS`]; a step releases the GIL and steps
//! (and observes) the fleets on all cores. A car's arithmetic never reads another car's
//! state, so the results are those of one fleet on one thread, bit for bit.

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use super::arrays::{float64_array, matrix, measurements_dict};
use super::config::{PyCarConfig, PySensorConfig};
use super::track::PyTrack;
use crate::fleet::{steps_in, Fleet, Measurement, Pose, Status};

/// Cars per fleet: a batch of more cars is split into fleets of this many (the last one
/// smaller), stepped in parallel. Large enough that a fleet's fixed cost per step stays
/// small, small enough that a few hundred cars already keep every core busy.
const FLEET_CARS: usize = 64;

/// What `step` returns: observations, measurements, done flags.
type StepResult<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyDict>,
    Bound<'py, PyArray1<bool>>,
);

/// n cars on one track, driven step by step from outside.
#[pyclass(name = "BatchWorld", module = "gacar._core")]
pub struct PyBatchWorld {
    /// Car `i` is car `i % FLEET_CARS` of fleet `i / FLEET_CARS`.
    fleets: Vec<Fleet>,
    n: usize,
    inputs: usize,
    step_limit: u32,
    start: Pose,
}

/// Steps every fleet with its chunk of `actions` (two per car): on the calling thread for
/// one fleet, on the rayon pool for several.
fn step_fleets(fleets: &mut [Fleet], actions: &[f32]) {
    if let [fleet] = fleets {
        fleet.step(actions);
    } else {
        fleets
            .par_iter_mut()
            .zip(actions.par_chunks(2 * FLEET_CARS))
            .for_each(|(fleet, part)| fleet.step(part));
    }
}

/// Every car's network inputs, `inputs` per car in car order: fleet by fleet on the calling
/// thread for one fleet, on the rayon pool for several.
fn observations(fleets: &[Fleet], n: usize, inputs: usize) -> Vec<f32> {
    let observe = |fleet: &Fleet, part: &mut [f32]| {
        for (i, row) in part.chunks_exact_mut(inputs).enumerate() {
            fleet.observe(i, row);
        }
    };
    let mut obs = vec![0.0f32; n * inputs];
    if let [fleet] = fleets {
        observe(fleet, &mut obs);
    } else {
        fleets
            .par_iter()
            .zip(obs.par_chunks_mut(inputs * FLEET_CARS))
            .for_each(|(fleet, part)| observe(fleet, part));
    }
    obs
}

/// Every car's `(fleet, car)` in car order.
fn cars(fleets: &[Fleet]) -> impl Iterator<Item = (&Fleet, usize)> {
    fleets
        .iter()
        .flat_map(|f| (0..f.len()).map(move |i| (f, i)))
}

#[pymethods]
impl PyBatchWorld {
    #[new]
    #[pyo3(signature = (track, n, car=None, sensors=None, max_time=None))]
    fn new(
        track: &Bound<'_, PyTrack>,
        n: i64,
        car: Option<PyRef<'_, PyCarConfig>>,
        sensors: Option<PyRef<'_, PySensorConfig>>,
        max_time: Option<f64>,
    ) -> PyResult<Self> {
        if n < 1 {
            return Err(PyValueError::new_err(format!(
                "n must be >= 1 car, got {n}"
            )));
        }
        let car = car.map_or_else(Default::default, |c| c.inner.clone());
        let sensors = sensors.map_or_else(Default::default, |s| s.inner.clone());
        car.validate()?;
        sensors.validate()?;
        let step_limit = match max_time {
            None => u32::MAX,
            Some(t) => steps_in(t)?,
        };
        let track = track.get().inner.clone();
        let start = track.start_pose();
        let n = n as usize;
        let inputs = sensors.inputs();
        let fleets = (0..n)
            .step_by(FLEET_CARS)
            .map(|first| {
                let cars = FLEET_CARS.min(n - first);
                Fleet::new(
                    track.clone(),
                    car.clone(),
                    sensors.clone(),
                    &vec![start; cars],
                    &vec![step_limit; cars],
                )
            })
            .collect();
        Ok(Self {
            fleets,
            n,
            inputs,
            step_limit,
            start,
        })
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
        indices: Option<Vec<i64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.n;
        let indices: Vec<usize> = match indices {
            None => (0..n).collect(),
            Some(list) => list
                .iter()
                .map(|&i| {
                    usize::try_from(i).ok().filter(|&i| i < n).ok_or_else(|| {
                        PyValueError::new_err(format!("indices must be in 0..{n}, got {i}"))
                    })
                })
                .collect::<PyResult<_>>()?,
        };
        let poses: Vec<Pose> = match starts {
            None => vec![self.start; indices.len()],
            Some(s) => {
                let (flat, _) = float64_array("starts", s, &[Some(indices.len()), Some(3)])?;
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
        for (&i, &pose) in indices.iter().zip(&poses) {
            self.fleets[i / FLEET_CARS].place(i % FLEET_CARS, pose, self.step_limit);
        }
        self.observe(py)
    }

    /// Steps every running car with `actions` `(n, 2)` (throttle, steer; clamped to
    /// [-1, 1]). Returns `(observations (n, inputs), measurements dict, done (n,))`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<StepResult<'py>> {
        let n = self.n;
        let (flat, _) = float64_array("actions", actions, &[Some(n), Some(2)])?;
        if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "actions must be finite, car {} has {}",
                i / 2,
                flat[i]
            )));
        }
        let actions: Vec<f32> = flat.iter().map(|&v| v as f32).collect();
        let (n, inputs) = (self.n, self.inputs);
        let fleets = &mut self.fleets;
        let (obs, measurements, done) = py.detach(move || {
            step_fleets(fleets, &actions);
            let obs = observations(fleets, n, inputs);
            let measurements: Vec<Measurement> =
                cars(fleets).map(|(f, i)| f.measurement(i)).collect();
            let done: Vec<bool> = cars(fleets)
                .map(|(f, i)| f.status(i) != Status::Running)
                .collect();
            (obs, measurements, done)
        });
        Ok((
            matrix(py, obs, inputs)?,
            measurements_dict(py, &measurements)?,
            PyArray1::from_vec(py, done),
        ))
    }

    /// The network inputs of every car `(n, inputs)`, each in [0, 1].
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, inputs) = (self.n, self.inputs);
        let fleets = &self.fleets;
        let obs = py.detach(move || observations(fleets, n, inputs));
        matrix(py, obs, inputs)
    }

    /// Every car's measurements so far.
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m: Vec<Measurement> = cars(&self.fleets).map(|(f, i)| f.measurement(i)).collect();
        measurements_dict(py, &m)
    }

    /// Which cars have stopped (crash, finish or time limit) `(n,)`.
    fn done<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let done: Vec<bool> = cars(&self.fleets)
            .map(|(f, i)| f.status(i) != Status::Running)
            .collect();
        PyArray1::from_vec(py, done)
    }

    /// Poses `(n, 3)`: x, y, heading.
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = cars(&self.fleets)
            .flat_map(|(f, i)| {
                let p = f.pose(i);
                [p.x, p.y, p.heading]
            })
            .collect();
        matrix(py, flat, 3)
    }

    /// Sensor ray lengths in metres `(n, rays)`, for drawing.
    fn ray_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rays = self.inputs - 1;
        let mut out = vec![0.0f32; self.n * rays];
        for ((f, i), row) in cars(&self.fleets).zip(out.chunks_exact_mut(rays)) {
            f.ray_lengths(i, row);
        }
        matrix(py, out, rays)
    }
}
