//! The single point where core errors become Python exceptions.

use erg_core::ErgError;
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::PyErr;

/// Either a core error or an error raised while converting Python arguments.
pub enum Error {
    Core(ErgError),
    Py(PyErr),
}

impl From<ErgError> for Error {
    fn from(e: ErgError) -> Self {
        Error::Core(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Py(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Core(ErgError::Io(m)) => PyFileNotFoundError::new_err(m),
            Error::Core(e) => PyValueError::new_err(e.to_string()),
            Error::Py(e) => e,
        }
    }
}

/// `Result` of a binding.
pub type Result<T> = std::result::Result<T, Error>;

/// A `ValueError` with `msg`.
pub fn invalid(msg: impl Into<String>) -> Error {
    Error::Core(ErgError::Invalid(msg.into()))
}
