//! What the core answers: typed results whose every measurement is a named attribute, so
//! that a measurement renamed in Rust fails loudly in Python (and in `mypy.stubtest`).

use numpy::PyArray1;
use pyo3::prelude::*;

use super::arrays::padded;
use crate::shard::{seconds, Measurement};
use crate::simulator::{CarRun, Recording};

/// numpy's names (`dtype.str`) of the measurements' element types.
const F64: &str = "<f8";
const I64: &str = "<i8";
const BOOL: &str = "|b1";

/// The per-car measurements a fitness function sees, in this order, each with the numpy
/// dtype of its array: the attributes of `Measurements` besides `steps`.
pub const MEASUREMENTS: [(&str, &str); 9] = [
    ("checkpoint_score", F64),
    ("checkpoints_passed", I64),
    ("crashed", BOOL),
    ("alive_time", F64),
    ("completed", BOOL),
    ("finish_time", F64),
    ("distance", F64),
    ("displacement", F64),
    ("average_speed", F64),
];

/// The road-rule infractions and their dtypes, attributes of `Measurements` too (all
/// zero on a road without rules).
pub const RULE_MEASUREMENTS: [(&str, &str); 6] = [
    ("red_lights", I64),
    ("stop_signs", I64),
    ("pedestrians_hit", I64),
    ("speeding_time", F64),
    ("speeding_distance", F64),
    ("speeding_excess", F64),
];

/// The names of `measurements`, in order.
pub fn names(measurements: &[(&'static str, &str)]) -> Vec<&'static str> {
    measurements.iter().map(|&(name, _)| name).collect()
}

/// Every measurement's dtype by name (`MEASUREMENT_DTYPES` of the module).
pub fn dtypes() -> Vec<(&'static str, &'static str)> {
    MEASUREMENTS
        .iter()
        .chain(&RULE_MEASUREMENTS)
        .copied()
        .collect()
}

/// Per-car measurements, one array of length P per field, cars in order.
#[pyclass(frozen, get_all, name = "Measurements", module = "gacar._core")]
pub struct PyMeasurements {
    /// Sum of the scores of the checkpoints passed.
    checkpoint_score: Py<PyArray1<f64>>,
    /// Number of checkpoints passed.
    checkpoints_passed: Py<PyArray1<i64>>,
    /// Touched a rail.
    crashed: Py<PyArray1<bool>>,
    /// Seconds driven before the crash, finish or time-out.
    alive_time: Py<PyArray1<f64>>,
    /// Passed the last checkpoint.
    completed: Py<PyArray1<bool>>,
    /// Seconds to the finish line; NaN when not reached.
    finish_time: Py<PyArray1<f64>>,
    /// Path length driven (m).
    distance: Py<PyArray1<f64>>,
    /// Straight-line distance from the start (m).
    displacement: Py<PyArray1<f64>>,
    /// distance / alive_time (m/s).
    average_speed: Py<PyArray1<f64>>,
    /// Steps simulated.
    steps: Py<PyArray1<i64>>,
    /// Red lights run (the front crossed a stop line while its light was red).
    red_lights: Py<PyArray1<i64>>,
    /// Stop signs run (crossed without standing still within 4 m before the line).
    stop_signs: Py<PyArray1<i64>>,
    /// Pedestrians hit (0 or 1: a hit ends the run as a crash).
    pedestrians_hit: Py<PyArray1<i64>>,
    /// Seconds driven above the zone's limit plus the rules' tolerance.
    speeding_time: Py<PyArray1<f64>>,
    /// Metres driven above the zone's limit plus the rules' tolerance.
    speeding_distance: Py<PyArray1<f64>>,
    /// The largest speed over the limit (m/s) while speeding; 0 if never.
    speeding_excess: Py<PyArray1<f64>>,
}

impl PyMeasurements {
    /// The arrays of `measurements`.
    pub fn new(py: Python<'_>, measurements: &[Measurement]) -> Self {
        let f64s = |f: fn(&Measurement) -> f64| column(py, measurements, f);
        let bools = |f: fn(&Measurement) -> bool| column(py, measurements, f);
        let ints = |f: fn(&Measurement) -> i64| column(py, measurements, f);
        Self {
            checkpoint_score: f64s(|m| m.checkpoint_score),
            checkpoints_passed: ints(|m| m.checkpoints_passed as i64),
            crashed: bools(|m| m.crashed),
            alive_time: f64s(|m| m.alive_time),
            completed: bools(|m| m.completed),
            finish_time: f64s(|m| m.finish_time),
            distance: f64s(|m| m.distance),
            displacement: f64s(|m| m.displacement),
            average_speed: f64s(|m| m.average_speed),
            steps: ints(|m| m.steps as i64),
            red_lights: ints(|m| m.infractions.red_lights as i64),
            stop_signs: ints(|m| m.infractions.stop_signs as i64),
            pedestrians_hit: ints(|m| m.infractions.pedestrians_hit as i64),
            speeding_time: f64s(|m| seconds(m.infractions.speeding_steps)),
            speeding_distance: f64s(|m| m.infractions.speeding_distance),
            speeding_excess: f64s(|m| m.infractions.speeding_excess),
        }
    }
}

/// One measurement of every car as a numpy array.
fn column<T: numpy::Element>(
    py: Python<'_>,
    measurements: &[Measurement],
    field: fn(&Measurement) -> T,
) -> Py<PyArray1<T>> {
    PyArray1::from_vec(py, measurements.iter().map(field).collect()).unbind()
}

/// One generation's runs: the measurements, the steps simulated, and what was recorded.
/// Recorded sequences are padded past each car's length (NaN for poses and rays, code 0
/// for outputs).
#[pyclass(frozen, get_all, name = "Evaluation", module = "gacar._core")]
pub struct PyEvaluation {
    /// Every car's measurements.
    measurements: Py<PyMeasurements>,
    /// Steps simulated, summed over the cars (stopped cars excluded).
    agent_steps: i64,
    /// `(P, L, 3)` float32 poses `(x, y, heading)`, when recorded.
    poses: Option<Py<PyAny>>,
    /// `(P,)` number of poses of each car, when recorded.
    pose_lengths: Option<Py<PyArray1<i64>>>,
    /// `(P, L, rays)` float32 ray lengths (m) seen from each pose, when recorded.
    rays: Option<Py<PyAny>>,
    /// `(P, T, 2)` int8 command codes (throttle, steer) × `COMMAND_LEVELS`, when recorded.
    outputs: Option<Py<PyAny>>,
    /// `(P,)` number of recorded steps of each car, when recorded.
    output_lengths: Option<Py<PyArray1<i64>>>,
}

impl PyEvaluation {
    /// The result of `runs`, recorded as `rec` asked; `n_rays` is the number of rays.
    pub fn new(py: Python<'_>, runs: &[CarRun], rec: Recording, n_rays: usize) -> PyResult<Self> {
        let measurements: Vec<Measurement> = runs.iter().map(|r| r.measurement).collect();
        let (mut poses, mut pose_lengths, mut rays) = (None, None, None);
        if rec.pose_every.is_some() {
            let rows: Vec<&[f32]> = runs.iter().map(|r| r.poses.as_slice()).collect();
            let (array, lengths) = padded(py, &rows, 3, f32::NAN)?;
            (poses, pose_lengths) = (Some(array), Some(lengths));
        }
        if rec.rays {
            let rows: Vec<&[f32]> = runs.iter().map(|r| r.rays.as_slice()).collect();
            rays = Some(padded(py, &rows, n_rays, f32::NAN)?.0);
        }
        let (mut outputs, mut output_lengths) = (None, None);
        if rec.outputs {
            let rows: Vec<&[i8]> = runs.iter().map(|r| r.outputs.as_slice()).collect();
            let (array, lengths) = padded(py, &rows, 2, 0i8)?;
            (outputs, output_lengths) = (Some(array), Some(lengths));
        }
        Ok(Self {
            measurements: Py::new(py, PyMeasurements::new(py, &measurements))?,
            agent_steps: measurements.iter().map(|m| m.steps as i64).sum(),
            poses,
            pose_lengths,
            rays,
            outputs,
            output_lengths,
        })
    }
}
