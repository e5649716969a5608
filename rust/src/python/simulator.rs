//! `Simulator`: whole generations (or replays) in one call, with the GIL released.

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::arrays::{float32_view, Real, Whole};
use super::config::{settings_or_defaults, PySensorConfig};
use super::results::PyEvaluation;
use super::track::PyTrack;
use crate::car::CarConfig;
use crate::graph::{GraphSpec, Graphs, NodeSpec};
use crate::network::Mlp;
use crate::shard::steps_in;
use crate::simulator::{evaluate_panel as run_panel, Population, Recording, Simulator};

/// `None` (all cores) or a thread count >= 1.
pub fn thread_count(threads: Option<Whole>) -> PyResult<Option<usize>> {
    match threads.map(|Whole(n)| n) {
        None => Ok(None),
        Some(n) if (1..=MAX_THREADS as i64).contains(&n) => Ok(Some(n as usize)),
        Some(n) => Err(PyValueError::new_err(format!(
            "threads must be 1 to {MAX_THREADS}, or None for all cores, got {n}"
        ))),
    }
}

/// Most threads a call into the core takes.
pub const MAX_THREADS: usize = 256;

/// Layer sizes as the network takes them; a negative size is refused as given.
pub fn layer_sizes(layers: &[Whole]) -> PyResult<Vec<usize>> {
    layers
        .iter()
        .map(|&Whole(n)| usize::try_from(n))
        .collect::<Result<_, _>>()
        .map_err(|_| {
            let given: Vec<i64> = layers.iter().map(|&Whole(n)| n).collect();
            PyValueError::new_err(format!("layer sizes must be >= 0, got {given:?}"))
        })
}

fn recording(pose_every: Option<Whole>, outputs: bool, rays: bool) -> PyResult<Recording> {
    let pose_every = match pose_every.map(|Whole(k)| k) {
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
    sim: Simulator,
    track: Py<PyTrack>,
    car: Py<CarConfig>,
    sensors: Py<PySensorConfig>,
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(
        signature = (track, car=None, sensors=None, layers=vec![Whole(6), Whole(5), Whole(2)]),
        text_signature = "(track, car=None, sensors=None, layers=(6, 5, 2))"
    )]
    fn new(
        py: Python<'_>,
        track: Py<PyTrack>,
        car: Option<Py<CarConfig>>,
        sensors: Option<Py<PySensorConfig>>,
        layers: Vec<Whole>,
    ) -> PyResult<Self> {
        let (car, sensors) = settings_or_defaults(py, car, sensors)?;
        let sim = Simulator::new(
            track.get().inner.clone(),
            car.get().clone(),
            sensors.get().inner.clone(),
            &layer_sizes(&layers)?,
        )?;
        Ok(Self {
            sim,
            track,
            car,
            sensors,
        })
    }

    /// Pickle and copy support: the arguments that make an equal simulator.
    fn __getnewargs__(
        &self,
        py: Python<'_>,
    ) -> (Py<PyTrack>, Py<CarConfig>, Py<PySensorConfig>, Vec<usize>) {
        (
            self.track.clone_ref(py),
            self.car.clone_ref(py),
            self.sensors.clone_ref(py),
            self.layers(),
        )
    }

    /// The track.
    #[getter]
    fn track(&self, py: Python<'_>) -> Py<PyTrack> {
        self.track.clone_ref(py)
    }

    /// The car settings.
    #[getter]
    fn car(&self, py: Python<'_>) -> Py<CarConfig> {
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

    /// Runs a generation: `genomes` float32 `(P, G)` (or `Graphs`, one per car), each car
    /// for at most `max_time` seconds.
    #[pyo3(
        signature = (genomes, max_time=Real(15.0), threads=None, pose_every=None, outputs=false, rays=false),
        text_signature = "(self, /, genomes, max_time=15.0, threads=None, pose_every=None, outputs=False, rays=False)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        genomes: &Bound<'py, PyAny>,
        max_time: Real,
        threads: Option<Whole>,
        pose_every: Option<Whole>,
        outputs: bool,
        rays: bool,
    ) -> PyResult<PyEvaluation> {
        let steps = steps_in(max_time.0)?;
        let threads = thread_count(threads)?;
        let rec = recording(pose_every, outputs, rays)?;
        let runs = if let Ok(graphs) = genomes.cast::<PyGraphs>() {
            let graphs = &graphs.get().inner;
            py.detach(|| self.sim.evaluate_graphs(graphs, steps, threads, rec))?
        } else {
            let view = genomes_view(genomes, self.sim.network())?;
            let data = view.as_slice()?;
            py.detach(|| self.sim.evaluate(data, steps, threads, rec))?
        };
        PyEvaluation::new(py, &runs, rec, self.sim.sensors().angles.len())
    }

    /// Re-drives cars from recorded outputs, the int8 command codes `(P, T, 2)` that
    /// `evaluate` records, car `i` using its first `lengths[i]` steps: the paper's replay,
    /// bit for bit the recorded run.
    #[pyo3(signature = (codes, lengths, threads=None, pose_every=None, outputs=false, rays=false))]
    #[allow(clippy::too_many_arguments)]
    fn drive(
        &self,
        py: Python<'_>,
        codes: &Bound<'_, PyAny>,
        lengths: Vec<Whole>,
        threads: Option<Whole>,
        pose_every: Option<Whole>,
        outputs: bool,
        rays: bool,
    ) -> PyResult<PyEvaluation> {
        let array = codes.cast::<PyArrayDyn<i8>>().map_err(|_| {
            PyValueError::new_err(
                "outputs must be the int8 command codes (P, T, 2) that evaluate records",
            )
        })?;
        let view = array.try_readonly()?;
        let shape = view.shape().to_vec();
        if shape.len() != 3 || shape[2] != 2 || shape[0] != lengths.len() {
            return Err(PyValueError::new_err(format!(
                "outputs must have shape (P, T, 2) with P = len(lengths) = {}, got {shape:?}",
                lengths.len()
            )));
        }
        let lengths: Vec<u32> = lengths
            .iter()
            .map(|&Whole(n)| {
                u32::try_from(n)
                    .map_err(|_| PyValueError::new_err(format!("lengths must be >= 0, got {n}")))
            })
            .collect::<PyResult<_>>()?;
        let threads = thread_count(threads)?;
        let rec = recording(pose_every, outputs, rays)?;
        let data = view.as_slice().map_err(|_| {
            PyValueError::new_err("outputs must be C-contiguous (use numpy.ascontiguousarray)")
        })?;
        let runs = py.detach(|| self.sim.drive(data, shape[1], &lengths, threads, rec))?;
        PyEvaluation::new(py, &runs, rec, self.sim.sensors().angles.len())
    }
}

/// Runs one generation on every simulator of `simulators` (one track each) in one call,
/// the shards of all tracks together on the thread pool with the GIL released. Returns
/// one result per simulator, in order, as `Simulator.evaluate` gives it for that track.
/// `genomes` is float32 `(P, G)` or `Graphs`.
#[pyfunction]
#[pyo3(
    signature = (simulators, genomes, max_time=Real(15.0), threads=None, pose_every=None, outputs=false, rays=false),
    text_signature = "(simulators, genomes, max_time=15.0, threads=None, pose_every=None, outputs=False, rays=False)"
)]
#[allow(clippy::too_many_arguments)]
pub fn evaluate_panel<'py>(
    py: Python<'py>,
    simulators: Vec<Py<PySimulator>>,
    genomes: &Bound<'py, PyAny>,
    max_time: Real,
    threads: Option<Whole>,
    pose_every: Option<Whole>,
    outputs: bool,
    rays: bool,
) -> PyResult<Vec<PyEvaluation>> {
    let Some(first) = simulators.first() else {
        return Err(PyValueError::new_err(
            "simulators must hold at least one Simulator",
        ));
    };
    let steps = steps_in(max_time.0)?;
    let threads = thread_count(threads)?;
    let rec = recording(pose_every, outputs, rays)?;
    let panel: Vec<&Simulator> = simulators.iter().map(|s| &s.get().sim).collect();
    let runs = if let Ok(graphs) = genomes.cast::<PyGraphs>() {
        let population = Population::Graphs(&graphs.get().inner);
        py.detach(|| run_panel(&panel, population, steps, threads, rec))?
    } else {
        let view = genomes_view(genomes, first.get().sim.network())?;
        let population = Population::Genomes(view.as_slice()?);
        py.detach(|| run_panel(&panel, population, steps, threads, rec))?
    };
    runs.iter()
        .zip(&panel)
        .map(|(runs, sim)| PyEvaluation::new(py, runs, rec, sim.sensors().angles.len()))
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

/// A node as Python hands it over: `(activation, aggregation, bias, response, links)`,
/// each link `(slot, weight)`.
type NodeTuple = (String, String, Real, Real, Vec<(Whole, Real)>);
/// A node as Python gets it back, in the same form.
type NodeOut = (String, String, f64, f64, Vec<(i64, f64)>);

/// Graph networks (NEAT's feed-forward networks), one per car, compiled to node lists
/// (see `gacar.strategies.neat_graph`): slots `0 .. inputs` are the inputs, slot
/// `inputs + k` node `k`'s value.
#[pyclass(frozen, name = "Graphs", module = "gacar._core")]
pub struct PyGraphs {
    inner: Graphs,
}

impl PyGraphs {
    /// `index` as a graph index, or a `ValueError` naming it.
    fn index(&self, Whole(index): Whole) -> PyResult<usize> {
        usize::try_from(index)
            .ok()
            .filter(|&g| g < self.inner.len())
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "graph index {index} is out of range for {} graphs",
                    self.inner.len()
                ))
            })
    }
}

#[pymethods]
impl PyGraphs {
    /// Checks and stores `graphs`, each `(nodes, output_slots)`, the nodes in evaluation
    /// order as `(activation, aggregation, bias, response, [(slot, weight), ...])`.
    #[new]
    #[pyo3(
        signature = (graphs, inputs=Whole(6), outputs=Whole(2)),
        text_signature = "(graphs, inputs=6, outputs=2)"
    )]
    fn new(
        graphs: Vec<(Vec<NodeTuple>, Vec<Whole>)>,
        inputs: Whole,
        outputs: Whole,
    ) -> PyResult<Self> {
        let specs: Vec<GraphSpec> = graphs
            .into_iter()
            .map(|(nodes, outputs)| GraphSpec {
                nodes: nodes
                    .into_iter()
                    .map(
                        |(activation, aggregation, bias, response, links)| NodeSpec {
                            activation,
                            aggregation,
                            bias: bias.0,
                            response: response.0,
                            links: links.into_iter().map(|(s, w)| (s.0, w.0)).collect(),
                        },
                    )
                    .collect(),
                outputs: outputs.into_iter().map(|Whole(s)| s).collect(),
            })
            .collect();
        let (Ok(n_in), Ok(n_out)) = (usize::try_from(inputs.0), usize::try_from(outputs.0)) else {
            return Err(PyValueError::new_err(format!(
                "graphs need at least 1 input and 1 output, got {} and {}",
                inputs.0, outputs.0
            )));
        };
        Ok(Self {
            inner: Graphs::new(n_in, n_out, &specs)?,
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// What pickling rebuilds the graphs from: every graph's node list (numbers exact),
    /// the inputs and the outputs.
    #[allow(clippy::type_complexity)]
    fn __getnewargs__(&self) -> PyResult<(Vec<(Vec<NodeOut>, Vec<i64>)>, usize, usize)> {
        let graphs = (0..self.inner.len())
            .map(|g| self.graph(Whole(g as i64)))
            .collect::<PyResult<_>>()?;
        Ok((graphs, self.inner.inputs(), self.inner.outputs()))
    }

    /// Inputs of every graph.
    #[getter]
    fn inputs(&self) -> usize {
        self.inner.inputs()
    }

    /// Outputs of every graph.
    #[getter]
    fn outputs(&self) -> usize {
        self.inner.outputs()
    }

    /// Nodes of each graph, inputs excluded.
    #[getter]
    fn nodes(&self) -> Vec<usize> {
        (0..self.inner.len())
            .map(|g| self.inner.nodes_of(g))
            .collect()
    }

    /// Links of each graph.
    #[getter]
    fn links(&self) -> Vec<usize> {
        (0..self.inner.len())
            .map(|g| self.inner.links_of(g))
            .collect()
    }

    /// Graph `index` in the form `Graphs` takes, `(nodes, output_slots)`: what a run
    /// file stores to drive it again without neat-python.
    fn graph(&self, index: Whole) -> PyResult<(Vec<NodeOut>, Vec<i64>)> {
        let g = self.index(index)?;
        let spec = self.inner.spec(g);
        let nodes = spec
            .nodes
            .into_iter()
            .map(|n| (n.activation, n.aggregation, n.bias, n.response, n.links))
            .collect();
        Ok((nodes, spec.outputs))
    }

    /// The graphs at `indices`, in that order (repeats allowed).
    fn select(&self, indices: Vec<Whole>) -> PyResult<Self> {
        let picked: Vec<usize> = indices
            .into_iter()
            .map(|i| self.index(i))
            .collect::<PyResult<_>>()?;
        Ok(Self {
            inner: self.inner.select(&picked)?,
        })
    }

    /// Every graph on every row of `inputs` (float32 `(N, inputs)`), without a car:
    /// float32 `(len, N, outputs)`.
    fn activate<'py>(
        &self,
        py: Python<'py>,
        inputs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f32>>> {
        let view = float32_view("inputs", inputs, 2)?;
        let (rows, width) = (view.shape()[0], view.shape()[1]);
        if width != self.inner.inputs() {
            return Err(PyValueError::new_err(format!(
                "inputs must have shape (N, {}), got {:?}",
                self.inner.inputs(),
                view.shape()
            )));
        }
        let data = view.as_slice()?;
        let out = py.detach(|| self.inner.activate(data))?;
        let shape = [self.inner.len(), rows, self.inner.outputs()];
        numpy::PyArray1::from_vec(py, out).reshape(shape)
    }
}
