//! `CarConfig` and `SensorConfig`: immutable settings whose defaults live in the core
//! (`CarConfig` is the core's own struct, its fields Python attributes).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyTuple};

use super::arrays::Real;
use crate::car::CarConfig;
use crate::sensors::{Channel, SensorConfig};

#[pymethods]
impl CarConfig {
    /// Physical parameters of a car (metres, seconds, radians); see the car model's module
    /// docs for what each does. `CarConfig(top_speed=30.0)` changes one, keeping the
    /// other defaults.
    #[new]
    #[pyo3(signature = (**values))]
    fn py_new(values: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut car = CarConfig::default();
        for (key, value) in values.into_iter().flatten() {
            let name: String = key.extract()?;
            if value.is_instance_of::<PyBool>() {
                return Err(PyValueError::new_err(format!(
                    "car parameter {name} must be a number, not a boolean"
                )));
            }
            let number: f32 = value.extract().map_err(|_| {
                PyValueError::new_err(format!("car parameter {name} must be a number"))
            })?;
            car.set(&name, number)?;
        }
        car.validate()?;
        Ok(car)
    }

    /// The parameters as a plain dict (for the save formats).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.fields() {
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
            .fields()
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect();
        format!("CarConfig({})", fields.join(", "))
    }
}

/// The distance sensors: ray `angles` (radians from the heading, counter-clockwise
/// positive; default right to left -90°, -45°, 0°, 45°, 90°), their `range` (m), and the
/// rule `channels` after the rays and the speed (names from `SENSOR_CHANNELS`, in the
/// order given; default none). The network inputs are one per ray, the speed, then each
/// channel's: `speed_limit` (1: the zone's limit over the top speed, 1 without one),
/// `stop_line` (6: the next stop line's distance over the range, 1 when none is within
/// range, then red, yellow, green, stop sign, occupied crossing one-hot, all zero for
/// none, a stop sign already stood still at or a crossing nobody walks on).
#[pyclass(frozen, eq, name = "SensorConfig", module = "gacar._core")]
#[derive(Clone, PartialEq)]
pub struct PySensorConfig {
    pub inner: SensorConfig,
}

/// The car and sensor settings a constructor was given, the defaults for those it was not.
pub fn settings_or_defaults(
    py: Python<'_>,
    car: Option<Py<CarConfig>>,
    sensors: Option<Py<PySensorConfig>>,
) -> PyResult<(Py<CarConfig>, Py<PySensorConfig>)> {
    let car = match car {
        Some(c) => c,
        None => Py::new(py, CarConfig::default())?,
    };
    let sensors = match sensors {
        Some(s) => s,
        None => Py::new(
            py,
            PySensorConfig {
                inner: SensorConfig::default(),
            },
        )?,
    };
    Ok((car, sensors))
}

#[pymethods]
impl PySensorConfig {
    #[new]
    #[pyo3(signature = (angles=None, range=None, channels=None))]
    fn new(
        angles: Option<Vec<Real>>,
        range: Option<Real>,
        channels: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let mut inner = SensorConfig::default();
        if let Some(angles) = angles {
            inner.angles = angles.iter().map(|&Real(a)| a as f32).collect();
        }
        if let Some(Real(range)) = range {
            inner.range = range as f32;
        }
        for name in channels.into_iter().flatten() {
            inner.channels.push(Channel::named(&name)?);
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

    /// The rule channels, by name, in input order.
    #[getter]
    fn channels(&self) -> Vec<&'static str> {
        self.inner.channels.iter().map(|c| c.name()).collect()
    }

    /// Number of network inputs these sensors produce.
    #[getter]
    fn inputs(&self) -> usize {
        self.inner.inputs()
    }

    /// The settings as a plain dict (for the save formats).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("angles", self.inner.angles.clone())?;
        d.set_item("range", self.inner.range)?;
        d.set_item("channels", self.channels())?;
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
            "SensorConfig(angles={:?}, range={}, channels={:?})",
            self.inner.angles,
            self.inner.range,
            self.channels()
        )
    }
}
