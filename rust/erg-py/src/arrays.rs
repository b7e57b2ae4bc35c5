//! numpy and number conversions: array-likes are copied into Rust buffers on the way in,
//! results are copied into new float64 arrays on the way out.
//!
//! Nothing keeps a view of a caller's array: every input is copied here, GIL held, before
//! any computation (which may release the GIL) starts. So a caller's buffer that another
//! thread rewrites is read once, at a well-defined time, and never while the core runs.

use numpy::{PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOverflowError, PyTypeError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyAny, PyDict};

use crate::error::{invalid, Error, Result};

/// `numpy.array` and its keywords for a fresh C-ordered float64 copy.
static NP_ARRAY: PyOnceLock<(Py<PyAny>, Py<PyDict>)> = PyOnceLock::new();

/// Calls `f` with the entries of `obj` as float64 in C order, and its shape.
///
/// A C-contiguous, aligned, native-byte-order float64 array is read in place; anything
/// else (lists, other dtypes, strided views, misaligned or byte-swapped buffers) through a
/// fresh aligned copy made by numpy. Read-only arrays are fine: nothing is written.
fn with_entries<T>(obj: &Bound<'_, PyAny>, name: &str, f: impl FnOnce(&[f64], &[usize]) -> Result<T>) -> Result<T> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        if a.dtype().is_native_byteorder() != Some(false) {
            // Safety: the slice is read at once, with the GIL held, and not kept; `as_slice`
            // refuses (Err) unless the array is aligned and contiguous.
            if let Ok(x) = unsafe { a.as_slice() } {
                if a.is_c_contiguous() {
                    return f(x, a.shape());
                }
            }
        }
    }
    let py = obj.py();
    let (array, kwargs) = NP_ARRAY.get_or_try_init(py, || -> PyResult<_> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("dtype", "float64")?;
        kwargs.set_item("order", "C")?;
        Ok((py.import("numpy")?.getattr("array")?.unbind(), kwargs.unbind()))
    })?;
    let copy = array
        .bind(py)
        .call((obj,), Some(kwargs.bind(py)))
        .map_err(|e| invalid(format!("{name} must be an array of numbers ({e})")))?;
    let copy = copy.cast_into::<PyArrayDyn<f64>>().map_err(|_| invalid(format!("{name} must be an array of numbers")))?;
    // Safety: a fresh array nobody else holds; numpy.array(order="C") makes it aligned
    // and C-contiguous, which as_slice checks again.
    let x = unsafe { copy.as_slice() }.map_err(|_| invalid(format!("{name}: numpy returned a non-contiguous copy")))?;
    f(x, copy.shape())
}

/// Copies `src` into `out` (same length, checked by the caller's shape test).
fn fill(out: &mut [f64], src: &[f64], name: &str) -> Result<()> {
    if out.len() != src.len() {
        return Err(invalid(format!("{name} must have {} entries, got {}", out.len(), src.len())));
    }
    out.copy_from_slice(src);
    Ok(())
}

/// Copies `obj`, a 1-D array-like of `out.len()` numbers, into `out`; the message names
/// `name`.
pub fn read_vector(obj: &Bound<'_, PyAny>, name: &str, out: &mut [f64]) -> Result<()> {
    let n = out.len();
    with_entries(obj, name, |x, shape| {
        if shape.len() != 1 {
            return Err(invalid(format!("{name} must be 1-D with {n} entries, got shape {shape:?}")));
        }
        fill(out, x, name)
    })
}

/// Copies `obj`, an `(out.len() / cols) × cols` array-like, into `out` row-major.
pub fn read_matrix(obj: &Bound<'_, PyAny>, name: &str, cols: usize, out: &mut [f64]) -> Result<()> {
    let rows = out.len().checked_div(cols).unwrap_or(0);
    with_entries(obj, name, |x, shape| {
        if shape != [rows, cols] {
            return Err(invalid(format!("{name} must have shape ({rows}, {cols}), got {shape:?}")));
        }
        fill(out, x, name)
    })
}

/// `obj` as `N` numbers (a 1-D array-like).
pub fn array<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> Result<[f64; N]> {
    let mut out = [0.0; N];
    read_vector(obj, name, &mut out)?;
    Ok(out)
}

/// `obj` as an owned vector of `n` numbers (for settings, not for per-tick calls).
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> Result<Vec<f64>> {
    let mut out = vec![0.0; n];
    read_vector(obj, name, &mut out)?;
    Ok(out)
}

/// `obj` as a float: TypeError if it is not a number, ValueError naming `name` if it is
/// an integer beyond the float range (Python raises OverflowError).
pub fn real(obj: &Bound<'_, PyAny>, name: &str) -> Result<f64> {
    obj.extract::<f64>().map_err(|e| {
        if e.is_instance_of::<PyOverflowError>(obj.py()) {
            invalid(format!("{name} is out of the float range: {obj}"))
        } else {
            Error::Py(PyTypeError::new_err(format!("{name} must be a number, got {}", type_name(obj))))
        }
    })
}

/// [`real`] of an optional argument.
pub fn opt_real(obj: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<f64>> {
    obj.map(|o| real(o, name)).transpose()
}

/// The name of `obj`'s type, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
}

/// A new 1-D array (numpy's memory: no Rust allocation).
pub fn to_array1<'py>(py: Python<'py>, x: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, x)
}

/// A new `r × c` array from the first `r * c` entries of `x`, row-major (numpy's memory:
/// no Rust allocation). Entries missing from `x` are 0 (callers pass `r * c`).
pub fn to_array2<'py>(py: Python<'py>, x: &[f64], r: usize, c: usize) -> Bound<'py, PyArray2<f64>> {
    let a = PyArray2::zeros(py, [r, c], false);
    // Safety: a fresh array, C-contiguous and aligned, referenced only here.
    if let Ok(out) = unsafe { a.as_slice_mut() } {
        let k = out.len().min(x.len());
        out[..k].copy_from_slice(&x[..k]);
    }
    a
}
