//! `Track`: rails, checkpoints, scores, start pose and finish line, validated once.

use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::arrays::{float64_array, Whole};
use crate::track::Track;

fn rows4(flat: Vec<f64>) -> Vec<[f64; 4]> {
    flat.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// A track for the simulator. `rails (S, 4)` and `checkpoints (C, 4)` are segments
/// `(x1, y1, x2, y2)` in metres, `scores (C,)` what each checkpoint is worth (in driving
/// order), `start` the pose `(x, y, heading)` with heading in radians counter-clockwise
/// from +x, and `finish` the index of the checkpoint that ends a car's run (default: the
/// last one).
#[pyclass(frozen, name = "Track", module = "gacar._core")]
pub struct PyTrack {
    pub inner: Arc<Track>,
}

#[pymethods]
impl PyTrack {
    #[new]
    #[pyo3(signature = (*, rails, checkpoints, scores, start, finish=None))]
    fn new(
        rails: &Bound<'_, PyAny>,
        checkpoints: &Bound<'_, PyAny>,
        scores: &Bound<'_, PyAny>,
        start: &Bound<'_, PyAny>,
        finish: Option<Whole>,
    ) -> PyResult<Self> {
        let (rails, _) = float64_array("rails", rails, &[None, Some(4)])?;
        let (lines, _) = float64_array("checkpoints", checkpoints, &[None, Some(4)])?;
        let (scores, _) = float64_array("scores", scores, &[None])?;
        let (start, _) = float64_array("start", start, &[Some(3)])?;
        let finish = finish
            .map(|Whole(f)| {
                usize::try_from(f).map_err(|_| {
                    PyValueError::new_err(format!(
                        "finish must be a checkpoint index >= 0, got {f}"
                    ))
                })
            })
            .transpose()?;
        let track = Track::new(
            rows4(rails),
            rows4(lines),
            scores,
            [start[0], start[1], start[2]],
            finish,
        )?;
        Ok(Self {
            inner: Arc::new(track),
        })
    }

    /// Rail segments `(S, 4)`.
    #[getter]
    fn rails<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        readonly(py, self.inner.rails().as_flattened(), Some(4))
    }

    /// Checkpoint lines `(C, 4)`, in driving order.
    #[getter]
    fn checkpoints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        readonly(py, self.inner.checkpoint_lines().as_flattened(), Some(4))
    }

    /// Checkpoint scores `(C,)`.
    #[getter]
    fn scores<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let scores: Vec<f64> = self.inner.checkpoints().iter().map(|c| c.score).collect();
        readonly(py, &scores, None)
    }

    /// Start pose `(x, y, heading)`.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        readonly(py, &self.inner.start(), None)
    }

    /// Index of the finish checkpoint, or None (the last checkpoint ends the run).
    #[getter]
    fn finish(&self) -> Option<usize> {
        self.inner.finish()
    }

    /// Pickle and copy support: the keyword arguments that rebuild this track exactly.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("rails", self.rails(py)?)?;
        kwargs.set_item("checkpoints", self.checkpoints(py)?)?;
        kwargs.set_item("scores", self.scores(py)?)?;
        kwargs.set_item("start", self.start(py)?)?;
        kwargs.set_item("finish", self.finish())?;
        Ok((PyTuple::empty(py), kwargs))
    }

    fn __repr__(&self) -> String {
        format!(
            "Track({} rails, {} checkpoints, finish={:?})",
            self.inner.rails().len(),
            self.inner.checkpoints().len(),
            self.inner.finish()
        )
    }
}

/// A read-only numpy copy, 2-D with `cols` columns when given.
fn readonly<'py>(
    py: Python<'py>,
    data: &[f64],
    cols: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let array = PyArray1::from_slice(py, data);
    let array = match cols {
        Some(c) => array.reshape([data.len() / c, c])?.into_any(),
        None => array.into_any(),
    };
    array.getattr("flags")?.setattr("writeable", false)?;
    Ok(array)
}
