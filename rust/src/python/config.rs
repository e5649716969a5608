//! `CarConfig` and `SensorConfig`: immutable settings whose defaults live in the core.

use pyo3::exceptions::{PyAttributeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::car::CarConfig;
use crate::sensors::SensorConfig;

/// Physical parameters of a car (metres, seconds, radians); see the module docs of the
/// car model for what each does. `CarConfig(top_speed=30.0)` changes one, keeping the
/// other defaults.
#[pyclass(frozen, eq, name = "CarConfig", module = "gacar._core")]
#[derive(Clone, PartialEq)]
pub struct PyCarConfig {
    pub inner: CarConfig,
}

impl PyCarConfig {
    /// The documented defaults.
    pub fn default_config() -> Self {
        Self {
            inner: CarConfig::default(),
        }
    }
}

#[pymethods]
impl PyCarConfig {
    #[new]
    #[pyo3(signature = (**values))]
    fn new(values: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut inner = CarConfig::default();
        for (key, value) in values.into_iter().flatten() {
            let name: String = key.extract()?;
            let number: f32 = value.extract().map_err(|_| {
                PyValueError::new_err(format!("car parameter {name} must be a number"))
            })?;
            inner.set(&name, number)?;
        }
        inner.validate()?;
        Ok(Self { inner })
    }

    fn __getattr__(&self, name: &str) -> PyResult<f32> {
        self.inner
            .fields()
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| PyAttributeError::new_err(format!("CarConfig has no field {name:?}")))
    }

    /// The parameters as a plain dict (for the save formats).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.inner.fields() {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// Pickle and copy support: the keyword arguments that rebuild this config exactly.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        Ok((PyTuple::empty(py), self.to_dict(py)?))
    }

    fn __repr__(&self) -> String {
        let fields: Vec<String> = self
            .inner
            .fields()
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect();
        format!("CarConfig({})", fields.join(", "))
    }
}

/// The distance sensors: ray `angles` (radians from the heading, counter-clockwise
/// positive; default right to left -90°, -45°, 0°, 45°, 90°) and their `range` (m).
#[pyclass(frozen, eq, name = "SensorConfig", module = "gacar._core")]
#[derive(Clone, PartialEq)]
pub struct PySensorConfig {
    pub inner: SensorConfig,
}

impl PySensorConfig {
    /// The documented defaults.
    pub fn default_config() -> Self {
        Self {
            inner: SensorConfig::default(),
        }
    }
}

#[pymethods]
impl PySensorConfig {
    #[new]
    #[pyo3(signature = (angles=None, range=None))]
    fn new(angles: Option<Vec<f32>>, range: Option<f32>) -> PyResult<Self> {
        let mut inner = SensorConfig::default();
        if let Some(angles) = angles {
            inner.angles = angles;
        }
        if let Some(range) = range {
            inner.range = range;
        }
        inner.validate()?;
        Ok(Self { inner })
    }

    /// Ray directions (rad).
    #[getter]
    fn angles(&self) -> Vec<f32> {
        self.inner.angles.clone()
    }

    /// Ray range (m).
    #[getter]
    fn range(&self) -> f32 {
        self.inner.range
    }

    /// The settings as a plain dict (for the save formats).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("angles", self.inner.angles.clone())?;
        d.set_item("range", self.inner.range)?;
        Ok(d)
    }

    /// Pickle and copy support: the keyword arguments that rebuild this config exactly.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        Ok((PyTuple::empty(py), self.to_dict(py)?))
    }

    fn __repr__(&self) -> String {
        format!(
            "SensorConfig(angles={:?}, range={})",
            self.inner.angles, self.inner.range
        )
    }
}
