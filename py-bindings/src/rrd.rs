//! Reading `.rrd` files back for `quadgym.logs.read_rrd`: `quadgym_logs::read_rrd` decodes the file with the GIL
//! released; the columns become numpy arrays here (dense columns) or nested lists (rows of different shapes).

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use quadgym_logs::{Column, Nested};

use crate::errors::{Kind, py_error};

fn nested_to_py<'py>(py: Python<'py>, value: &Nested) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Nested::Number(v) => v.into_pyobject(py)?.into_any(),
        Nested::Text(s) => s.into_pyobject(py)?.into_any(),
        Nested::List(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(nested_to_py(py, item)?)?;
            }
            list.into_any()
        }
    })
}

fn column_to_py<'py>(py: Python<'py>, column: &Column) -> PyResult<Bound<'py, PyAny>> {
    match column {
        Column::Dense { shape, values } => Ok(PyArray1::from_slice(py, values)
            .reshape(shape.clone())
            .map_err(|e| py_error(py, Kind::Internal, e.to_string()))?
            .into_any()),
        Column::Ragged(rows) => {
            let list = PyList::empty(py);
            for row in rows {
                list.append(nested_to_py(py, row)?)?;
            }
            Ok(list.into_any())
        }
    }
}

/// `{recording id: {entity path: {"step": int64 (n,), "sim_time": float64 (n,) s, other timelines: int64,
/// "<Archetype:component>": float64 (n, ...) or a list of rows}}}`, recordings in file order. Errors:
/// `LogFileError` naming the file.
#[pyfunction]
pub fn read_rrd_columns<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyDict>> {
    let path = std::path::PathBuf::from(path);
    // `read_rrd` turns any panic of the decoder into an error itself.
    let contents = py
        .detach(|| quadgym_logs::read_rrd(&path))
        .map_err(|e| py_error(py, Kind::LogFile, e.to_string()))?;
    let out = PyDict::new(py);
    for (recording, entities) in &contents {
        let by_entity = PyDict::new(py);
        for (entity, columns) in entities {
            let d = PyDict::new(py);
            for (name, times) in &columns.timelines {
                if name == "sim_time" {
                    #[allow(clippy::cast_precision_loss)] // nanoseconds to seconds
                    let secs: Vec<f64> = times.iter().map(|&ns| ns as f64 / 1e9).collect();
                    d.set_item(name, PyArray1::from_vec(py, secs))?;
                } else {
                    d.set_item(name, PyArray1::from_slice(py, times))?;
                }
            }
            for (name, column) in &columns.components {
                d.set_item(name, column_to_py(py, column)?)?;
            }
            by_entity.set_item(entity, d)?;
        }
        out.set_item(recording, by_entity)?;
    }
    Ok(out)
}
