//! The `gacar._core` extension module: thin pyo3 wrappers over the core.

mod arrays;
mod batch;
mod config;
mod simulator;
mod track;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Number of genome values of a network with these layer sizes.
#[pyfunction]
fn genome_size(layers: Vec<i64>) -> PyResult<usize> {
    if layers.len() < 2 || layers.iter().any(|&n| n < 1) {
        return Err(PyValueError::new_err(format!(
            "layers must list two or more positive sizes, got {layers:?}"
        )));
    }
    let layers: Vec<usize> = layers.iter().map(|&n| n as usize).collect();
    Ok(crate::network::genome_size(&layers))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STEPS_PER_SECOND", crate::fleet::STEPS_PER_SECOND)?;
    m.add("COMMAND_LEVELS", crate::car::COMMAND_LEVELS as u32)?;
    m.add_function(wrap_pyfunction!(genome_size, m)?)?;
    m.add_class::<track::PyTrack>()?;
    m.add_class::<config::PyCarConfig>()?;
    m.add_class::<config::PySensorConfig>()?;
    m.add_class::<simulator::PySimulator>()?;
    m.add_class::<batch::PyBatchWorld>()?;
    Ok(())
}
