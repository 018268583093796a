//! `iaac._core.emulator_dictionaries` and `iaac._core.write_esi`: the emulated arm's device types
//! as configuration tools see them (ecat-sim's `describe`), for `iaac sim --esi` and for tests
//! that hold what a MainDevice reads against the source.

use ecat_sim::describe::{ObjectListing, arm_device_types};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// One object: (index, name, data type, object code, entries), each entry (subindex, name, data
/// type, bit length, access word).
type PyObjectListing = (u16, String, u16, u8, Vec<(u8, String, u16, u16, u16)>);

fn object_tuple(o: &ObjectListing) -> PyObjectListing {
    let entries = o
        .entries
        .iter()
        .map(|e| (e.sub, e.name.to_owned(), e.data_type, e.bit_len, e.access))
        .collect();
    (
        o.index,
        o.name.to_owned(),
        o.data_type,
        o.object_code,
        entries,
    )
}

/// The object dictionary of each device type of the emulated arm, by product code.
#[pyfunction]
pub fn emulator_dictionaries() -> PyResult<std::collections::BTreeMap<u32, Vec<PyObjectListing>>> {
    let devices = arm_device_types().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(devices
        .iter()
        .map(|d| (d.product, d.objects.iter().map(object_tuple).collect()))
        .collect())
}

/// Write the emulated arm's ESI file (ETG.2000) into `directory`; returns its path. Raises
/// ValueError (one line, naming the directory) when it is missing, not a directory or not
/// writable.
#[pyfunction]
pub fn write_esi(directory: &str) -> PyResult<String> {
    ecat_sim::esi::write_esi(std::path::Path::new(directory))
        .map(|p| p.display().to_string())
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
