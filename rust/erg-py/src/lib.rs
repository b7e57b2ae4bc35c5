//! `erg._core`: thin PyO3 bindings over `erg-core`.
//!
//! Nothing here computes: arguments are converted, the core is called, results are
//! turned into numpy arrays. Errors cross into Python at one point ([`error`]).

mod arrays;
mod collision;
mod dsm;
mod error;
mod plan;
mod robot;
mod scene;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<dsm::Dsm>()?;
    m.add_class::<plan::Planner>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
