//! The one error type of the core; the bindings convert it to Python exceptions at a
//! single point.

use std::fmt;

/// Everything that can go wrong in `erg-core`. No function of the core panics on bad
/// input: it returns one of these instead.
#[derive(Debug, Clone, PartialEq)]
pub enum ErgError {
    /// A file could not be read (missing, unreadable).
    Io(String),
    /// The URDF or SRDF is malformed or uses something unsupported.
    Urdf(String),
    /// A joint, link, frame or shape name that the model does not have.
    UnknownName {
        /// What kind of thing was looked up ("joint", "frame", ...).
        kind: &'static str,
        /// The name that was not found.
        name: String,
    },
    /// An array of the wrong length.
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinity where a finite number is required.
    NonFinite(&'static str),
    /// Any other invalid argument, with a message naming it.
    Invalid(String),
}

/// `Result` with [`ErgError`].
pub type Result<T> = std::result::Result<T, ErgError>;

impl fmt::Display for ErgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErgError::Io(m) => write!(f, "{m}"),
            ErgError::Urdf(m) => write!(f, "malformed robot description: {m}"),
            ErgError::UnknownName { kind, name } => write!(f, "unknown {kind} '{name}'"),
            ErgError::Dimension { what, expected, got } => {
                write!(f, "{what} must have {expected} entries, got {got}")
            }
            ErgError::NonFinite(what) => write!(f, "{what} contains NaN or infinity"),
            ErgError::Invalid(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for ErgError {}

/// Checks that `x` has `n` finite entries.
///
/// # Arguments
/// * `what` - the argument's name, used in the error message.
pub fn check_vector(what: &'static str, x: &[f64], n: usize) -> Result<()> {
    if x.len() != n {
        return Err(ErgError::Dimension { what, expected: n, got: x.len() });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(ErgError::NonFinite(what));
    }
    Ok(())
}

/// Checks that a computed result is finite: finite inputs of extreme size (a speed of
/// 1e300 rad/s) can overflow, and a NaN must never be handed on as a result.
///
/// # Arguments
/// * `what` - the quantity, used in the error message.
pub fn check_result<'a>(what: &str, x: &'a [f64]) -> Result<&'a [f64]> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(ErgError::Invalid(format!("{what} overflows for these inputs (a non-finite result): they are too large")))
    }
}
