//! `BatchWorld`: the step-wise API for external controllers (Gymnasium, hand-written
//! drivers): n cars on one track, stepped together with actions chosen outside.

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{float64_array, matrix, measurements_dict};
use super::config::{PyCarConfig, PySensorConfig};
use super::track::PyTrack;
use crate::fleet::{steps_in, Fleet, Pose, Status};

/// What `step` returns: observations, measurements, done flags.
type StepResult<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyDict>,
    Bound<'py, PyArray1<bool>>,
);

/// n cars on one track, driven step by step from outside.
#[pyclass(name = "BatchWorld", module = "gacar._core")]
pub struct PyBatchWorld {
    fleet: Fleet,
    step_limit: u32,
    start: Pose,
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
        let fleet = Fleet::new(track, car, sensors, &vec![start; n], &vec![step_limit; n]);
        Ok(Self {
            fleet,
            step_limit,
            start,
        })
    }

    /// Number of cars.
    #[getter]
    fn n(&self) -> usize {
        self.fleet.len()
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
        let n = self.fleet.len();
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
            self.fleet.place(i, pose, self.step_limit);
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
        let n = self.fleet.len();
        let (flat, _) = float64_array("actions", actions, &[Some(n), Some(2)])?;
        if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "actions must be finite, car {} has {}",
                i / 2,
                flat[i]
            )));
        }
        let actions: Vec<f32> = flat.iter().map(|&v| v as f32).collect();
        self.fleet.step(&actions);
        Ok((self.observe(py)?, self.measurements(py)?, self.done(py)))
    }

    /// The network inputs of every car `(n, inputs)`, each in [0, 1].
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let k = self.fleet.inputs();
        let mut obs = vec![0.0f32; self.fleet.len() * k];
        for (i, row) in obs.chunks_exact_mut(k).enumerate() {
            self.fleet.observe(i, row);
        }
        matrix(py, obs, k)
    }

    /// Every car's measurements so far.
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m: Vec<_> = (0..self.fleet.len())
            .map(|i| self.fleet.measurement(i))
            .collect();
        measurements_dict(py, &m)
    }

    /// Which cars have stopped (crash, finish or time limit) `(n,)`.
    fn done<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let done: Vec<bool> = (0..self.fleet.len())
            .map(|i| self.fleet.status(i) != Status::Running)
            .collect();
        PyArray1::from_vec(py, done)
    }

    /// Poses `(n, 3)`: x, y, heading.
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let flat: Vec<f32> = (0..self.fleet.len())
            .flat_map(|i| {
                let p = self.fleet.pose(i);
                [p.x, p.y, p.heading]
            })
            .collect();
        matrix(py, flat, 3)
    }

    /// Sensor ray lengths in metres `(n, rays)`, for drawing.
    fn ray_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rays = self.fleet.inputs() - 1;
        let mut out = vec![0.0f32; self.fleet.len() * rays];
        for (i, row) in out.chunks_exact_mut(rays).enumerate() {
            self.fleet.ray_lengths(i, row);
        }
        matrix(py, out, rays)
    }
}
