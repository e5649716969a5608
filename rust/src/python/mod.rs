//! The `gacar._core` extension module: thin pyo3 wrappers over the core.

mod arrays;
mod batch;
mod config;
mod imitation;
mod results;
mod simulator;
mod track;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::IntoPyDict;

/// Number of genome values of a network with these layer sizes.
#[pyfunction]
fn genome_size(layers: Vec<arrays::Whole>) -> PyResult<usize> {
    Ok(crate::network::Mlp::new(&simulator::layer_sizes(&layers)?)?.genome_size())
}

/// Whole simulation steps in `seconds` (rounded to the nearest, at least one): how the
/// core turns every `max_time` into steps.
#[pyfunction]
fn steps_in(seconds: arrays::Real) -> PyResult<u32> {
    Ok(crate::shard::steps_in(seconds.0)?)
}

impl From<crate::error::InputError> for PyErr {
    fn from(e: crate::error::InputError) -> Self {
        PyValueError::new_err(e.0)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STEPS_PER_SECOND", crate::shard::STEPS_PER_SECOND)?;
    m.add("COMMAND_LEVELS", crate::car::COMMAND_LEVELS as u32)?;
    m.add("MAX_LAYER_SIZE", crate::network::MAX_LAYER_SIZE)?;
    m.add("MAX_LAYERS", crate::network::MAX_LAYERS)?;
    m.add("MAX_RAILS", crate::track::MAX_RAILS)?;
    m.add("MAX_RAIL_OVERLAPS", crate::overlaps::MAX_OVERLAPS)?;
    m.add("MAX_THREADS", simulator::MAX_THREADS)?;
    m.add("MAX_CARS", batch::MAX_CARS)?;
    m.add_function(wrap_pyfunction!(genome_size, m)?)?;
    m.add_function(wrap_pyfunction!(steps_in, m)?)?;
    m.add_function(wrap_pyfunction!(simulator::evaluate_panel, m)?)?;
    m.add_function(wrap_pyfunction!(imitation::mlp_outputs, m)?)?;
    m.add_function(wrap_pyfunction!(imitation::fit_mlp, m)?)?;
    m.add("MAX_EPOCHS", crate::imitation::MAX_EPOCHS)?;
    m.add_class::<track::PyTrack>()?;
    m.add_class::<track::PyRules>()?;
    m.add_class::<crate::car::CarConfig>()?;
    m.add_class::<config::PySensorConfig>()?;
    m.add_class::<simulator::PySimulator>()?;
    m.add_class::<simulator::PyGraphs>()?;
    m.add_class::<batch::PyBatchSim>()?;
    m.add_class::<results::PyMeasurements>()?;
    m.add_class::<results::PyEvaluation>()?;
    m.add("MEASUREMENTS", results::names(&results::MEASUREMENTS))?;
    m.add(
        "RULE_MEASUREMENTS",
        results::names(&results::RULE_MEASUREMENTS),
    )?;
    m.add(
        "MEASUREMENT_DTYPES",
        results::dtypes().into_py_dict(m.py())?,
    )?;
    m.add("SENSOR_CHANNELS", crate::sensors::Channel::NAMES.to_vec())?;
    m.add("STOPPED_SPEED", crate::rules::STOPPED_SPEED)?;
    m.add("STOP_REACH", crate::rules::STOP_REACH)?;
    m.add("ACTIVATIONS", crate::graph::Activation::NAMES.to_vec())?;
    Ok(())
}
