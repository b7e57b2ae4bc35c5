//! numpy conversions: anything array-like in, float64 arrays out.

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyAny;

use crate::error::{invalid, Result};

static ASCONTIGUOUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `obj` as a C-contiguous float64 numpy array (lists and other dtypes converted).
fn as_f64<'py>(obj: &Bound<'py, PyAny>, name: &str) -> Result<PyReadonlyArrayDyn<'py, f64>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        if a.is_c_contiguous() {
            return Ok(a.readonly());
        }
    }
    let f = ASCONTIGUOUS.get_or_try_init(py, || -> PyResult<_> {
        Ok(py.import("numpy")?.getattr("ascontiguousarray")?.unbind())
    })?;
    let converted = f
        .bind(py)
        .call1((obj, "float64"))
        .map_err(|e| invalid(format!("{name} must be an array of numbers ({e})")))?;
    let arr = converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| invalid(format!("{name} must be an array of numbers")))?;
    Ok(arr.readonly())
}

/// A read-only view of a 1-D float64 array of length `n`.
pub struct Vector<'py>(PyReadonlyArrayDyn<'py, f64>);

impl Vector<'_> {
    /// The entries.
    pub fn as_slice(&self) -> &[f64] {
        self.0.as_slice().expect("contiguous by construction")
    }
}

/// `obj` as a vector of `n` entries; the message names `name`.
pub fn vector<'py>(obj: &Bound<'py, PyAny>, name: &str, n: usize) -> Result<Vector<'py>> {
    let a = as_f64(obj, name)?;
    if a.ndim() != 1 {
        return Err(invalid(format!("{name} must be 1-D with {n} entries, got shape {:?}", a.shape())));
    }
    if a.len() != n {
        return Err(invalid(format!("{name} must have {n} entries, got {}", a.len())));
    }
    Ok(Vector(a))
}

/// `obj` as an `r × c` matrix, row-major; the message names `name`.
pub fn matrix<'py>(obj: &Bound<'py, PyAny>, name: &str, r: usize, c: usize) -> Result<Vector<'py>> {
    let a = as_f64(obj, name)?;
    if a.shape() != [r, c] {
        return Err(invalid(format!("{name} must have shape ({r}, {c}), got {:?}", a.shape())));
    }
    Ok(Vector(a))
}

/// A new 1-D array.
pub fn to_array1<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, x)
}

/// A new `r × c` array from row-major data.
pub fn to_array2<'py>(py: Python<'py>, x: &[f64], r: usize, c: usize) -> Bound<'py, PyArray2<f64>> {
    let a = Array2::from_shape_vec((r, c), x.to_vec()).expect("caller passes r * c entries");
    PyArray2::from_owned_array(py, a)
}
