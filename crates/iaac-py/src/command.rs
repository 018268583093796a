//! `iaac._core.Command` and its kinds (`SetForce`, `SetGains`, …): iaac-proto's [`Command`],
//! the one the command ring carries, as Python objects. Each checks its values when it is built
//! (with [`Command::check`], the engine's own rule), so a command that exists can be sent.

use iaac_core::profile::InlineProfile;
use iaac_proto::{AxisGains, Command};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::convert::{index, numbers, real, six};
use crate::errors::IntoPyResult;
use crate::profile::PyProfile;

/// A request to the control cycle; build one of its kinds. `name` is its snake-case name.
#[pyclass(name = "Command", module = "iaac._core", subclass, frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyCommand {
    pub(crate) inner: Command,
}

/// The Python object of the kind `sub` of the command `inner`, once it passed the check.
fn checked<T>(sub: T, inner: Command) -> PyResult<PyClassInitializer<T>>
where
    T: pyo3::PyClass<BaseType = PyCommand>,
{
    inner.check().py()?;
    Ok(PyClassInitializer::from(PyCommand { inner }).add_subclass(sub))
}

fn axis_index(axis: &Bound<'_, PyAny>) -> PyResult<u8> {
    // At most 5, so it fits.
    Ok(index("axis", axis, 5)? as u8)
}

#[pymethods]
impl PyCommand {
    /// The command's name (`set_gains`, …).
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}

/// Set the desired wrench fd (task frame, fx … tz, N and N·m).
#[pyclass(name = "SetForce", module = "iaac._core", extends = PyCommand, frozen)]
pub struct PySetForce {
    fd: [f64; 6],
}

#[pymethods]
impl PySetForce {
    #[new]
    fn new(fd: &Bound<'_, PyAny>) -> PyResult<PyClassInitializer<Self>> {
        let fd = six("fd", &numbers("fd", fd)?)?;
        checked(Self { fd }, Command::SetForce { fd })
    }

    /// The desired wrench, six numbers.
    #[getter]
    fn fd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.fd)
    }
}

/// Follow the profile fd(t) on one force axis (0 = fx … 5 = tz) from now on, evaluated by the
/// engine every cycle (t from the cycle that takes it, paused with the task), clamped to the
/// force limit; the other axes keep their desired wrench. At most 8 pieces.
#[pyclass(name = "SetForceProfile", module = "iaac._core", extends = PyCommand, frozen)]
pub struct PySetForceProfile {
    /// The force axis, 0 to 5.
    #[pyo3(get)]
    axis: u8,
    /// The profile it follows.
    #[pyo3(get)]
    profile: Py<PyProfile>,
}

#[pymethods]
impl PySetForceProfile {
    #[new]
    fn new(
        axis: &Bound<'_, PyAny>,
        profile: Bound<'_, PyProfile>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let inline = InlineProfile::new(&profile.get().inner).py()?;
        let axis = axis_index(axis)?;
        let command = Command::SetForceProfile {
            axis,
            profile: inline,
        };
        checked(
            Self {
                axis,
                profile: profile.unbind(),
            },
            command,
        )
    }
}

/// Set one force axis' gains (0 = x … 5 = rz; eq. (9)'s m, b, k, ki and eq. (10)'s u_max, inf
/// for none); the engine applies them bumplessly.
#[pyclass(name = "SetGains", module = "iaac._core", extends = PyCommand, frozen, get_all)]
pub struct PySetGains {
    /// The force axis, 0 to 5.
    axis: u8,
    /// Virtual mass, kg.
    m: f64,
    /// Virtual damping, N·s/m.
    b: f64,
    /// Virtual stiffness, N/m.
    k: f64,
    /// Integral gain, 1/s.
    ki: f64,
    /// Saturation of the PI stage's output, N (inf for none).
    u_max: f64,
}

#[pymethods]
impl PySetGains {
    #[new]
    #[pyo3(signature = (axis, m, b, k, ki, u_max = None))]
    fn new(
        axis: &Bound<'_, PyAny>,
        m: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        k: &Bound<'_, PyAny>,
        ki: &Bound<'_, PyAny>,
        u_max: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let axis = axis_index(axis)?;
        let [m, b, k, ki] = [("m", m), ("b", b), ("k", k), ("ki", ki)].map(|(n, v)| real(n, v));
        let (m, b, k, ki) = (m?, b?, k?, ki?);
        let u_max = u_max.map_or(Ok(f64::INFINITY), |v| real("u_max", v))?;
        let gains = AxisGains { m, b, k, ki, u_max };
        checked(
            Self {
                axis,
                m,
                b,
                k,
                ki,
                u_max,
            },
            Command::SetGains { axis, gains },
        )
    }
}

/// The supervisor is alive (feeds the engine's watchdog); `seq` increases.
#[pyclass(name = "Heartbeat", module = "iaac._core", extends = PyCommand, frozen)]
pub struct PyHeartbeat {
    /// The sequence number.
    #[pyo3(get)]
    seq: u64,
}

#[pymethods]
impl PyHeartbeat {
    #[new]
    fn new(seq: &Bound<'_, PyAny>) -> PyResult<PyClassInitializer<Self>> {
        let seq = index("seq", seq, u64::MAX)?;
        checked(Self { seq }, Command::Heartbeat { seq })
    }
}

/// The commands without values, each a class of its own.
macro_rules! bare_command {
    ($rust:ident, $name:literal, $variant:ident, $doc:literal) => {
        #[doc = $doc]
        #[pyclass(name = $name, module = "iaac._core", extends = PyCommand, frozen)]
        pub struct $rust;

        #[pymethods]
        impl $rust {
            #[new]
            fn new() -> PyResult<PyClassInitializer<Self>> {
                checked(Self, Command::$variant)
            }
        }
    };
}

bare_command!(PyStart, "Start", Start, "Start (or resume) the task.");
bare_command!(
    PyPause,
    "Pause",
    Pause,
    "Pause the task: hold the current reference."
);
bare_command!(
    PyStop,
    "Stop",
    Stop,
    "Stop the task: ramp the force down and retract."
);
bare_command!(
    PyShutdown,
    "Shutdown",
    Shutdown,
    "Stop and leave the cycle: drives disabled, bus down."
);

/// Registers the command classes and `COMMAND_NAMES` (every kind's `name`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCommand>()?;
    m.add_class::<PySetForce>()?;
    m.add_class::<PySetForceProfile>()?;
    m.add_class::<PySetGains>()?;
    m.add_class::<PyStart>()?;
    m.add_class::<PyPause>()?;
    m.add_class::<PyStop>()?;
    m.add_class::<PyHeartbeat>()?;
    m.add_class::<PyShutdown>()?;
    m.add("COMMAND_NAMES", PyTuple::new(m.py(), Command::NAMES)?)
}
