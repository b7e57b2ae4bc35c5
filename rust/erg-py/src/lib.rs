//! `erg._core`: thin PyO3 bindings over `erg-core`.
//!
//! Nothing here computes: arguments are copied in, the core is called, results are
//! turned into numpy arrays. Errors cross into Python at one point ([`error`]).

mod alloc;
mod arrays;
mod collision;
mod dsm;
mod error;
mod navigation;
mod plan;
mod pool;
mod robot;
mod scene;

use erg_core::geometry::PAIR_CLASSES;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<dsm::Dsm>()?;
    m.add_class::<navigation::NavigationField>()?;
    m.add_class::<plan::Planner>()?;
    m.add_function(wrap_pyfunction!(alloc::allocation_count, m)?)?;
    // The pair classes' names, indexed by their codes (`Robot.distances()["kind"]`,
    // the `cls` of `Robot.near_pairs`).
    m.add("PAIR_CLASSES", PyTuple::new(m.py(), PAIR_CLASSES)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
