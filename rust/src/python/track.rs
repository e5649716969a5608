//! `Track`: rails, checkpoints, scores, start pose and finish line, validated once.

use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::arrays::{float64_array, Real, Whole};
use crate::geometry::Vec2;
use crate::rules::{Control, LightTiming, LimitSign, Rules, StopLine, Walker};
use crate::track::Track;

fn rows4(flat: Vec<f64>) -> Vec<[f64; 4]> {
    flat.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// A track for the simulator. `rails (S, 4)` and `checkpoints (C, 4)` are segments
/// `(x1, y1, x2, y2)` in metres, `scores (C,)` what each checkpoint is worth (in driving
/// order), `start` the pose `(x, y, heading)` with heading in radians counter-clockwise
/// from +x, `finish` the index of the checkpoint that ends a car's run (default: the
/// last one), and `rules` the road's rules (default: none).
#[pyclass(frozen, name = "Track", module = "gacar._core")]
pub struct PyTrack {
    pub inner: Arc<Track>,
}

#[pymethods]
impl PyTrack {
    #[new]
    #[pyo3(signature = (*, rails, checkpoints, scores, start, finish=None, rules=None))]
    fn new(
        rails: &Bound<'_, PyAny>,
        checkpoints: &Bound<'_, PyAny>,
        scores: &Bound<'_, PyAny>,
        start: &Bound<'_, PyAny>,
        finish: Option<Whole>,
        rules: Option<PyRef<'_, PyRules>>,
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
        let track = match rules {
            Some(rules) => track.with_rules(rules.inner.clone())?,
            None => track,
        };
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

    /// The road's rules, or None.
    #[getter]
    fn rules(&self) -> Option<PyRules> {
        self.inner.rules().map(|r| PyRules { inner: r.clone() })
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
        kwargs.set_item("rules", self.rules())?;
        Ok((PyTuple::empty(py), kwargs))
    }

    fn __repr__(&self) -> String {
        format!(
            "Track({} rails, {} checkpoints, finish={:?}, rules={})",
            self.inner.rails().len(),
            self.inner.checkpoints().len(),
            self.inner.finish(),
            if self.inner.rules().is_some() {
                "yes"
            } else {
                "none"
            }
        )
    }
}

/// Stop-line kind codes in `Rules.stop_lines`' fifth column.
const STOP_SIGN: f64 = 0.0;
const LIGHT: f64 = 1.0;
const CROSSING: f64 = 2.0;

/// A road's rules, as rows of plain numbers (metres, seconds, m/s), lines in driving
/// order: `limit_signs (Z, 5)` rows `x1, y1, x2, y2, limit` (a sign line across the road
/// starting a zone of that limit, `inf` for none); `stop_lines (K, 9)` rows `x1, y1, x2,
/// y2, kind, green, yellow, red, offset` (kind 0: a stop sign, its timing 0; kind 1: a
/// traffic light cycling green, yellow, red, at `offset` s into its cycle at time 0;
/// kind 2: a zebra crossing, green and yellow its first pedestrian and their number);
/// `pedestrians (W, 8)` rows `x1, y1, x2, y2, speed, wait, offset, radius` (a pedestrian
/// disc walking to and fro between the two points, waiting `wait` s at each end, `offset`
/// s into its walk at time 0); `tolerance` the speed over a limit (m/s) that is not yet
/// speeding (None: 0). Times are each car's own clock from its start.
#[pyclass(frozen, name = "Rules", module = "gacar._core")]
#[derive(Clone)]
pub struct PyRules {
    pub inner: Rules,
}

fn point(x: f64, y: f64) -> Vec2 {
    Vec2::new(x as f32, y as f32)
}

#[pymethods]
impl PyRules {
    #[new]
    #[pyo3(signature = (*, limit_signs=None, stop_lines=None, pedestrians=None, tolerance=None))]
    fn new(
        limit_signs: Option<&Bound<'_, PyAny>>,
        stop_lines: Option<&Bound<'_, PyAny>>,
        pedestrians: Option<&Bound<'_, PyAny>>,
        tolerance: Option<Real>,
    ) -> PyResult<Self> {
        let rows = |name: &str, value: Option<&Bound<'_, PyAny>>, width: usize| {
            value.map_or(Ok(Vec::new()), |v| {
                float64_array(name, v, &[None, Some(width)]).map(|(flat, _)| {
                    flat.chunks_exact(width)
                        .map(<[f64]>::to_vec)
                        .collect::<Vec<_>>()
                })
            })
        };
        let limits = rows("limit_signs", limit_signs, 5)?
            .iter()
            .map(|r| LimitSign {
                a: point(r[0], r[1]),
                b: point(r[2], r[3]),
                limit: r[4] as f32,
            })
            .collect();
        let mut lines = Vec::new();
        for r in rows("stop_lines", stop_lines, 9)? {
            let control = if r[4] == STOP_SIGN {
                Control::StopSign
            } else if r[4] == CROSSING {
                let whole = |v: f64| v.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&v);
                if !(whole(r[5]) && whole(r[6])) {
                    return Err(PyValueError::new_err(format!(
                        "a crossing's first pedestrian and count (columns 5, 6) must be whole \
                         numbers >= 0, got {} and {}",
                        r[5], r[6]
                    )));
                }
                Control::Crossing {
                    first: r[5] as u32,
                    count: r[6] as u32,
                }
            } else if r[4] == LIGHT {
                Control::Light(LightTiming {
                    green: r[5],
                    yellow: r[6],
                    red: r[7],
                    offset: r[8],
                })
            } else {
                return Err(PyValueError::new_err(format!(
                    "stop_lines' kind (column 4) must be 0 (stop sign), 1 (light) or 2 \
                     (crossing), got {}",
                    r[4]
                )));
            };
            lines.push(StopLine {
                a: point(r[0], r[1]),
                b: point(r[2], r[3]),
                control,
            });
        }
        let walkers = rows("pedestrians", pedestrians, 8)?
            .iter()
            .map(|r| Walker {
                from: point(r[0], r[1]),
                to: point(r[2], r[3]),
                speed: r[4],
                wait: r[5],
                offset: r[6],
                radius: r[7] as f32,
            })
            .collect();
        Ok(Self {
            inner: Rules::new(
                limits,
                lines,
                walkers,
                tolerance.map_or(0.0, |t| t.0) as f32,
            )?,
        })
    }

    /// `(Z, 5)` speed-limit signs `x1, y1, x2, y2, limit`.
    #[getter]
    fn limit_signs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .inner
            .limits()
            .iter()
            .flat_map(|s| [s.a.x, s.a.y, s.b.x, s.b.y, s.limit].map(|v| v as f64))
            .collect();
        readonly(py, &flat, Some(5))
    }

    /// `(K, 9)` stop lines `x1, y1, x2, y2, kind, green, yellow, red, offset`.
    #[getter]
    fn stop_lines<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .inner
            .stop_lines()
            .iter()
            .flat_map(|l| {
                let ends = [l.a.x, l.a.y, l.b.x, l.b.y].map(|v| v as f64);
                let control = match l.control {
                    Control::StopSign => [STOP_SIGN, 0.0, 0.0, 0.0, 0.0],
                    Control::Light(t) => [LIGHT, t.green, t.yellow, t.red, t.offset],
                    Control::Crossing { first, count } => {
                        [CROSSING, first as f64, count as f64, 0.0, 0.0]
                    }
                };
                ends.into_iter().chain(control)
            })
            .collect();
        readonly(py, &flat, Some(9))
    }

    /// `(W, 8)` pedestrians `x1, y1, x2, y2, speed, wait, offset, radius`.
    #[getter]
    fn pedestrians<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .inner
            .walkers()
            .iter()
            .flat_map(|w| {
                let ends = [w.from.x, w.from.y, w.to.x, w.to.y].map(|v| v as f64);
                ends.into_iter()
                    .chain([w.speed, w.wait, w.offset, w.radius as f64])
            })
            .collect();
        readonly(py, &flat, Some(8))
    }

    /// Speed over a limit that is not yet speeding (m/s).
    #[getter]
    fn tolerance(&self) -> f32 {
        self.inner.tolerance()
    }

    /// Where each pedestrian is at time `t` (s), `(W, 2)`.
    fn pedestrian_positions<'py>(&self, py: Python<'py>, t: Real) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = self
            .inner
            .walkers()
            .iter()
            .flat_map(|w| {
                let p = w.position(t.0);
                [p.x as f64, p.y as f64]
            })
            .collect();
        readonly(py, &flat, Some(2))
    }

    /// What stands at each stop line at time `t` (s), a code per line: 0 red, 1 yellow,
    /// 2 green, 3 stop sign, 4 a crossing someone walks on, 5 a crossing nobody does.
    fn signals(&self, t: Real) -> Vec<u32> {
        use crate::rules::Signal;
        self.inner
            .stop_lines()
            .iter()
            .map(|l| match self.inner.signal(l, t.0) {
                Signal::Red => 0,
                Signal::Yellow => 1,
                Signal::Green => 2,
                // Cleared is a car's own reading of a stop sign; the road's is Stop.
                Signal::Stop | Signal::Cleared => 3,
                Signal::Occupied => 4,
                Signal::Clear => 5,
            })
            .collect()
    }

    /// Pickle and copy support: the keyword arguments that rebuild these rules exactly.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("limit_signs", self.limit_signs(py)?)?;
        kwargs.set_item("stop_lines", self.stop_lines(py)?)?;
        kwargs.set_item("pedestrians", self.pedestrians(py)?)?;
        kwargs.set_item("tolerance", self.tolerance())?;
        Ok((PyTuple::empty(py), kwargs))
    }

    fn __repr__(&self) -> String {
        format!(
            "Rules({} limit signs, {} stop lines, {} pedestrians, tolerance={})",
            self.inner.limits().len(),
            self.inner.stop_lines().len(),
            self.inner.walkers().len(),
            self.inner.tolerance()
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
