//! Behaviour cloning's two core functions (see `crate::imitation`): a network's outputs
//! for rows of inputs, and a fit of a network to a teacher's outputs.

use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::arrays::{float32_view, matrix, Real, Whole};
use super::simulator::layer_sizes;
use crate::imitation::{self, Fitting};
use crate::network::Mlp;

/// The network of `layers` and a flat float32 copy of `genome`, checked against it.
fn network(layers: &[Whole], genome: &Bound<'_, PyAny>) -> PyResult<(Mlp, Vec<f32>)> {
    let mlp = Mlp::new(&layer_sizes(layers)?)?;
    let genome = float32_view("genome", genome, 1)?.as_slice()?.to_vec();
    Ok((mlp, genome))
}

/// A float32 `(N, width)` array's values, row after row.
fn rows(name: &str, value: &Bound<'_, PyAny>, width: usize) -> PyResult<Vec<f32>> {
    let view = float32_view(name, value, 2)?;
    if view.shape()[1] != width {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, {width}), got {:?}",
            view.shape()
        )));
    }
    Ok(view.as_slice()?.to_vec())
}

/// The outputs `(N, outputs)` of the network `genome` (float32, an MLP of `layers`) for
/// each row of `inputs` (float32 `(N, inputs)`), as a car's network computes them.
#[pyfunction]
pub fn mlp_outputs<'py>(
    py: Python<'py>,
    layers: Vec<Whole>,
    genome: &Bound<'py, PyAny>,
    inputs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (mlp, genome) = network(&layers, genome)?;
    let inputs = rows("inputs", inputs, mlp.inputs())?;
    let out = py.detach(|| imitation::outputs(&mlp, &genome, &inputs))?;
    matrix(py, out, mlp.outputs())
}

/// `genome` fitted to `targets` (float32 `(N, outputs)`) for `inputs` (float32
/// `(N, inputs)`) by least squares: `epochs` passes of mini-batch Adam, batches of about
/// `batch` rows, step size `learning_rate`. The same data give the same genome bit for
/// bit on every machine.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn fit_mlp<'py>(
    py: Python<'py>,
    layers: Vec<Whole>,
    genome: &Bound<'py, PyAny>,
    inputs: &Bound<'py, PyAny>,
    targets: &Bound<'py, PyAny>,
    epochs: Whole,
    batch: Whole,
    learning_rate: Real,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let (mlp, genome) = network(&layers, genome)?;
    let inputs = rows("inputs", inputs, mlp.inputs())?;
    let targets = rows("targets", targets, mlp.outputs())?;
    let count = |name: &str, Whole(v): Whole| {
        usize::try_from(v)
            .map_err(|_| PyValueError::new_err(format!("{name} must be >= 0, got {v}")))
    };
    let fitting = Fitting {
        epochs: count("epochs", epochs)?,
        batch: count("batch", batch)?,
        learning_rate: learning_rate.0 as f32,
    };
    let fitted = py.detach(|| imitation::fit(&mlp, &genome, &inputs, &targets, &fitting))?;
    Ok(PyArray1::from_vec(py, fitted))
}
