//! pyo3 bindings of iaac-core, exposed to Python as the private module `iaac._core`.
//! The public API is `python/iaac/__init__.py`; nothing but this crate depends on pyo3.

use pyo3::prelude::*;

mod admittance;
mod convert;
mod errors;

/// The native module `iaac._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<admittance::PyIntegralAdmittance>()?;
    Ok(())
}
