//! `Simulator`: whole generations (or replays) in one call, with the GIL released.

use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{float32_view, measurements_dict, padded};
use super::config::{PyCarConfig, PySensorConfig};
use super::track::PyTrack;
use crate::fleet::steps_in;
use crate::network::Mlp;
use crate::population::{evaluate_panel as run_panel, CarRun, Recording, Simulation};

/// `None` (all cores) or a thread count >= 1.
pub fn thread_count(threads: Option<i64>) -> PyResult<Option<usize>> {
    match threads {
        None => Ok(None),
        Some(n) if n >= 1 => Ok(Some(n as usize)),
        Some(n) => Err(PyValueError::new_err(format!(
            "threads must be >= 1, or None for all cores, got {n}"
        ))),
    }
}

fn recording(pose_every: Option<i64>, outputs: bool, rays: bool) -> PyResult<Recording> {
    let pose_every = match pose_every {
        None => None,
        Some(k) if k >= 1 && k <= u32::MAX as i64 => Some(k as u32),
        Some(k) => {
            return Err(PyValueError::new_err(format!(
                "pose_every must be a whole number of steps >= 1, got {k}"
            )))
        }
    };
    Ok(Recording {
        pose_every,
        outputs,
        rays,
    })
}

/// Evaluates populations of networks on one track.
#[pyclass(frozen, name = "Simulator", module = "gacar._core")]
pub struct PySimulator {
    sim: Simulation,
    track: Py<PyTrack>,
    car: Py<PyCarConfig>,
    sensors: Py<PySensorConfig>,
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (track, car=None, sensors=None, layers=vec![6, 5, 2]))]
    fn new(
        py: Python<'_>,
        track: Py<PyTrack>,
        car: Option<Py<PyCarConfig>>,
        sensors: Option<Py<PySensorConfig>>,
        layers: Vec<usize>,
    ) -> PyResult<Self> {
        let car = match car {
            Some(c) => c,
            None => Py::new(py, PyCarConfig::default_config())?,
        };
        let sensors = match sensors {
            Some(s) => s,
            None => Py::new(py, PySensorConfig::default_config())?,
        };
        let sim = Simulation::new(
            track.get().inner.clone(),
            car.get().inner.clone(),
            sensors.get().inner.clone(),
            &layers,
        )?;
        Ok(Self {
            sim,
            track,
            car,
            sensors,
        })
    }

    /// The track.
    #[getter]
    fn track(&self, py: Python<'_>) -> Py<PyTrack> {
        self.track.clone_ref(py)
    }

    /// The car settings.
    #[getter]
    fn car(&self, py: Python<'_>) -> Py<PyCarConfig> {
        self.car.clone_ref(py)
    }

    /// The sensor settings.
    #[getter]
    fn sensors(&self, py: Python<'_>) -> Py<PySensorConfig> {
        self.sensors.clone_ref(py)
    }

    /// The network's layer sizes.
    #[getter]
    fn layers(&self) -> Vec<usize> {
        self.sim.network().layers().to_vec()
    }

    /// Genome values per network.
    #[getter]
    fn genome_size(&self) -> usize {
        self.sim.network().genome_size()
    }

    /// Runs a generation: `genomes` float32 `(P, G)`, each car for at most `max_time`
    /// seconds. Returns a dict of per-car arrays (see `gacar.Evaluation`).
    #[pyo3(signature = (genomes, max_time=15.0, threads=None, pose_every=None, outputs=false, rays=false))]
    #[allow(clippy::too_many_arguments)]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        genomes: &Bound<'py, PyAny>,
        max_time: f64,
        threads: Option<i64>,
        pose_every: Option<i64>,
        outputs: bool,
        rays: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let view = genomes_view(genomes, self.sim.network())?;
        let steps = steps_in(max_time)?;
        let threads = thread_count(threads)?;
        let rec = recording(pose_every, outputs, rays)?;
        let data = view.as_slice()?;
        let runs = py.detach(|| self.sim.evaluate(data, steps, threads, rec))?;
        result(py, &runs, rec, self.sim.sensors().angles.len())
    }

    /// Re-drives cars from recorded outputs, float32 `(P, T, 2)`, car `i` using its first
    /// `lengths[i]` steps: the paper's replay, bit for bit the recorded run.
    #[pyo3(signature = (outputs, lengths, threads=None, pose_every=None, record_outputs=false, rays=false))]
    #[allow(clippy::too_many_arguments)]
    fn drive<'py>(
        &self,
        py: Python<'py>,
        outputs: &Bound<'py, PyAny>,
        lengths: Vec<i64>,
        threads: Option<i64>,
        pose_every: Option<i64>,
        record_outputs: bool,
        rays: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let view = float32_view("outputs", outputs, 3)?;
        let shape = view.shape().to_vec();
        if shape[2] != 2 || shape[0] != lengths.len() {
            return Err(PyValueError::new_err(format!(
                "outputs must have shape (P, T, 2) with P = len(lengths) = {}, got {shape:?}",
                lengths.len()
            )));
        }
        let lengths: Vec<u32> = lengths
            .iter()
            .map(|&n| {
                u32::try_from(n)
                    .map_err(|_| PyValueError::new_err(format!("lengths must be >= 0, got {n}")))
            })
            .collect::<PyResult<_>>()?;
        let threads = thread_count(threads)?;
        let rec = recording(pose_every, record_outputs, rays)?;
        let data = view.as_slice()?;
        let runs = py.detach(|| self.sim.drive(data, shape[1], &lengths, threads, rec))?;
        result(py, &runs, rec, self.sim.sensors().angles.len())
    }
}

/// Runs one generation on every simulator of `simulators` (one track each) in one call,
/// the shards of all tracks together on the thread pool with the GIL released. Returns
/// one dict per simulator, in order, as `Simulator.evaluate` gives it for that track.
#[pyfunction]
#[pyo3(signature = (simulators, genomes, max_time=15.0, threads=None, pose_every=None, outputs=false, rays=false))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate_panel<'py>(
    py: Python<'py>,
    simulators: Vec<Py<PySimulator>>,
    genomes: &Bound<'py, PyAny>,
    max_time: f64,
    threads: Option<i64>,
    pose_every: Option<i64>,
    outputs: bool,
    rays: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let Some(first) = simulators.first() else {
        return Err(PyValueError::new_err(
            "simulators must hold at least one Simulator",
        ));
    };
    let view = genomes_view(genomes, first.get().sim.network())?;
    let steps = steps_in(max_time)?;
    let threads = thread_count(threads)?;
    let rec = recording(pose_every, outputs, rays)?;
    let data = view.as_slice()?;
    let panel: Vec<&Simulation> = simulators.iter().map(|s| &s.get().sim).collect();
    let runs = py.detach(|| run_panel(&panel, data, steps, threads, rec))?;
    runs.iter()
        .zip(&panel)
        .map(|(runs, sim)| result(py, runs, rec, sim.sensors().angles.len()))
        .collect()
}

/// `genomes` as a float32 `(P, G)` view, `G` the genome size of `network`.
fn genomes_view<'py>(
    genomes: &Bound<'py, PyAny>,
    network: &Mlp,
) -> PyResult<PyReadonlyArrayDyn<'py, f32>> {
    let view = float32_view("genomes", genomes, 2)?;
    let g = network.genome_size();
    if view.shape()[1] != g {
        return Err(PyValueError::new_err(format!(
            "genomes must have shape (P, {g}) for layers {:?}, got {:?}",
            network.layers(),
            view.shape()
        )));
    }
    Ok(view)
}

/// The per-car results as a dict; `n_rays` is the number of sensor rays.
fn result<'py>(
    py: Python<'py>,
    runs: &[CarRun],
    rec: Recording,
    n_rays: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let measurements: Vec<_> = runs.iter().map(|r| r.measurement).collect();
    let d = measurements_dict(py, &measurements)?;
    if rec.pose_every.is_some() {
        let rows: Vec<&[f32]> = runs.iter().map(|r| r.poses.as_slice()).collect();
        let (poses, lengths) = padded(py, &rows, 3)?;
        d.set_item("poses", poses)?;
        d.set_item("pose_lengths", lengths)?;
    }
    if rec.rays {
        let rows: Vec<&[f32]> = runs.iter().map(|r| r.rays.as_slice()).collect();
        let (rays, _) = padded(py, &rows, n_rays)?;
        d.set_item("rays", rays)?;
    }
    if rec.outputs {
        let rows: Vec<&[f32]> = runs.iter().map(|r| r.outputs.as_slice()).collect();
        let (outputs, lengths) = padded(py, &rows, 2)?;
        d.set_item("outputs", outputs)?;
        d.set_item("output_lengths", lengths)?;
    }
    let steps: i64 = measurements.iter().map(|m| m.steps as i64).sum();
    d.set_item("agent_steps", steps)?;
    Ok(d)
}
