//! Conversions between numpy arrays and the core's plain vectors, with errors that name
//! the argument, say what was wrong and what is accepted.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBool;

/// A real number from Python (an `int`, a `float` or a numpy number), never a `bool`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Real(pub f64);

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        refuse_bool(obj, "a number")?;
        obj.extract::<f64>().map(Real)
    }
}

/// A whole number from Python (an `int` or a numpy integer), never a `bool`: booleans are
/// not numbers anywhere in gacar. A bool gets pyo3's "argument '…':" prefix and this text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Whole(pub i64);

impl<'a, 'py> FromPyObject<'a, 'py> for Whole {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        refuse_bool(obj, "a whole number")?;
        obj.extract::<i64>().map(Whole).map_err(|err| {
            if err.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) {
                PyValueError::new_err(format!(
                    "expected a whole number of at most 64 bits, got {}",
                    short(obj)
                ))
            } else {
                err
            }
        })
    }
}

/// `obj`'s repr for a message, cut to 40 characters.
fn short(obj: Borrowed<'_, '_, PyAny>) -> String {
    let text = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    match text.char_indices().nth(40) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text,
    }
}

/// A `TypeError` saying that `expected` was wanted when `obj` is a `bool`.
fn refuse_bool(obj: Borrowed<'_, '_, PyAny>, expected: &str) -> PyResult<()> {
    if obj.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "expected {expected}, got the boolean {}",
            obj.repr()?
        )));
    }
    Ok(())
}

/// Any array-like of numbers as a C-contiguous float64 array with `ndim` dimensions whose
/// trailing dimensions are `trailing` (a `None` entry accepts any size).
pub fn float64_array(
    name: &str,
    value: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    // A C-contiguous float64 array (what the envs pass every step) is taken as it is,
    // without asking numpy to convert it.
    if let Ok(array) = value.cast::<numpy::PyArrayDyn<f64>>() {
        if array.is_c_contiguous() {
            return shaped(name, array, shape);
        }
    }
    let py = value.py();
    let np = py.import("numpy")?;
    let converted = np
        .call_method1("asarray", (value,))
        .and_then(|a| {
            let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
            if !"iuf".contains(&kind) {
                return Err(PyValueError::new_err(""));
            }
            np.call_method1("ascontiguousarray", (a, np.getattr("float64")?))
        })
        .map_err(|_| {
            PyValueError::new_err(format!("{name} must be an array of numbers (not booleans)"))
        })?;
    let array = converted
        .cast::<numpy::PyArrayDyn<f64>>()
        .map_err(|_| PyValueError::new_err(format!("{name} must be an array of numbers")))?;
    shaped(name, array, shape)
}

/// The values of `array` when its shape fits `shape` (as [`float64_array`] says), else an
/// error naming `name`.
fn shaped(
    name: &str,
    array: &Bound<'_, numpy::PyArrayDyn<f64>>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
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

/// Per-car sequences of `width`-wide rows, padded with `fill` into one `(P, T, width)`
/// array, and their lengths `(P,)`.
pub fn padded<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    rows: &[&[T]],
    width: usize,
    fill: T,
) -> PyResult<(Py<PyAny>, Py<PyArray1<i64>>)> {
    let lengths: Vec<i64> = rows.iter().map(|r| (r.len() / width) as i64).collect();
    let longest = lengths.iter().copied().max().unwrap_or(0) as usize;
    let mut flat = vec![fill; rows.len() * longest * width];
    for (i, r) in rows.iter().enumerate() {
        flat[i * longest * width..i * longest * width + r.len()].copy_from_slice(r);
    }
    let array = PyArray1::from_vec(py, flat).reshape([rows.len(), longest, width])?;
    Ok((
        array.into_any().unbind(),
        PyArray1::from_vec(py, lengths).unbind(),
    ))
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
