//! Conversions between numpy arrays and the core's plain vectors, with errors that name
//! the argument, say what was wrong and what is accepted.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::fleet::Measurement;

/// Any array-like of numbers as a C-contiguous float64 array with `ndim` dimensions whose
/// trailing dimensions are `trailing` (a `None` entry accepts any size).
pub fn float64_array(
    name: &str,
    value: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = value.py();
    let np = py.import("numpy")?;
    let converted = np
        .call_method1("asarray", (value,))
        .and_then(|a| {
            let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
            if !"biuf".contains(&kind) {
                return Err(PyValueError::new_err(""));
            }
            np.call_method1("ascontiguousarray", (a, np.getattr("float64")?))
        })
        .map_err(|_| PyValueError::new_err(format!("{name} must be an array of numbers")))?;
    let array = converted
        .cast::<numpy::PyArrayDyn<f64>>()
        .map_err(|_| PyValueError::new_err(format!("{name} must be an array of numbers")))?;
    let dims = array.shape().to_vec();
    let fits = dims.len() == shape.len()
        && dims
            .iter()
            .zip(shape)
            .all(|(d, s)| s.is_none_or(|s| s == *d));
    if !fits {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("N".to_string(), |s| s.to_string()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "{name} must have shape ({}), got {dims:?}",
            want.join(", ")
        )));
    }
    let data = array.readonly().as_slice()?.to_vec();
    Ok((data, dims))
}

/// A float32 array with exactly `ndim` dimensions, taken as it is (no silent conversion:
/// genomes and actions of another dtype are refused).
pub fn float32_view<'py>(
    name: &str,
    value: &Bound<'py, PyAny>,
    ndim: usize,
) -> PyResult<numpy::PyReadonlyArrayDyn<'py, f32>> {
    let dtype = value
        .getattr("dtype")
        .and_then(|d| d.str())
        .map(|s| s.to_string())
        .unwrap_or_else(|_| {
            value
                .get_type()
                .name()
                .map_or("?".into(), |n| n.to_string())
        });
    let array = value.cast::<numpy::PyArrayDyn<f32>>().map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a numpy float32 array with {ndim} dimensions, got {dtype}"
        ))
    })?;
    if array.ndim() != ndim {
        return Err(PyValueError::new_err(format!(
            "{name} must have {ndim} dimensions, got shape {:?}",
            array.shape()
        )));
    }
    let view = array.try_readonly()?;
    if !view.is_c_contiguous() {
        return Err(PyValueError::new_err(format!(
            "{name} must be C-contiguous (use numpy.ascontiguousarray)"
        )));
    }
    Ok(view)
}

/// Per-car measurements as a dict of numpy arrays, one entry per field.
pub fn measurements_dict<'py>(
    py: Python<'py>,
    measurements: &[Measurement],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f64s =
        |f: fn(&Measurement) -> f64| PyArray1::from_vec(py, measurements.iter().map(f).collect());
    let bools =
        |f: fn(&Measurement) -> bool| PyArray1::from_vec(py, measurements.iter().map(f).collect());
    d.set_item("checkpoint_score", f64s(|m| m.checkpoint_score))?;
    d.set_item(
        "checkpoints_passed",
        PyArray1::from_vec(
            py,
            measurements
                .iter()
                .map(|m| m.checkpoints_passed as i64)
                .collect(),
        ),
    )?;
    d.set_item("crashed", bools(|m| m.crashed))?;
    d.set_item("alive_time", f64s(|m| m.alive_time))?;
    d.set_item("completed", bools(|m| m.completed))?;
    d.set_item("finish_time", f64s(|m| m.finish_time))?;
    d.set_item("distance", f64s(|m| m.distance))?;
    d.set_item("displacement", f64s(|m| m.displacement))?;
    d.set_item("average_speed", f64s(|m| m.average_speed))?;
    d.set_item(
        "steps",
        PyArray1::from_vec(py, measurements.iter().map(|m| m.steps as i64).collect()),
    )?;
    Ok(d)
}

/// Per-car sequences of `width`-wide rows, padded with NaN into one `(P, T, width)` array,
/// and their lengths `(P,)`.
pub fn padded<'py>(
    py: Python<'py>,
    rows: &[&[f32]],
    width: usize,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyArray1<i64>>)> {
    let lengths: Vec<i64> = rows.iter().map(|r| (r.len() / width) as i64).collect();
    let longest = lengths.iter().copied().max().unwrap_or(0) as usize;
    let mut flat = vec![f32::NAN; rows.len() * longest * width];
    for (i, r) in rows.iter().enumerate() {
        flat[i * longest * width..i * longest * width + r.len()].copy_from_slice(r);
    }
    let array = PyArray1::from_vec(py, flat).reshape([rows.len(), longest, width])?;
    Ok((array.into_any(), PyArray1::from_vec(py, lengths)))
}

/// A `(rows, cols)` float32 array from flat data.
pub fn matrix<'py>(
    py: Python<'py>,
    data: Vec<f32>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let rows = data.len() / cols.max(1);
    PyArray1::from_vec(py, data).reshape([rows, cols])
}
