//! pyo3 bindings of iaac-core, exposed to Python as the private module `iaac._core`.
//! The public API is `python/iaac/__init__.py`; nothing but this crate depends on pyo3.

use pyo3::prelude::*;

mod accuracy;
mod admittance;
mod baselines;
mod command;
mod config;
mod convert;
mod describe;
mod emulator;
mod engine;
mod environment;
mod errors;
mod estimator;
mod filter;
mod kinematics;
mod profile;
mod sim;
mod stability;
mod sweep;

/// The native module `iaac._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<admittance::PyIntegralAdmittance>()?;
    m.add_class::<baselines::PyClassicalAdmittance>()?;
    m.add_class::<baselines::PyAdaptivePosition>()?;
    m.add_class::<baselines::PyAdaptiveVelocity>()?;
    m.add_class::<kinematics::PySrsArm>()?;
    m.add_class::<filter::PyFirFilter>()?;
    m.add_class::<filter::PyFirstOrderLowPass>()?;
    m.add_class::<estimator::PyStiffnessEstimator>()?;
    m.add_class::<profile::PyProfile>()?;
    m.add_class::<environment::PySpring>()?;
    m.add_class::<environment::PyUniformNoise>()?;
    m.add_function(wrap_pyfunction!(admittance::sampled_gain_error, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate_py, m)?)?;
    m.add_function(wrap_pyfunction!(accuracy::accuracy_drift, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_batch, m)?)?;
    stability::register(m)?;
    emulator::register(m)?;
    m.add_function(wrap_pyfunction!(describe::emulator_dictionaries, m)?)?;
    m.add_function(wrap_pyfunction!(describe::write_esi, m)?)?;
    errors::register(m)?;
    config::register(m)?;
    command::register(m)?;
    engine::register(m)?;
    Ok(())
}
